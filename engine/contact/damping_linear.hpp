// Constant-coefficient dashpot F_d = alpha sqrt(m_eff k_n) d(delta)/dt. Exact restitution eps
// for the linear spring (alpha = 2 zeta); with n != 1 it would make eps depend on impact speed,
// so the registry only pairs it with the linear law.
#pragma once
#include "engine/contact/contact_spec.hpp"
#include "engine/contact/normal_linear.hpp"
#include "engine/contact/normal_state.hpp"
#include "engine/params.hpp"

namespace regimemap::engine::contact {

struct DampingLinear {
  static constexpr const char* name = "linear";
  static void check(const ContactSpec& s) {
    if (s.exponent != 1.0)
      throw ParamError("damping",
                       "damping 'linear' with exponent != 1 makes restitution depend on impact "
                       "speed; use 'tsuji'");
  }
  // compiled with the linear law only (check() refuses the others)
  template <class Normal>
  static constexpr bool fits = is_linear_law<Normal>;
  static DampingLinear make(const ContactSpec& s) { return {s.alpha, 0.0}; }
  double alpha = 0;
  double beta = 0;  // overlap exponent of the coefficient
  double scale(const NormalState&) const { return 1.0; }
};

}  // namespace regimemap::engine::contact
