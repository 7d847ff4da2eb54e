// Constant adhesive pull F_c while surfaces touch (delta > 0), the DMT picture of a dry
// adhesive contact: the net normal force is k_n delta^n + dashpot - F_c, and a pair separates
// only when its rebound carries it past the adhesive well. The slider still acts on the
// repulsive (elastic + dashpot) load, which is what presses the asperities together.
// F_c is set relative to the elastic force scale: cohesion = F_c / (k_n d^n).
#pragma once

namespace regimemap::engine::contact {

struct CohesionConstant {
  static constexpr const char* name = "constant";
  static constexpr bool active = true;
  double f_c = 0;  // pull-off force (simulation units)
  double pull_off() const { return f_c; }
  void switch_off() { f_c = 0; }
};

}  // namespace regimemap::engine::contact
