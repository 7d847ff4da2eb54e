// General power law F_n = k_n delta^n, n > 0 (e.g. n = 1.15 measured for some plastics).
#pragma once
#include <cmath>

#include "engine/contact/normal_linear.hpp"
#include "engine/contact/normal_state.hpp"
#include "engine/param_spec.hpp"

namespace regimemap::engine::contact {

struct NormalPower {
  static constexpr const char* name = "power";
  // n is given only for this law; linear and hertz imply 1 and 1.5 (law_exponent), and the
  // canonical parameters carry the exponent in effect.
  static std::vector<ParamSpec> coefficients() {
    return {real_param("exponent", &RunParams::exponent, "n in F_n = k_n delta^n, for law power")
                .range(0, true, INFINITY, true)
                .why("a spring whose force falls with overlap has no stable contact")
                .when([](const RunParams& p) { return p.law == name; })
                .resolves([](const RunParams& p) { return law_exponent(p); },
                          "1 for linear, 1.5 for hertz")};
  }
  // n = 1 is the linear law: compiled as that, not as a pow per contact
  template <class, class Fn>
  static auto pick(const ContactSpec& s, Fn&& fn) {
    if (s.exponent == 1.0) return fn(NormalLinear::make(s));
    return fn(NormalPower{s.k, s.exponent});
  }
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
