// Hertz F_n = k_n delta^(3/2), k_n = (4/3) E* sqrt(R*). One sqrt serves force, damping and
// Mindlin stiffness.
#pragma once
#include <cmath>

#include "engine/contact/contact_spec.hpp"
#include "engine/contact/normal_state.hpp"

namespace regimemap::engine::contact {

struct NormalHertz {
  static constexpr const char* name = "hertz";
  static constexpr double fixed_exponent = 1.5;
  static NormalHertz make(const ContactSpec& s) { return {s.k}; }
  double k = 0;
  double exponent() const { return 1.5; }
  NormalState evaluate(double delta) const {
    const double s = std::sqrt(delta);
    return {k * delta * s, k * s, std::sqrt(s)};
  }
  double energy(double delta) const { return 0.4 * k * delta * delta * std::sqrt(delta); }
};

}  // namespace regimemap::engine::contact
