// Run-time names -> compiled contact model. A new sub-model is one header (its name, its
// coefficients, its checks) plus one line in its slot's list and one in the dispatch below;
// validate() rejects names not listed and combinations that make no physical sense.
#pragma once
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "engine/contact/cohesion_constant.hpp"
#include "engine/contact/cohesion_none.hpp"
#include "engine/contact/contact_model.hpp"
#include "engine/contact/contact_spec.hpp"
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
#include "engine/param_spec.hpp"
#include "engine/params.hpp"

namespace regimemap::engine::contact {

using SpecError = ParamError;

// The sub-models of one slot, in the order users see them. Each declares its name, and may
// declare its own coefficients (static coefficients(): rows of the parameter table) and its own
// check of the resolved contact (static check(const ContactSpec&)).
template <class... Models>
struct SubModels {
  static std::vector<std::string> names() { return {Models::name...}; }
  // every coefficient of the slot's sub-models, owned by "<slot> <sub-model>"
  static std::vector<ParamSpec> coefficients(const std::string& slot) {
    std::vector<ParamSpec> out;
    (add_coefficients<Models>(slot, out), ...);
    return out;
  }
  // the chosen sub-model's own check; the name itself must be one of names()
  static void check(const std::string& field, const std::string& chosen, const ContactSpec& s) {
    bool known = false;
    ((chosen == Models::name ? (known = true, check_one<Models>(s)) : void()), ...);
    if (!known)
      throw SpecError(field, field + " must be one of " + joined() + "; got '" + chosen + "'");
  }
  static std::string joined() {
    std::string out;
    for (const std::string& n : names()) out += (out.empty() ? "" : ", ") + n;
    return out;
  }

 private:
  template <class M>
  static void add_coefficients(const std::string& slot, std::vector<ParamSpec>& out) {
    if constexpr (requires { M::coefficients(); })
      for (ParamSpec c : M::coefficients()) out.push_back(c.owned_by(slot + " " + M::name));
  }
  template <class M>
  static void check_one(const ContactSpec& s) {
    if constexpr (requires { M::check(s); }) M::check(s);
  }
};

// The registry: one line per sub-model. The dispatch below turns the chosen names into types.
using NormalModels = SubModels<NormalLinear, NormalHertz, NormalPower>;
using DampingModels = SubModels<DampingLinear, DampingTsuji>;
using TangentialModels = SubModels<TangentialLinearHistory, TangentialMindlin>;
using FrictionModels = SubModels<FrictionCoulomb, FrictionLoadDependent>;
using CohesionModels = SubModels<CohesionNone, CohesionConstant>;
using RollingModels = SubModels<RollingNone, RollingConstantTorque>;
inline const std::vector<std::string> kCoulombCaps = {"abs", "positive"};

// Names known, and the chosen sub-models' own checks (such as Hertz with linear damping).
inline void validate(const ContactSpec& s) {
  NormalModels::check("law", s.normal, s);
  DampingModels::check("damping", s.damping, s);
  TangentialModels::check("tangential", s.tangential, s);
  FrictionModels::check("friction", s.friction, s);
  if (s.coulomb_cap != kCoulombCaps[0] && s.coulomb_cap != kCoulombCaps[1])
    throw SpecError("coulomb_cap",
                    "coulomb_cap must be one of abs, positive; got '" + s.coulomb_cap + "'");
  CohesionModels::check("cohesion", s.cohesion, s);
  RollingModels::check("rolling", s.rolling, s);
}

// The parameter-table rows of the contact: each slot's choice and its sub-models' coefficients,
// in the order the slots compose (engine/param_table.cpp places them among the other rows).
std::vector<ParamSpec> contact_params();

namespace detail {
// Each pick_* resolves one slot and hands the chosen types on; the last builds the model.
// Where two names give the same physics for this law (tsuji or mindlin at n = 1), only one type
// is instantiated, which keeps the number of compiled force loops (and build time) down.
// The rarely used slots, cohesion and rolling, are compiled as two cases, not four: both "none"
// (the common run, its force loop free of either), or both present, a "none" among them being
// the constant sub-model with a zero coefficient. A zero pull-off subtracts exactly nothing and
// a zero rolling coefficient gives a torque of (signed) zero, so the forces are the ones the
// "none" sub-model gives. That compiles 20 force loops instead of 40; build times and the cost
// of the zero slot are in bench/README.md ("Fewer compiled force loops").
template <class N, class D, class T, class F, class Fn>
auto pick_cohesion_and_rolling(const ContactSpec& s, N n, D d, T t, F f, Fn&& fn) {
  const bool cohesion = s.cohesion == CohesionConstant::name;
  const bool rolling = s.rolling == RollingConstantTorque::name;
  if (!cohesion && !rolling)
    return fn(ContactModel<N, D, T, F, CohesionNone, RollingNone>{n, d, t, f, {}, {}});
  CohesionConstant c;
  c.f_c = cohesion ? s.cohesion_force : 0.0;
  RollingConstantTorque r;
  r.mu_r = rolling ? s.rolling_mu : 0.0;
  return fn(ContactModel<N, D, T, F, CohesionConstant, RollingConstantTorque>{n, d, t, f, c, r});
}
template <class N, class D, class T, class Fn>
auto pick_friction(const ContactSpec& s, N n, D d, T t, Fn&& fn) {
  if (s.friction == FrictionLoadDependent::name) {
    FrictionLoadDependent f;
    f.mu = s.mu;
    f.alpha = s.friction_alpha;
    f.f_ref = s.friction_fref;
    f.load_magnitude = s.coulomb_cap == kCoulombCaps[0];
    return pick_cohesion_and_rolling(s, n, d, t, f, fn);
  }
  FrictionCoulomb f;
  f.mu = s.mu;
  f.load_magnitude = s.coulomb_cap == kCoulombCaps[0];
  return pick_cohesion_and_rolling(s, n, d, t, f, fn);
}
template <class N, class D, class Fn>
auto pick_tangential(const ContactSpec& s, N n, D d, Fn&& fn) {
  if constexpr (!std::is_same_v<N, NormalLinear>) {
    if (s.tangential == TangentialMindlin::name) {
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
  if (s.normal == NormalHertz::name) return detail::pick_damping(s, NormalHertz{s.k}, fn);
  if (s.normal == NormalPower::name && s.exponent == 1.0)
    return detail::pick_damping(s, NormalLinear{s.k}, fn);
  if (s.normal == NormalPower::name)
    return detail::pick_damping(s, NormalPower{s.k, s.exponent}, fn);
  return detail::pick_damping(s, NormalLinear{s.k}, fn);
}

}  // namespace regimemap::engine::contact
