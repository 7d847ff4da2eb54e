// Constant adhesive pull F_c while surfaces touch (delta > 0), the DMT picture of a dry
// adhesive contact: the net normal force is k_n delta^n + dashpot - F_c, and a pair separates
// only when its rebound carries it past the adhesive well. The slider still acts on the
// repulsive (elastic + dashpot) load, which is what presses the asperities together.
// F_c is set relative to the elastic force scale: cohesion = F_c / (k_n d^n).
#pragma once
#include <cmath>

#include "engine/contact/contact_spec.hpp"
#include "engine/param_spec.hpp"

namespace regimemap::engine::contact {

struct CohesionConstant {
  static constexpr const char* name = "constant";
  static std::vector<ParamSpec> coefficients() {
    return {coefficient_param("cohesion_force", 0.0,
                              "constant cohesion: pull-off force F_c while surfaces touch")
                .unit_of("k_n d^n")
                .range(0, false, INFINITY, false)
                .upper(
                    overlap_bound_force,
                    "overlap_mean_limit^n (0.05^n by default)")
                .why("the adhesive equilibrium overlap (F_c/k_n)^(1/n) must lie inside the "
                     "overlap bound")};
  }
  static CohesionConstant make(const ContactSpec& s) { return {s.coefficient("cohesion_force")}; }
  static constexpr bool active = true;
  double f_c = 0;  // pull-off force (simulation units)
  double pull_off() const { return f_c; }
  void switch_off() { f_c = 0; }
};

}  // namespace regimemap::engine::contact
