// Linear spring F_n = k_n delta (Cundall & Strack 1979; Campbell's k).
#pragma once
#include <type_traits>

#include "engine/contact/contact_spec.hpp"
#include "engine/contact/normal_state.hpp"

namespace regimemap::engine::contact {

struct NormalLinear {
  static constexpr const char* name = "linear";
  static constexpr double fixed_exponent = 1.0;
  static NormalLinear make(const ContactSpec& s) { return {s.k}; }
  double k = 0;
  double exponent() const { return 1.0; }
  NormalState evaluate(double delta) const { return {k * delta, k, 1.0}; }
  double energy(double delta) const { return 0.5 * k * delta * delta; }
};

// The linear law, where the Tsuji dashpot and the Mindlin spring reduce to the linear ones.
template <class Normal>
inline constexpr bool is_linear_law = std::is_same_v<Normal, NormalLinear>;

}  // namespace regimemap::engine::contact
