#include "calibrate/candidates.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "engine/param_table.hpp"

namespace regimemap::calibrate {

const std::vector<Candidate>& candidate_table() {
  static const std::vector<Candidate> table = [] {
    std::vector<Candidate> t;
    Candidate c;
    c = Candidate{};
    c.name = "load_dependent_friction";
    c.probe_step = -0.3;
    c.label = "load-dependent friction μ ∝ F_n^(α−1)";
    c.engine_row = "friction_alpha";
    c.sub_model = "friction load_dependent";
    c.parameter_name = "alpha";
    c.meaning = "mu = mu0 (F_n/F_ref)^(alpha-1)";
    c.search_lo = 0.1, c.search_hi = 1.5;
    c.search_why =
        "the asperity models' range (Archard: 2/3 to 1); beyond it the fit follows "
        "run noise";
    c.signature = {"ln_contact_force", "ln_stress", "nu", "ln_inertial_number"};
    t.push_back(c);
    c = Candidate{};
    c.name = "cohesion";
    c.probe_step = 0.5;
    c.label = "cohesion (constant pull-off force)";
    c.engine_row = "cohesion_force";
    c.sub_model = "cohesion constant";
    c.parameter_name = "cohesion_force";
    c.unit = "F_c/(k_n d^n)";
    c.meaning = "constant pull-off force";
    c.search_hi_fraction = 0.9;
    c.search_why = "a margin inside the overlap bound, where a step would leave the range";
    // on a yield locus a pull-off force holds shear at any load (the intercept tau_c), so a
    // cohesionless model's ln residual at points of shear to failure rises with sigma_S/sigma_p
    // and sets them apart from the steady rows (calibrate/yield_rows.hpp)
    c.signature = {"ln_contact_force",   "ln_stress",  "nu",
                   "ln_inertial_number", "load_ratio", "failure_point"};
    c.pull_off = true;
    t.push_back(c);
    c = Candidate{};
    c.name = "capillary_cohesion";
    c.probe_step = 0.5;
    c.label = "capillary cohesion (liquid bridges, Willett et al. 2000)";
    c.engine_row = "capillary_force";
    c.sub_model = "cohesion capillary";
    c.parameter_name = "capillary_force";
    c.unit = "F_cap/(k_n d^n)";
    c.meaning =
        "liquid-bridge force at contact 2 pi R gamma_s cos(theta); bridge volume from "
        "material.liquid_content (the engine's default where undeclared), contact angle 0";
    c.search_hi_fraction = 0.9;
    c.search_why = "a margin inside the overlap bound, where a step would leave the range";
    c.signature = {"ln_contact_force",   "ln_stress",  "nu",
                   "ln_inertial_number", "load_ratio", "failure_point"};  // as cohesion's
    c.needs_liquid = true;
    c.pull_off = true;
    t.push_back(c);
    c = Candidate{};
    c.name = "rolling_resistance";
    c.probe_step = 0.05;
    c.label = "rolling resistance";
    c.engine_row = "rolling_mu";
    c.sub_model = "rolling constant_torque";
    c.parameter_name = "rolling_mu";
    c.meaning = "rolling torque mu_r R* F_n";
    c.search_hi = 0.5;
    c.search_why = "measured rolling friction of real grains is below 0.1";
    c.signature = {"offset", "nu", "ln_contact_force", "ln_stress"};
    t.push_back(c);
    c = Candidate{};
    c.name = "restitution";
    c.probe_step = -0.2;
    c.label = "restitution ε";
    c.engine_row = "eps";
    c.parameter_name = "eps";
    c.meaning = "normal restitution";
    c.search_lo = 0.05;
    c.search_why = "below 0.05 the dashpot is overdamped for the law's time step";
    c.signature = {"ln_inertial_number", "ln_contact_time_ratio", "ln_shear_rate", "nu"};
    c.hideable = false;
    c.acts_through_rate_or_stiffness = true;
    t.push_back(c);
    c = Candidate{};
    c.name = "contact_exponent";
    c.probe_step = 0.25;
    c.label = "contact-law exponent n";
    c.engine_row = "exponent";
    c.parameter_name = "exponent";
    c.meaning = "normal contact law exponent n";
    c.search_lo = 0.8, c.search_hi = 2.5;
    c.search_why = "the laws of real contacts (linear to Hertz and rough-surface laws)";
    c.signature = {"ln_stress", "ln_contact_force", "ln_contact_time_ratio", "nu"};
    c.hideable = false;
    c.acts_through_rate_or_stiffness = true;
    t.push_back(c);
    c = Candidate{};
    c.name = "polydispersity";
    c.probe_step = 0.1;
    c.label = "size spread (diameters uniform in d(1 ± w))";
    c.engine_row = "polydispersity";
    c.parameter_name = "polydispersity";
    c.meaning = "diameters uniform in d (1 +- w)";
    c.search_hi = 0.45;
    c.search_why = "a margin inside 0.5, where the smallest sphere has zero size";
    c.signature = {"nu", "offset", "ln_stress"};
    t.push_back(c);
    for (const Candidate& x : t)
      if (!engine::find_param(x.engine_row))
        throw std::logic_error("candidate " + x.name + ": no engine row " + x.engine_row);
    return t;
  }();
  return table;
}

const std::vector<std::string>& candidate_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    for (const Candidate& c : candidate_table()) n.push_back(c.name);
    return n;
  }();
  return names;
}

