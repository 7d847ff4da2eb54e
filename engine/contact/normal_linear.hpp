// Linear spring F_n = k_n delta (Cundall & Strack 1979; Campbell's k).
#pragma once
#include "engine/contact/normal_state.hpp"

namespace regimemap::engine::contact {

struct NormalLinear {
  static constexpr const char* name = "linear";
  double k = 0;
  double exponent() const { return 1.0; }
  NormalState evaluate(double delta) const { return {k * delta, k, 1.0}; }
  double energy(double delta) const { return 0.5 * k * delta * delta; }
};

}  // namespace regimemap::engine::contact
