// Linearised Mindlin spring (after Tsuji et al. 1992): k_t(delta) = kappa k_n delta^(n-1),
// kappa times the secant normal stiffness, so k_t / k_n,secant stays kappa at every load.
#pragma once
#include "engine/contact/contact_spec.hpp"
#include "engine/contact/normal_linear.hpp"
#include "engine/contact/normal_state.hpp"
#include "engine/contact/tangential_linear_history.hpp"

namespace regimemap::engine::contact {

struct TangentialMindlin {
  static constexpr const char* name = "mindlin";
  // at n = 1 Mindlin's k_t = kappa k_n delta^0 is the linear spring: compiled as that
  template <class Normal, class Fn>
  static auto pick(const ContactSpec& s, Fn&& fn) {
    if constexpr (is_linear_law<Normal>)
      return fn(TangentialLinearHistory::make(s));
    else
      return fn(TangentialMindlin{s.kappa});
  }
  double kappa = 2.0 / 7.0;
  double stiffness(const NormalState& ns) const { return kappa * ns.k_secant; }
};

}  // namespace regimemap::engine::contact