std::string candidate_names_text() {
  std::string s;
  for (const std::string& n : candidate_names()) s += (s.empty() ? "" : ", ") + n;
  return s;
}

const Candidate* find_candidate(const std::string& name) {
  for (const Candidate& c : candidate_table())
    if (c.name == name) return &c;
  return nullptr;
}

namespace {
engine::RunParams run_of(const engine::Material& m) {
  engine::RunParams p;
  engine::apply_material(p, m, 1.0);
  return p;
}
}  // namespace

double candidate_off_value(const Candidate& c, const engine::Material& declared) {
  if (c.engine_row == "eps") return declared.eps;
  if (c.engine_row == "exponent") return declared.exponent;
  if (c.engine_row == "polydispersity") return declared.polydispersity;
  return engine::find_param(c.engine_row)->default_value;  // the sub-model's "off"
}

double candidate_probe_step(const Candidate& c, const engine::Material& declared,
                            double force_ref) {
  const bool force = engine::find_param(c.engine_row)->unit == "k_n d^n";
  const double step = force ? c.probe_step * force_ref : c.probe_step;
  const double off = candidate_off_value(c, declared);
  const auto [lo, hi] = candidate_bounds(c, declared);
  return off + step < lo || off + step > hi ? -step : step;
}

std::pair<double, double> candidate_bounds(const Candidate& c, const engine::Material& declared) {
  const engine::ParamSpec& s = *engine::find_param(c.engine_row);
  const engine::RunParams p = run_of(declared);
  double lo = s.lo, hi = s.hi_of ? s.hi_of(p) : s.hi;
  if (std::isfinite(c.search_lo)) lo = std::max(lo, c.search_lo);
  if (std::isfinite(c.search_hi)) hi = std::min(hi, c.search_hi);
  return {lo, hi * c.search_hi_fraction};
}

void apply_to_material(const Candidate& c, double value, engine::Material& m, double overlap_ref) {
  if (!c.sub_model.empty()) return;
  if (c.engine_row == "eps") {
    m.eps = value;
  } else if (c.engine_row == "polydispersity") {
    m.polydispersity = value;
  } else if (c.engine_row == "exponent") {
    const double x = m.diameter_m * overlap_ref;
    m.k_n *= std::pow(x, m.exponent - value);
    m.exponent = value;
  } else {
    throw std::logic_error("candidate " + c.name + ": no material property " + c.engine_row);
  }
}

void apply_to_run(const Candidate& c, double value, engine::RunParams& p, double friction_fref) {
  if (c.sub_model.empty()) return;
  const std::size_t space = c.sub_model.find(' ');
  const std::string slot = c.sub_model.substr(0, space), model = c.sub_model.substr(space + 1);
  if (slot == "friction")
    p.friction = model;
  else if (slot == "cohesion")
    p.cohesion = model;
  else if (slot == "rolling")
    p.rolling = model;
  else
    throw std::logic_error("candidate " + c.name + ": no slot " + slot);
  p.set_coefficient(c.engine_row, value);
  if (c.engine_row == "friction_alpha") p.set_coefficient("friction_fref", friction_fref);
}

double bridge_volume_of_liquid(double liquid_content) {
  return std::clamp(liquid_content * (M_PI / 6) / (kBridgesPerParticle / 2), 1e-4, 0.05);
}

void apply_liquid(const Candidate& c, double liquid_content, engine::RunParams& p) {
  if (c.needs_liquid && liquid_content > 0)
    p.set_coefficient("bridge_volume", bridge_volume_of_liquid(liquid_content));
}

}  // namespace regimemap::calibrate
