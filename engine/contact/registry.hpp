// Run-time names -> compiled contact model. A new sub-model is one header (its name, its
// coefficients with their defaults and ranges, its checks, make() from the resolved spec) plus
// its name in its slot's list below (and the header's #include); the dispatch, the parameter
// table's rows, the request fields, the CLI flags, the HDF5 attributes and the OpenAPI schema
// follow from that.
// validate() rejects names not listed and combinations that make no physical sense.
#pragma once
#include <algorithm>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "engine/contact/cohesion_capillary.hpp"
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
#include "engine/contact/tangential_mindlin_rescale_force.hpp"
#include "engine/param_spec.hpp"
#include "engine/params.hpp"

namespace regimemap::engine::contact {

using SpecError = ParamError;

// The sub-models of one slot, in the order users see them. Each declares its name, and may
// declare
// - its own coefficients (static coefficients(): rows of the parameter table, usually
//   coefficient_param, stored by name in RunParams::coefficients);
// - its own check of the resolved contact (static check(const ContactSpec&));
// - how it is made from the resolved contact (static make(const ContactSpec&); without it the
//   model is default-constructed);
// - another type that gives the same physics for the normal law in use, to keep the compiled
//   force loops few (template <class Normal, class Fn> static auto pick(spec, fn));
// - the normal laws it compiles with (template <class Normal> static constexpr bool fits);
// - for a normal law, the exponent it implies (static constexpr double fixed_exponent).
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
  // A normal law's implied exponent; 0 for a law that takes it as a parameter, or no law.
  static double fixed_exponent(const std::string& chosen) {
    double n = 0;
    ((chosen == Models::name ? (n = exponent_of<Models>()) : 0.0), ...);
    return n;
  }
  static bool active(const std::string& chosen) {
    bool on = false;
    ((chosen == Models::name ? (on = is_active<Models>()) : false), ...);
    return on;
  }

