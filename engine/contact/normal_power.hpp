// General power law F_n = k_n delta^n, n > 0 (e.g. n = 1.15 measured for some plastics).
#pragma once
#include <cmath>

#include "engine/contact/normal_state.hpp"

namespace regimemap::engine::contact {

struct NormalPower {
  static constexpr const char* name = "power";
  double k = 0;
  double n = 1.0;
  double exponent() const { return n; }
  NormalState evaluate(double delta) const {
    const double p = std::pow(delta, n - 1.0);
    return {k * delta * p, k * p, std::sqrt(p)};
  }
  double energy(double delta) const { return k * std::pow(delta, n + 1.0) / (n + 1.0); }
};

}  // namespace regimemap::engine::contact
