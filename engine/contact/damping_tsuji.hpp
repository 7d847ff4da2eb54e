// Tsuji-form dashpot F_d = alpha sqrt(m_eff k_n) delta^((n-1)/2) d(delta)/dt (Tsuji et al. 1992
// for n = 3/2: delta^(1/4)). alpha(eps, n) comes from engine/restitution, integrated, not from
// a fitted textbook constant.
#pragma once
#include "engine/contact/contact_spec.hpp"
#include "engine/contact/damping_linear.hpp"
#include "engine/contact/normal_state.hpp"

namespace regimemap::engine::contact {

struct DampingTsuji {
  static constexpr const char* name = "tsuji";
  // at n = 1 the Tsuji form delta^0 is the linear dashpot: compiled as that
  template <class Normal, class Fn>
  static auto pick(const ContactSpec& s, Fn&& fn) {
    if constexpr (is_linear_law<Normal>)
      return fn(DampingLinear::make(s));
    else
      return fn(DampingTsuji{s.alpha, 0.5 * (s.exponent - 1.0)});
  }
  double alpha = 0;
  double beta = 0.25;  // (n - 1) / 2
  double scale(const NormalState& ns) const { return ns.damp_scale; }
};

}  // namespace regimemap::engine::contact
