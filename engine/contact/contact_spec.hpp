// Fully resolved contact description (names and numbers in simulation units) for one run: what
// engine::resolve_contact makes of RunParams, and what the registry turns into a compiled model.
#pragma once
#include <functional>
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>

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
  // The sub-models' own coefficients by their declared names, in simulation units
  // (resolve_contact converts each by its declared unit); a sub-model reads its own in make().
  std::map<std::string, double, std::less<>> coefficients;

  // The coefficient a chosen sub-model needs; std::invalid_argument when the spec lacks it (a
  // spec built by hand that chose the sub-model without its coefficient).
  double coefficient(std::string_view name) const {
    const auto it = coefficients.find(name);
    if (it == coefficients.end())
      throw std::invalid_argument("the contact spec has no coefficient " + std::string(name));
    return it->second;
  }
};

}  // namespace regimemap::engine::contact
