// Rolling resistance as a constant torque (model A of Ai et al. 2011): M_r = mu_r R* F_n against
// the relative rolling rotation, standing for the asymmetric pressure of a deformed, imperfect
// contact. The torque is capped at the value that stops the relative rolling within one step,
// which gives a static (sticking) state without the chatter of a bare sign function and keeps
// the explicit update stable.
#pragma once
#include <cmath>

#include "engine/contact/contact_spec.hpp"
#include "engine/param_spec.hpp"
#include "engine/vec3.hpp"

namespace regimemap::engine::contact {

struct RollingConstantTorque {
  static constexpr const char* name = "constant_torque";
  static std::vector<ParamSpec> coefficients() {
    return {coefficient_param("rolling_mu", 0.0,
                              "constant_torque rolling resistance: M_r = mu_r R* F_n")
                .range(0, false, 1, false)
                .why("measured rolling friction of real grains is below 0.1; 1 is a lever arm "
                     "of a whole reduced radius")};
  }
  static RollingConstantTorque make(const ContactSpec& s) { return {s.coefficient("rolling_mu")}; }
  static constexpr bool active = true;
  double mu_r = 0;  // rolling friction coefficient (dimensionless)

  // Torque on i (j gets minus this): w_rel = omega_i - omega_j, n the unit normal, fn_load the
  // repulsive normal load, r_eff = r_i r_j / (r_i + r_j), inertia_rate = I_eff / dt.
  Vec3 torque(Vec3 w_rel, Vec3 n, double fn_load, double r_eff, double inertia_rate) const {
    const Vec3 w_roll = w_rel - dot(w_rel, n) * n;  // twisting about n is not rolling
    const double w = std::sqrt(norm2(w_roll));
    if (w == 0.0 || fn_load <= 0.0) return {};
    const double m = std::min(mu_r * r_eff * fn_load, inertia_rate * w);
    return (-m / w) * w_roll;
  }
  void switch_off() { mu_r = 0; }
  // A zero coefficient resists nothing: the force loop skips the torque then (the registry
  // compiles cohesion-only runs with this sub-model at zero, engine/contact/registry.hpp).
  bool resists() const { return mu_r != 0; }
};

}  // namespace regimemap::engine::contact
