// Linearised Mindlin spring (after Tsuji et al. 1992): k_t(delta) = kappa k_n delta^(n-1),
// kappa times the secant normal stiffness, so k_t / k_n,secant stays kappa at every load.
#pragma once
#include "engine/contact/normal_state.hpp"

namespace regimemap::engine::contact {

struct TangentialMindlin {
  static constexpr const char* name = "mindlin";
  double kappa = 2.0 / 7.0;
  double stiffness(const NormalState& ns) const { return kappa * ns.k_secant; }
};

}  // namespace regimemap::engine::contact
