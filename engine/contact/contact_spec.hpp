// Fully resolved contact description (names and numbers in simulation units) for one run: what
// engine::resolve_contact makes of RunParams, and what the registry turns into a compiled model.
#pragma once
#include <string>

namespace regimemap::engine::contact {

struct ContactSpec {
  std::string normal = "linear";
  std::string damping = "linear";
  std::string tangential = "linear_history";
  std::string friction = "coulomb";
  std::string coulomb_cap =
      "abs";              // coulomb: slider load |F_n| ("abs") or max(F_n, 0) ("positive")
  double k = 1e5;         // k_n
  double exponent = 1.0;  // n
  double alpha = 0.0;     // damping coefficient from restitution
  double kappa = 2.0 / 7.0;
  double mu = 0.5;
  std::string cohesion = "none";
  std::string rolling = "none";
  double friction_alpha = 1.0;  // load_dependent: exponent of the friction force
  double friction_fref = 1.0;   // load_dependent: reference force (simulation units)
  double cohesion_force = 0.0;  // constant: pull-off force (simulation units)
  double rolling_mu = 0.0;      // constant_torque: rolling friction coefficient
};

}  // namespace regimemap::engine::contact
