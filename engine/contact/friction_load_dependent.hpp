// Load-dependent friction (Archard 1957; Mullier et al. 1991): for a Hertzian-type contact of
// many asperities the real contact area, and so the friction force, grows slower than the load,
// mu(F_n) = mu0 (F_n / F_ref)^(alpha - 1). alpha = 1 is Coulomb; alpha < 1 makes friction fall as
// the contact load rises. The slider limit is mu(F_n) F_n = mu0 F_ref (F_n / F_ref)^alpha, applied
// to the same load as the Coulomb slider (its coulomb_cap: |F_n| by default, or max(F_n, 0)), so
// alpha = 1 is the Coulomb slider exactly.
#pragma once
#include <algorithm>
#include <cmath>

#include "engine/contact/friction_coulomb.hpp"
#include "engine/contact/normal_state.hpp"
#include "engine/param_spec.hpp"

namespace regimemap::engine::contact {

struct FrictionLoadDependent {
  static constexpr const char* name = "load_dependent";
  static std::vector<ParamSpec> coefficients() {
    return {coefficient_param("friction_alpha", 1.0,
                              "load_dependent friction: alpha in mu (F_n/F_ref)^(alpha-1)")
                .range(0, true, 2, false)
                .why("alpha = 1 is Coulomb; beyond 2 the friction force grows faster than F_n^2, "
                     "outside any asperity model"),
            coefficient_param("friction_fref", 1e-3,
                              "load_dependent friction: reference force F_ref at which mu applies")
                .unit_of("k_n d^n")
                .range(0, true, 1, false)
                .why("a reference force beyond k_n d^n would need overlaps of a diameter")};
  }
  static FrictionLoadDependent make(const ContactSpec& s) {
    return {s.mu, s.coefficient("friction_alpha"), s.coefficient("friction_fref"),
            slider_load_is_magnitude(s)};
  }
  double mu = 0;               // mu0: friction at the reference load
  double alpha = 1.0;          // load exponent of the friction force
  double f_ref = 1.0;          // reference normal force (simulation units)
  bool load_magnitude = true;  // coulomb_cap "abs"; false: "positive"
  double limit(double fn_load, const NormalState&) const {
    const double load = load_magnitude ? std::abs(fn_load) : std::max(fn_load, 0.0);
    return load > 0 ? mu * f_ref * std::pow(load / f_ref, alpha) : 0.0;
  }
};

}  // namespace regimemap::engine::contact