  // Returns fn(model) for the chosen sub-model made from s, compiled with normal law Normal
  // (void for the normal slot). R is what fn returns for every model.
  template <class R, class Normal, class Fn>
  static R with_chosen(const std::string& chosen, const ContactSpec& s, Fn&& fn) {
    return pick_from<R, Normal, Models...>(chosen, s, fn);
  }
  // The same among the models that act (active); a chosen inactive one ("none") is handed on
  // as the first acting model switched off, which gives the same forces.
  template <class R, class Fn>
  static R with_acting(const std::string& chosen, const ContactSpec& s, Fn&& fn) {
    if (!active(chosen)) {
      using FirstActing = typename decltype(first_acting<Models...>())::type;
      FirstActing off{};
      off.switch_off();
      return fn(off);
    }
    return act_from<R, Models...>(chosen, s, fn);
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
  template <class M>
  static constexpr double exponent_of() {
    if constexpr (requires { M::fixed_exponent; })
      return M::fixed_exponent;
    else
      return 0.0;
  }
  template <class M>
  static constexpr bool is_active() {
    if constexpr (requires { M::active; })
      return M::active;
    else
      return true;
  }
  template <class M, class Normal>
  static constexpr bool fits() {
    if constexpr (requires { M::template fits<Normal>; })
      return M::template fits<Normal>;
    else
      return true;
  }
  template <class M>
  static M make(const ContactSpec& s) {
    if constexpr (requires { M::make(s); })
      return M::make(s);
    else
      return M{};
  }
  template <class R, class Normal, class M, class Fn>
  static R pick_one(const ContactSpec& s, Fn& fn) {
    if constexpr (requires { M::template pick<Normal>(s, fn); })
      return M::template pick<Normal>(s, fn);
    else
      return fn(make<M>(s));
  }
  template <class R, class Normal, class... Ms, class Fn>
  static R pick_from(const std::string& chosen, const ContactSpec& s, Fn& fn) {
    if constexpr (sizeof...(Ms) == 0) {
      throw std::logic_error("no compiled sub-model for '" + chosen + "'");  // validate() refused
    } else {
      return pick_first<R, Normal, Ms...>(chosen, s, fn);
    }
  }
  template <class R, class Normal, class M, class... Rest, class Fn>
  static R pick_first(const std::string& chosen, const ContactSpec& s, Fn& fn) {
    if constexpr (fits<M, Normal>())
      if (chosen == M::name) return pick_one<R, Normal, M>(s, fn);
    return pick_from<R, Normal, Rest...>(chosen, s, fn);
  }
  template <class M, class... Rest>
  static constexpr auto first_acting() {
    if constexpr (is_active<M>())
      return std::type_identity<M>{};
    else
      return first_acting<Rest...>();
  }
  template <class R, class... Ms, class Fn>
  static R act_from(const std::string& chosen, const ContactSpec& s, Fn& fn) {
    if constexpr (sizeof...(Ms) == 0) {
      throw std::logic_error("no acting sub-model for '" + chosen + "'");
    } else {
      return act_first<R, Ms...>(chosen, s, fn);
    }
  }
  template <class R, class M, class... Rest, class Fn>
  static R act_first(const std::string& chosen, const ContactSpec& s, Fn& fn) {
    if constexpr (is_active<M>())
      if (chosen == M::name) return fn(make<M>(s));
    return act_from<R, Rest...>(chosen, s, fn);
  }
};

// The registry: each slot's sub-models, in the order users see them.
using NormalModels = SubModels<NormalLinear, NormalHertz, NormalPower>;
using DampingModels = SubModels<DampingLinear, DampingTsuji>;
using TangentialModels =
    SubModels<TangentialLinearHistory, TangentialMindlin, TangentialMindlinRescaleForce>;
using FrictionModels = SubModels<FrictionCoulomb, FrictionLoadDependent>;
using CohesionModels = SubModels<CohesionNone, CohesionConstant, CohesionCapillary>;
using RollingModels = SubModels<RollingNone, RollingConstantTorque>;

// Names known, and the chosen sub-models' own checks (such as Hertz with linear damping).
inline void validate(const ContactSpec& s) {
  NormalModels::check("law", s.normal, s);
  DampingModels::check("damping", s.damping, s);
  TangentialModels::check("tangential", s.tangential, s);
  FrictionModels::check("friction", s.friction, s);
  if (std::find(kCoulombCaps.begin(), kCoulombCaps.end(), s.coulomb_cap) == kCoulombCaps.end())
    throw SpecError("coulomb_cap", "coulomb_cap must be one of " + kCoulombCaps[0] + ", " +
                                       kCoulombCaps[1] + "; got '" + s.coulomb_cap + "'");
  CohesionModels::check("cohesion", s.cohesion, s);
  RollingModels::check("rolling", s.rolling, s);
}

// The parameter-table rows of the contact: each slot's choice and its sub-models' coefficients,
// in the order the slots compose (engine/param_table.cpp places them among the other rows).
std::vector<ParamSpec> contact_params();

// The model fn sees for the default spec; all models give fn's result the same type.
using DefaultContactModel =
    ContactModel<NormalLinear, DampingLinear, TangentialLinearHistory, FrictionCoulomb>;

namespace detail {
// The rarely used slots, cohesion and rolling, are compiled as two cases, not one per pair of
// sub-models: both "none" (the common run, its force loop free of either), or both acting, a
// "none" among them being the slot's first acting sub-model switched off. A zero pull-off
// subtracts exactly nothing and a zero rolling coefficient gives no torque (and is skipped), so
// the forces are the ones the "none" sub-model gives. With one acting sub-model in each slot
// that compiles 20 force loops instead of 40; with two acting cohesion sub-models (constant,
// capillary) 30. Build times and the cost of the zero slot are in bench/README.md ("Fewer
// compiled force loops"; "Capillary cohesion").
template <class R, class N, class D, class T, class F, class Fn>
R with_cohesion_and_rolling(const ContactSpec& s, N n, D d, T t, F f, Fn& fn) {
  if (!CohesionModels::active(s.cohesion) && !RollingModels::active(s.rolling))
    return fn(ContactModel<N, D, T, F, CohesionNone, RollingNone>{n, d, t, f, {}, {}});
  return CohesionModels::with_acting<R>(s.cohesion, s, [&](auto c) -> R {
    return RollingModels::with_acting<R>(s.rolling, s, [&](auto r) -> R {
      return fn(ContactModel<N, D, T, F, decltype(c), decltype(r)>{n, d, t, f, c, r});
    });
  });
}
}  // namespace detail

// Calls fn(model) with the compiled ContactModel for spec and normal law n (what the normal
// slot made of spec); all branches must return one type. Each slot hands the chosen sub-model
// on to the next, in the order the slots compose.
template <class N, class Fn>
auto with_contact_model_for(const ContactSpec& s, const N& n, Fn&& fn) {
  using R = std::invoke_result_t<Fn&, const DefaultContactModel&>;
  return DampingModels::with_chosen<R, N>(s.damping, s, [&](auto d) -> R {
    return TangentialModels::with_chosen<R, N>(s.tangential, s, [&](auto t) -> R {
      return FrictionModels::with_chosen<R, N>(s.friction, s, [&](auto f) -> R {
        return detail::with_cohesion_and_rolling<R>(s, n, d, t, f, fn);
      });
    });
  });
}

// The same from the spec alone (its normal law included), after the sub-models' checks.
template <class Fn>
auto with_contact_model(const ContactSpec& s, Fn&& fn) {
  using R = std::invoke_result_t<Fn&, const DefaultContactModel&>;
  validate(s);
  return NormalModels::with_chosen<R, void>(
      s.normal, s, [&](const auto& n) -> R { return with_contact_model_for(s, n, fn); });
}

}  // namespace regimemap::engine::contact
