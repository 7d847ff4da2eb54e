// Run-time names -> compiled contact model. A new sub-model is one header plus one line in the
// matching dispatch below; validate() rejects combinations that make no physical sense.
#pragma once
#include <stdexcept>
#include <string>

#include "engine/contact/contact_model.hpp"
#include "engine/contact/damping_linear.hpp"
#include "engine/contact/damping_tsuji.hpp"
#include "engine/contact/friction_coulomb.hpp"
#include "engine/contact/normal_hertz.hpp"
#include "engine/contact/normal_linear.hpp"
#include "engine/contact/normal_power.hpp"
#include "engine/contact/tangential_linear_history.hpp"
#include "engine/contact/tangential_mindlin.hpp"
#include "engine/params.hpp"

namespace regimemap::engine::contact {

// Fully resolved contact description (names and numbers) for one run.
struct ContactSpec {
  std::string normal = "linear";
  std::string damping = "linear";
  std::string tangential = "linear_history";
  std::string friction = "coulomb";
  double k = 1e5;         // k_n
  double exponent = 1.0;  // n
  double alpha = 0.0;     // damping coefficient from restitution
  double kappa = 2.0 / 7.0;
  double mu = 0.5;
};

using SpecError = ParamError;

inline void validate(const ContactSpec& s) {
  if (s.normal != "linear" && s.normal != "hertz" && s.normal != "power")
    throw SpecError("law", "law must be one of linear, hertz, power; got '" + s.normal + "'");
  if (s.damping != "linear" && s.damping != "tsuji")
    throw SpecError("damping", "damping must be linear or tsuji; got '" + s.damping + "'");
  if (s.damping == "linear" && s.exponent != 1.0)
    throw SpecError("damping",
                    "damping 'linear' with exponent != 1 makes restitution depend on impact speed; "
                    "use 'tsuji'");
  if (s.tangential != "linear_history" && s.tangential != "mindlin")
    throw SpecError("tangential",
                    "tangential must be linear_history or mindlin; got '" + s.tangential + "'");
  if (s.friction != "coulomb")
    throw SpecError("friction", "friction must be coulomb; got '" + s.friction + "'");
}

namespace detail {
template <class N, class D, class T, class F, class Fn>
auto finish(const ContactSpec& s, N n, D d, T t, Fn&& fn) {
  F f;
  f.mu = s.mu;
  return fn(ContactModel<N, D, T, F>{n, d, t, f});
}
template <class N, class D, class Fn>
auto pick_tangential(const ContactSpec& s, N n, D d, Fn&& fn) {
  if (s.tangential == "mindlin") {
    TangentialMindlin t;
    t.kappa = s.kappa;
    return finish<N, D, TangentialMindlin, FrictionCoulomb>(s, n, d, t, fn);
  }
  TangentialLinearHistory t;
  t.kt = s.kappa * s.k;
  return finish<N, D, TangentialLinearHistory, FrictionCoulomb>(s, n, d, t, fn);
}
template <class N, class Fn>
auto pick_damping(const ContactSpec& s, N n, Fn&& fn) {
  if (s.damping == "tsuji")
    return pick_tangential(s, n, DampingTsuji{s.alpha, 0.5 * (s.exponent - 1.0)}, fn);
  return pick_tangential(s, n, DampingLinear{s.alpha, 0.0}, fn);
}
}  // namespace detail

// Calls fn(model) with the compiled ContactModel for spec; all branches must return one type.
template <class Fn>
auto with_contact_model(const ContactSpec& s, Fn&& fn) {
  validate(s);
  if (s.normal == "hertz") return detail::pick_damping(s, NormalHertz{s.k}, fn);
  if (s.normal == "power") return detail::pick_damping(s, NormalPower{s.k, s.exponent}, fn);
  return detail::pick_damping(s, NormalLinear{s.k}, fn);
}

}  // namespace regimemap::engine::contact
