// The calibration's candidate effects, described once (issue 33 §5). Each is one parameter on
// top of the refitted friction: an engine sub-model's coefficient, switched on with its
// sub-model, or a property of the declared material. The calibration's models, its screening
// signatures, `synthesize`'s hidden effects, the CLI's help, the API's schema (and through it the
// page's choices) and docs/CALIBRATION.md's list are made from this table. A parameter's physical
// range is the engine parameter table's row; a candidate may search a narrower range, with the
// reason beside it.
#pragma once
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "engine/params.hpp"
#include "engine/units.hpp"

namespace regimemap::calibrate {

struct Candidate {
  std::string name;   // as requests and reports name it: load_dependent_friction
  std::string label;  // what a user reads: "load-dependent friction mu ~ F_n^(alpha-1)"
  // the engine parameter-table row its parameter is (friction_alpha, cohesion_force, eps, ...)
  std::string engine_row;
  // "<slot> <sub-model>" it switches on ("friction load_dependent"); empty for a material
  // property (eps, exponent, polydispersity), which changes the declared material instead
  std::string sub_model;
  std::string parameter_name;  // in the report: alpha, cohesion_force, rolling_mu, eps, ...
  std::string unit;            // "" or "F_c/(k_n d^n)"
  std::string meaning;
  // the search range inside the engine's, where narrower: [search_lo, search_hi_fraction x the
  // engine's upper bound]; NAN: the engine's own bound
  double search_lo = NAN, search_hi = NAN, search_hi_fraction = 1.0;
  std::string search_why;
  // the first probe step from "off": in the parameter's units, or for a force (unit k_n d^n)
  // a fraction of the data's mean contact force; its sign turns where it would leave the range
  double probe_step = 0;
  // the covariates of the diagnosis its effect moves the residual along ("offset": a series'
  // weighted mean), strongest first: the screening fits first what the residual points to
  std::vector<std::string> signature;
  bool hideable = true;  // synthesize can hide it in a data set
  // its effect on the stress acts through the rate or the stiffness (the inertial number, t*):
  // where every row runs inside the rate-independent limit at one (t*_sim, I_sim) it moves
  // every row alike, as mu does, and the residual's patterns along the measured rate and
  // stress are not its (selection.cpp puts it last there)
  bool acts_through_rate_or_stiffness = false;
  bool needs_liquid = false;  // a liquid-bridge effect: none in a material declared dry
  // a pull-off force between grains: it holds shear at zero load, so a yield locus's cohesion
  // intercept tau_c grows with it nearly in proportion (Rumpf: tau_c ~ nu Z F tan(phi) /
  // (pi d^2)); the fit's scan goes where the measured tau_c says (fitting.cpp)
  bool pull_off = false;
};

const std::vector<Candidate>& candidate_table();
const std::vector<std::string>& candidate_names();
std::string candidate_names_text();  // "a, b, c" for messages
// nullptr for a name not in the table
const Candidate* find_candidate(const std::string& name);

// The parameter's value with the effect off (alpha 1, no pull-off, the declared eps, n or w).
double candidate_off_value(const Candidate& c, const engine::Material& declared);
// The first probe step (force_ref: the baseline's mean contact force / (k_n d^n)).
double candidate_probe_step(const Candidate& c, const engine::Material& declared, double force_ref);
// Its search bounds for this material: the engine's range (for the material's law), narrowed
// where the candidate says.
std::pair<double, double> candidate_bounds(const Candidate& c, const engine::Material& declared);

// A material candidate changes the material before the run is made from it (contact_exponent
// keeps the force at the typical overlap x = d * overlap_ref: k_n' x^n' = k_n x^n).
void apply_to_material(const Candidate& c, double value, engine::Material& m, double overlap_ref);
// A sub-model candidate switches its sub-model on with the value (load-dependent friction also
// takes its reference load F_ref / (k_n d^n)).
void apply_to_run(const Candidate& c, double value, engine::RunParams& p, double friction_fref);

// A liquid-bridge candidate's bridge volume V/d^3 from the material's liquid content phi_l
// (liquid per solid volume), each particle's liquid shared among its Z/2 bridges:
// phi_l (pi/6) / (Z/2), Z = kBridgesPerParticle; clamped to the engine's pendular range
// (1e-4 to 0.05 d^3: a liquid content of 0.29 fills it).
constexpr double kBridgesPerParticle = 6;  // a random packing's neighbours within a bridge's reach
double bridge_volume_of_liquid(double liquid_content);
// Sets it where the candidate needs a liquid and the content is declared above 0; else the
// engine's default bridge stays.
void apply_liquid(const Candidate& c, double liquid_content, engine::RunParams& p);

}  // namespace regimemap::calibrate
