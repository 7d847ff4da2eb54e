// Run-time names -> compiled contact model. A new sub-model is one header plus one line in the
// matching dispatch below; validate() rejects combinations that make no physical sense.
#pragma once
#include <stdexcept>
#include <string>
#include <type_traits>

#include "engine/contact/cohesion_constant.hpp"
#include "engine/contact/cohesion_none.hpp"
#include "engine/contact/contact_model.hpp"
#include "engine/contact/damping_linear.hpp"
#include "engine/contact/damping_tsuji.hpp"
#include "engine/contact/friction_coulomb.hpp"
#include "engine/contact/friction_load_dependent.hpp"
#include "engine/contact/normal_hertz.hpp"
#include "engine/contact/normal_linear.hpp"
#include "engine/contact/normal_power.hpp"
#include "engine/contact/rolling_constant_torque.hpp"
#include "engine/contact/rolling_none.hpp"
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
  std::string coulomb_cap =
      "abs";              // coulomb: slider load |F_n| ("abs") or max(F_n, 0) ("positive")
  double k = 1e5;         // k_n
  double exponent = 1.0;  // n
  double alpha = 0.0;     // damping coefficient from restitution
  double kappa = 2.0 / 7.0;
  double mu = 0.5;
  std::string cohesion = "none";
  std::string rolling = "none";
  double friction_alpha = 1.0;  // load_dependent: exponent of the friction force
  double friction_fref = 1.0;   // load_dependent: reference force (simulation units)
  double cohesion_force = 0.0;  // constant: pull-off force (simulation units)
  double rolling_mu = 0.0;      // constant_torque: rolling friction coefficient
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
  if (s.coulomb_cap != "abs" && s.coulomb_cap != "positive")
    throw SpecError("coulomb_cap",
                    "coulomb_cap must be abs or positive; got '" + s.coulomb_cap + "'");
  if (s.friction != "coulomb" && s.friction != "load_dependent")
    throw SpecError("friction",
                    "friction must be coulomb or load_dependent; got '" + s.friction + "'");
  if (s.cohesion != "none" && s.cohesion != "constant")
    throw SpecError("cohesion", "cohesion must be none or constant; got '" + s.cohesion + "'");
  if (s.rolling != "none" && s.rolling != "constant_torque")
    throw SpecError("rolling", "rolling must be none or constant_torque; got '" + s.rolling + "'");
}

namespace detail {
// Each pick_* resolves one slot and hands the chosen types on; the last builds the model.
// Where two names give the same physics for this law (tsuji or mindlin at n = 1), only one type
// is instantiated, which keeps the number of compiled force loops (and build time) down.
template <class N, class D, class T, class F, class C, class Fn>
auto pick_rolling(const ContactSpec& s, N n, D d, T t, F f, C c, Fn&& fn) {
  if (s.rolling == "constant_torque") {
    RollingConstantTorque r;
    r.mu_r = s.rolling_mu;
    return fn(ContactModel<N, D, T, F, C, RollingConstantTorque>{n, d, t, f, c, r});
  }
  return fn(ContactModel<N, D, T, F, C, RollingNone>{n, d, t, f, c, {}});
}
template <class N, class D, class T, class F, class Fn>
auto pick_cohesion(const ContactSpec& s, N n, D d, T t, F f, Fn&& fn) {
  if (s.cohesion == "constant") {
    CohesionConstant c;
    c.f_c = s.cohesion_force;
    return pick_rolling(s, n, d, t, f, c, fn);
  }
  return pick_rolling(s, n, d, t, f, CohesionNone{}, fn);
}
template <class N, class D, class T, class Fn>
auto pick_friction(const ContactSpec& s, N n, D d, T t, Fn&& fn) {
  if (s.friction == "load_dependent") {
    FrictionLoadDependent f;
    f.mu = s.mu;
    f.alpha = s.friction_alpha;
    f.f_ref = s.friction_fref;
    f.load_magnitude = s.coulomb_cap == "abs";
    return pick_cohesion(s, n, d, t, f, fn);
  }
  FrictionCoulomb f;
  f.mu = s.mu;
  f.load_magnitude = s.coulomb_cap == "abs";
  return pick_cohesion(s, n, d, t, f, fn);
}
template <class N, class D, class Fn>
auto pick_tangential(const ContactSpec& s, N n, D d, Fn&& fn) {
  if constexpr (!std::is_same_v<N, NormalLinear>) {
    if (s.tangential == "mindlin") {
      TangentialMindlin t;
      t.kappa = s.kappa;
      return pick_friction(s, n, d, t, fn);
    }
  }
  // at n = 1 Mindlin's k_t = kappa k_n delta^0 is the linear spring
  TangentialLinearHistory t;
  t.kt = s.kappa * s.k;
  return pick_friction(s, n, d, t, fn);
}
template <class N, class Fn>
auto pick_damping(const ContactSpec& s, N n, Fn&& fn) {
  if constexpr (std::is_same_v<N, NormalLinear>) {
    // at n = 1 the Tsuji form delta^0 is the linear dashpot
    return pick_tangential(s, n, DampingLinear{s.alpha, 0.0}, fn);
  } else {
    return pick_tangential(s, n, DampingTsuji{s.alpha, 0.5 * (s.exponent - 1.0)}, fn);
  }
}
}  // namespace detail

// Calls fn(model) with the compiled ContactModel for spec; all branches must return one type.
template <class Fn>
auto with_contact_model(const ContactSpec& s, Fn&& fn) {
  validate(s);
  if (s.normal == "hertz") return detail::pick_damping(s, NormalHertz{s.k}, fn);
  if (s.normal == "power" && s.exponent == 1.0)
    return detail::pick_damping(s, NormalLinear{s.k}, fn);
  if (s.normal == "power") return detail::pick_damping(s, NormalPower{s.k, s.exponent}, fn);
  return detail::pick_damping(s, NormalLinear{s.k}, fn);
}

}  // namespace regimemap::engine::contact
