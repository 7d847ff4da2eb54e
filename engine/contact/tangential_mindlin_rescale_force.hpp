// Mindlin's spring in incremental form, rescaled on unloading (Thornton, Cummins & Cleary,
// Powder Technol. 233, 30 (2013); LAMMPS pair granular's mindlin/rescale/force): the tangential
// force grows by k_t(delta) dt v_t at the stiffness of the moment, and while the overlap falls it
// shrinks with k_t(delta). The total form (mindlin, F_t = -k_t(delta) xi, LAMMPS's mindlin) gives
// a spring loaded at a small overlap back at the larger overlap's stiffness: an elastic (eps = 1)
// oblique impact with a constant pull-off gained 1.7% of its kinetic energy with it, and none
// with this one (test EveryContactModel.ElasticCollisionCreatesNoEnergy).
//
// The stored spring (ContactHistory::xi) is F_t / (kappa k_n): a displacement in the units of the
// other springs, so the list's sign rule and the checkpoint carry it unchanged. The overlap a
// step ago comes from the pair's normal velocity over that step (velocity Verlet moved the
// centres by dt v_half), so the model keeps no state of its own.
#pragma once
#include "engine/contact/contact_spec.hpp"
#include "engine/contact/normal_linear.hpp"
#include "engine/contact/normal_state.hpp"
#include "engine/params.hpp"

namespace regimemap::engine::contact {

struct TangentialMindlinRescaleForce {
  static constexpr const char* name = "mindlin_rescale_force";
  // At n = 1 k_t is constant and the incremental form is the total one: linear_history. It is
  // refused there rather than compiled as that, because one more path to the linear law's force
  // loop changed how GCC compiled it (linear 24% slower, bench/results/
  // ab_mindlin_rescale_force_2026-12-25/).
  static void check(const ContactSpec& s) {
    if (s.exponent == 1.0)
      throw ParamError("tangential",
                       "tangential 'mindlin_rescale_force' at exponent 1 is the linear_history "
                       "spring (k_t does not change with the overlap); use linear_history");
  }
  template <class Normal>
  static constexpr bool fits = !is_linear_law<Normal>;
  static TangentialMindlinRescaleForce make(const ContactSpec& s) { return {s.kappa}; }
  static constexpr bool incremental = true;
  double kappa = 2.0 / 7.0;
  double stiffness(const NormalState& ns) const { return kappa * ns.k_secant; }
};

}  // namespace regimemap::engine::contact
