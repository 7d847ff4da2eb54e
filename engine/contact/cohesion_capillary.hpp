// Capillary cohesion: a pendular liquid bridge between two spheres of radius R (the mean
// diameter's, R = d/2), liquid volume V per bridge, surface tension gamma_s, contact angle theta.
//
// Force. Willett, Adams, Johnson & Seville, Langmuir 16, 9396 (2000), the simplified closed form
// for equal spheres (their eq. 20, a fit to numerical Laplace-Young solutions):
//   F(s) = 2 pi R gamma_s cos(theta) / (1 + 2.1 S + 10.0 S^2),  S = (s/2) sqrt(R/V),
// with s the surface separation (Willett's S is built on the half-separation s/2; in s itself
// the denominator is 1 + 1.05 x + 2.5 x^2 with x = s sqrt(R/V), the form MercuryDPM's
// LiquidBridgeWillet uses). While the surfaces touch (overlap > 0) the force is F(0), the
// pull-off of a bridge at contact, 2 pi R gamma_s cos(theta). Chosen over Rabinovich et al.,
// Langmuir 21, 10992 (2005), because here cos(theta) enters the force scale alone, so folding it
// into one fitted coefficient (capillary_force) is exact, and the separation enters through
// s sqrt(R/V) alone; Rabinovich's form needs the filling angle, which depends on theta and s.
//
// Rupture. Lian, Thornton & Adams, J. Colloid Interface Sci. 161, 138 (1993):
//   s_rup = (1 + theta/2) V^(1/3)   (theta in rad).
//
// Hysteresis: a bridge forms when the surfaces touch, holds while s < s_rup and ruptures
// beyond; it does not form again until they touch again. That is per-contact state outliving
// the contact: one bond field, "bridge" (1 while the bridge exists), declared below (history.hpp).
// Pairs up to s_rup apart stay listed (the list range grows by reach()) and the force loop's
// bond pass evaluates the bridged ones that no longer touch.
//
// Coefficients (simulation units d = rho = gamma = 1, engine/units.hpp):
//   capillary_force = 2 pi R gamma_s cos(theta) / (k_n d^n): a plain linear force scale, the
//     one a calibration fits; the Bond number of a controlled-stress run is
//     F_cap / (tau0 d^2) = capillary_force / t*.
//   bridge_volume = V / d^3. From a liquid content: V per bridge ~ phi_l (pi/6) d^3 / (Z/2),
//     phi_l the liquid volume per solid volume, Z the coordination number (each particle's
//     liquid shared among its Z/2 bridges): phi_l = 1% at Z = 6 gives 1.7e-3.
//   contact_angle = theta in rad: sets the rupture distance only (cos(theta) is in the force).
// As for cohesion constant, the slider acts on the repulsive (elastic + dashpot) load, and a
// bridge between separated surfaces carries no tangential force.
#pragma once
#include <cmath>
#include <vector>

#include "engine/contact/contact_spec.hpp"
#include "engine/contact/history.hpp"
#include "engine/param_spec.hpp"

namespace regimemap::engine::contact {

struct CohesionCapillary {
  static constexpr const char* name = "capillary";
  static std::vector<ParamSpec> coefficients() {
    return {coefficient_param("capillary_force", 0.0,
                              "capillary cohesion: bridge force at contact, 2 pi R gamma_s "
                              "cos(theta), R = d/2")
                .unit_of("k_n d^n")
                .range(0, false, INFINITY, false)
                .upper(
                    overlap_bound_force,
                    "overlap_mean_limit^n (0.05^n by default)")
                .why("the bridged equilibrium overlap (F_cap/k_n)^(1/n) must lie inside the "
                     "overlap bound"),
            coefficient_param("bridge_volume", 1e-3,
                              "capillary cohesion: liquid volume per bridge V/d^3 (from a "
                              "liquid content phi_l: phi_l (pi/6) / (Z/2))")
                .unit_of("d^3")
                .range(1e-4, false, 0.05, false)
                .why("pendular bridges: below 1e-4 d^3 the rupture distance is under the "
                     "surface roughness scale; past 0.05 d^3 neighbouring bridges merge "
                     "(funicular regime) and the pair law fails"),
            coefficient_param("contact_angle", 0.0,
                              "capillary cohesion: contact angle theta in rad (sets the "
                              "rupture distance (1 + theta/2) V^(1/3))")
                .unit_of("1")
                .range(0, false, 0.5 * M_PI, true)
                .why("a wetting liquid (theta < pi/2) forms a pulling bridge; Lian et al.'s "
                     "rupture distance is fitted for theta up to about 40 degrees")};
  }
  static std::vector<HistoryField> history() {
    return {{"bridge", 1, PairSwap::keeps, Lifetime::bond}};
  }
  static constexpr int bond_width = 1;
  static CohesionCapillary make(const ContactSpec& s) {
    const double v = s.coefficient("bridge_volume");
    const double theta = s.coefficient("contact_angle");
    return {s.coefficient("capillary_force"), 0.5 * std::sqrt(kRadius / v),
            (1.0 + 0.5 * theta) * std::cbrt(v)};
  }
  static constexpr bool active = true;
  static constexpr double kRadius = 0.5;  // R = d/2 of the mean diameter, d = 1

  double f_cap = 0;      // F(0) = 2 pi R gamma_s cos(theta) (simulation units)
  double s_scale = 0;    // S / s = sqrt(R/V) / 2 (Willett's half-separation)
  double s_rupture = 0;  // (1 + theta/2) V^(1/3)

  // touching: the bridge's force at contact, and the bridge exists
  double pull_off() const { return f_cap; }
  static void on_touch(double* bond) { bond[0] = 1.0; }
  static bool bonded(const double* bond) { return bond[0] != 0.0; }
  // the gap up to which a bridge holds, and so how far beyond contact pairs stay listed
  double reach() const { return s_rupture; }
  // apart (gap s > 0, bridged): the attractive force, or, at s >= s_rup, none and the bridge
  // ruptures (bond cleared)
  double apart_force(double gap, double* bond) const {
    const double s = s_scale * gap;
    const bool holds = gap < s_rupture;
    bond[0] = holds ? 1.0 : 0.0;
    return holds ? f_cap / (1.0 + 2.1 * s + 10.0 * s * s) : 0.0;
  }
  // start-up growth: no force; bridges still form (at zero force) and the list keeps its reach
  void switch_off() { f_cap = 0; }
};

}  // namespace regimemap::engine::contact
