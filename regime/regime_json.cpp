#include "regime/regime_json.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <stdexcept>

#include "schema/canonical.hpp"

namespace regimemap::regime {

using engine::Mode;
using nlohmann::json;

namespace {

// JSON has no NaN or infinity: such values become null.
json number(double v) {
  return std::isfinite(v) ? json(v) : json(nullptr);
}

const char* mode_name(Mode m) {
  return m == Mode::volume ? "volume" : "stress";
}

json run_use_to_json(const RunUse& u, Mode mode) {
  json j = {{"role", u.role}, {"replica", u.replica}, {"kstar", u.kstar},
            {"key", u.key},   {"status", u.status},   {"used", u.used}};
  if (mode == Mode::stress) j["tstar"] = u.tstar;
  if (!u.reason.empty()) j["reason"] = u.reason;
  j["seed"] = u.seed;
  j["strain"] = number(u.strain);
  j["max_strain"] = number(u.max_strain);
  j["relative_se_yy"] = number(u.relative_se_yy);
  j["target_se"] = number(u.target_se);
  return j;
}

}  // namespace

json classification_to_json(const Classification& c) {
  json j;
  j["mode"] = mode_name(c.mode);
  if (c.mode == Mode::volume)
    j["nu"] = c.nu;
  else
    j["tstar"] = c.tstar;
  j["kstar"] = c.kstar;
  j["regime"] = regime_name(c.regime);
  j["family"] = regime_family(c.best);
  json cand = json::array();
  for (Regime r : c.candidates) cand.push_back(regime_name(r));
  j["candidates"] = cand;
  j["confidence"] = number(c.confidence);
  j["reason"] = c.reason;
  const Evidence& e = c.evidence;
  json ev;
  ev["method"] = e.method;
  ev["slope"] = e.has_slope ? number(e.slope) : json(nullptr);
  ev["slope_se"] = e.has_slope ? number(e.slope_se) : json(nullptr);
  // Student-t degrees of freedom of slope_se (null: normal) and the replicas' scatter ratio
  ev["slope_dof"] = e.has_slope ? number(e.slope_dof) : json(nullptr);
  ev["slope_scatter_ratio"] = e.has_slope ? number(e.slope_scatter_ratio) : json(nullptr);
  ev["replicas"] = e.replicas;
  ev["steady_blocks"] = e.steady_blocks;
  if (c.mode == Mode::stress) {
    ev["nu_sensitivity"] = number(e.nu_sensitivity);
    ev["nu_sensitivity_se"] = number(e.nu_sensitivity_se);
    ev["nu_sensitivity_dof"] = number(e.nu_sensitivity_dof);
    ev["stress_ratio_sensitivity"] = number(e.stress_ratio_sensitivity);
    ev["stress_ratio_sensitivity_se"] = number(e.stress_ratio_sensitivity_se);
    ev["stress_ratio_sensitivity_dof"] = number(e.stress_ratio_sensitivity_dof);
    ev["method_tstar"] = e.method_tstar;
    ev["nu_tstar_sensitivity"] = number(e.nu_tstar_sensitivity);
    ev["nu_tstar_sensitivity_se"] = number(e.nu_tstar_sensitivity_se);
    ev["nu_tstar_sensitivity_dof"] = number(e.nu_tstar_sensitivity_dof);
  }
  ev["contact_time_ratio"] = number(e.contact_time_ratio);
  ev["coordination"] = number(e.coordination);
  ev["inertial_number"] = number(e.inertial_number);
  ev["nu"] = number(e.nu);
  ev["stress_ratio"] = number(e.stress_ratio);
  ev["stress_elastic_scaled"] = {{"yy", number(e.stress_elastic_scaled_yy)},
                                 {"xy", number(e.stress_elastic_scaled_xy)},
                                 {"yy_se", number(e.stress_elastic_scaled_yy_se)},
                                 {"xy_se", number(e.stress_elastic_scaled_xy_se)}};
  ev["stress_inertial_scaled"] = {{"yy", number(e.stress_inertial_scaled_yy)},
                                  {"xy", number(e.stress_inertial_scaled_xy)},
                                  {"yy_se", number(e.stress_inertial_scaled_yy_se)},
                                  {"xy_se", number(e.stress_inertial_scaled_xy_se)}};
  ev["nu_se"] = number(e.nu_se);
  ev["stress_ratio_se"] = number(e.stress_ratio_se);
  ev["coordination_se"] = number(e.coordination_se);
  json runs = json::array();
  for (const RunUse& u : e.runs) runs.push_back(run_use_to_json(u, c.mode));
  ev["runs"] = runs;
  // runs the decisions rest on that stopped at their strain limit short of the s.e. target
  ev["strain_limited_runs"] = std::count_if(e.runs.begin(), e.runs.end(), [](const RunUse& u) {
    return u.used && u.status == "strain_limit";
  });
  ev["notes"] = e.notes;
  j["evidence"] = ev;
  return j;
}

json thresholds_to_json(const Thresholds& t) {
  return {{"quasistatic_slope", t.quasistatic_slope},
          {"inertial_slope", t.inertial_slope},
          {"collisional_contact_time_ratio", t.collisional_contact_time_ratio},
          {"relative_band", t.relative_band},
          {"nu_sensitivity", t.nu_sensitivity},
          {"stress_ratio_sensitivity", t.stress_ratio_sensitivity},
          {"rigid_tstar", t.rigid_tstar},
          {"uncertain_se", t.uncertain_se},
          {"min_relative_se", t.min_relative_se},
          {"strain_limit_se_factor", t.strain_limit_se_factor}};
}

json map_spec_to_json(const MapSpec& s) {
  json j;
  j["mode"] = mode_name(s.mode);
  j[s.mode == Mode::volume ? "nu" : "tstar"] = s.values;
  j["kstar"] = {{"min", s.kstar_min}, {"max", s.kstar_max}, {"count", s.kstar_count}};
  if (s.kstar_count == 1) j["ratio"] = s.ratio;
  j["replicas"] = s.replicas;
  j["refine"] = {{"levels", s.refine_levels}, {"along", refine_along_name(s.refine_along)}};
  engine::RunParams p = s.base;
  p.mode = s.mode;
  json params = schema::canonical_params(p);
  for (const char* k : {"mode", "nu", "tstar", "kstar"}) params.erase(k);
  j["params"] = params;
  j["thresholds"] = thresholds_to_json(s.thresholds);
  return j;
}

namespace {

// [{"regimes": [a, b], "polylines": [[[row value, k*], ...], ...]}]
json coordinate_json(const MapCoordinate& c) {
  return json::array({c[0], c[1]});
}

json boundaries_to_json(const std::vector<Boundary>& boundaries) {
  json bs = json::array();
  for (const Boundary& b : boundaries) {
    json lines = json::array(), brackets = json::array();
    for (std::size_t n = 0; n < b.polylines.size(); ++n) {
      json l = json::array(), br = json::array();
      for (std::size_t v = 0; v < b.polylines[n].size(); ++v) {
        l.push_back(coordinate_json(b.polylines[n][v]));
        const std::optional<Bracket>* k =
            n < b.brackets.size() && v < b.brackets[n].size() ? &b.brackets[n][v] : nullptr;
        if (!k || !*k) {
          br.push_back(nullptr);
          continue;
        }
        const Bracket& x = **k;
        json jb = {{"along", along_name(x.along)},
                   {"lo", coordinate_json(x.lo)},
                   {"hi", coordinate_json(x.hi)}};
        if (x.along == Along::kstar) jb["decades"] = std::log10(x.hi[1] / x.lo[1]);
        br.push_back(std::move(jb));
      }
      lines.push_back(std::move(l));
      brackets.push_back(std::move(br));
    }
    bs.push_back({{"regimes", {regime_name(b.a), regime_name(b.b)}},
                  {"polylines", lines},
                  {"brackets", brackets}});
  }
  return bs;
}

}  // namespace

json map_to_json(const FlowMap& m) {
  json j;
  j["spec"] = map_spec_to_json(m.spec);
  j["values"] = m.values;
  j["kstars"] = m.kstars;
  json pts = json::array();
  for (const MapPoint& p : m.points) {
    json q = classification_to_json(p.classification);
    q["row"] = p.row;
    q["column"] = p.column;
    pts.push_back(std::move(q));
  }
  j["points"] = pts;
  json refined = json::array();
  for (const RefinedPoint& r : m.refined) {
    json q = classification_to_json(r.classification);
    q["along"] = along_name(r.along);
    q["level"] = r.level;
    refined.push_back(std::move(q));
  }
  j["refined"] = refined;
  j["boundaries"] = boundaries_to_json(m.boundaries);
  return j;
}

namespace {

std::string csv_number(double v) {
  if (!std::isfinite(v)) return "";
  char b[32];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
}

std::string csv_text(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string q(1, '"');
  for (char ch : s) {
    if (ch == '"') q += '"';
    q += (ch == '\n' || ch == '\r') ? ' ' : ch;
  }
  q += '"';
  return q;
}

std::string key_of(const Evidence& e, const char* role) {
  for (const RunUse& u : e.runs)
    if (u.role == role) return u.key;
  return "";
}

}  // namespace

std::string map_to_csv(const FlowMap& m) {
  const bool stress = m.spec.mode == Mode::stress;
  std::string out = stress ? "tstar" : "nu";
  out += ",kstar,regime,candidates,confidence,slope,slope_se";
  if (stress)
    out +=
        ",nu_measured,nu_sensitivity,nu_sensitivity_se,stress_ratio,stress_ratio_sensitivity,"
        "stress_ratio_sensitivity_se,inertial_number";
  out +=
      ",stress_elastic_scaled_yy,stress_elastic_scaled_xy,stress_inertial_scaled_yy,"
      "stress_inertial_scaled_xy,contact_time_ratio,coordination,key_lower,key,key_upper,"
      "reason\n";
  // grid points, then the refined ones (in the order they were added)
  auto row = [&](double value, double kstar, const Classification& c) {
    const Evidence& e = c.evidence;
    std::string cand;
    for (Regime r : c.candidates) {
      if (!cand.empty()) cand += '|';
      cand += regime_name(r);
    }
    std::vector<std::string> f = {csv_number(value),
                                  csv_number(kstar),
                                  regime_name(c.regime),
                                  cand,
                                  csv_number(c.confidence),
                                  e.has_slope ? csv_number(e.slope) : "",
                                  e.has_slope ? csv_number(e.slope_se) : ""};
    if (stress)
      for (double v :
           {e.nu, e.nu_sensitivity, e.nu_sensitivity_se, e.stress_ratio, e.stress_ratio_sensitivity,
            e.stress_ratio_sensitivity_se, e.inertial_number})
        f.push_back(csv_number(v));
    for (double v :
         {e.stress_elastic_scaled_yy, e.stress_elastic_scaled_xy, e.stress_inertial_scaled_yy,
          e.stress_inertial_scaled_xy, e.contact_time_ratio, e.coordination})
      f.push_back(csv_number(v));
    f.push_back(key_of(e, "lower"));
    f.push_back(key_of(e, "center"));
    f.push_back(key_of(e, "upper"));
    f.push_back(csv_text(c.reason));
    for (std::size_t i = 0; i < f.size(); ++i) {
      if (i) out += ',';
      out += f[i];
    }
    out += "\n";
  };
  for (const MapPoint& p : m.points) row(p.value, p.kstar, p.classification);
  for (const RefinedPoint& p : m.refined) row(p.value, p.kstar, p.classification);
  return out;
}

namespace {

json fit_to_json(const RheologyFit& f) {
  json j = {{"law", f.law}, {"quantity", f.quantity}, {"ok", f.ok}, {"points", f.points}};
  if (!f.ok) {
    j["why_not"] = f.why_not;
    return j;
  }
  json ps = json::object();
  for (const FitParameter& p : f.parameters)
    ps[p.name] = {{"value", number(p.value)},
                  {"se", number(p.se)},
                  {"ci95", {number(p.ci95_lo), number(p.ci95_hi)}}};
  j["parameters"] = ps;
  j["chi2"] = number(f.chi2);
  j["dof"] = f.dof;
  j["chi2_per_dof"] = number(f.chi2_per_dof);
  j["chi2_p_value"] = number(f.chi2_p_value);
  j["law_error"] = number(f.law_error);
  j["se_scaled_by_chi2"] = f.se_scaled;
  json r = json::array();
  for (double v : f.residual_se) r.push_back(number(v));
  j["residuals_in_se"] = r;
  json band = json::array();  // [I, law, s.e. of the law]
  for (const RheologyFit::BandPoint& b : f.band)
    band.push_back({number(b.inertial_number), number(b.value), number(b.se)});
  j["band"] = band;
  return j;
}

// the fitted value a published one is compared with: a fit of the same stress ratio (Jop's law
// first, then the linear one), or the phi fit
const FitParameter* fitted(const RheologyReport& r, const PublishedValue& v,
                           const RheologyFit** from) {
  std::vector<const RheologyFit*> order;
  if (v.ratio == "mu")
    order = {&r.mu_fit, &r.mu_linear_fit};
  else if (v.ratio == "mu_linear")
    order = {&r.mu_linear_fit};
  else if (v.ratio == "mu_p")
    order = {&r.mu_p_fit, &r.mu_p_linear_fit};
  else
    order = {&r.phi_fit, &r.phi_linear_fit};
  for (const RheologyFit* f : order) {
    if (!f->ok) continue;
    if (const FitParameter* p = f->find(v.quantity)) {
      *from = f;
      return p;
    }
  }
  return nullptr;
}

}  // namespace

json rheology_to_json(const RheologyReport& r) {
  json j;
  j["kind"] = "rheology";
  const RheologySpec& s = r.spec;
  engine::RunParams p = s.base;
  p.mode = Mode::stress;
  p.tstar = s.tstar;
  json params = schema::canonical_params(p);
  for (const char* k : {"mode", "tstar", "kstar", "seed"}) params.erase(k);
  j["spec"] = {{"tstar", s.tstar},    {"axis", s.by_inertial_number ? "inertial" : "kstar"},
               {"lo", s.lo},          {"hi", s.hi},
               {"count", s.count},    {"replicas", s.replicas},
               {"seed", s.base.seed}, {"params", params}};
  json lv = json::array();
  for (const RheologyLevel& l : r.levels)
    lv.push_back({{"kstar", l.kstar},
                  {"inertial_number", number(l.inertial_number)},
                  {"inertial_number_se", number(l.inertial_number_se)},
                  {"mu", number(l.mu)},
                  {"mu_se", number(l.mu_se)},
                  {"mu_p", number(l.mu_p)},
                  {"mu_p_se", number(l.mu_p_se)},
                  {"nu", number(l.nu)},
                  {"nu_se", number(l.nu_se)},
                  {"coordination", number(l.coordination)},
                  {"homogeneous_window_fraction", number(l.homogeneous_window_fraction)},
                  {"local_shear_rate_min", number(l.local_shear_rate_min)},
                  {"local_shear_rate_max", number(l.local_shear_rate_max)},
                  {"bond_order_q6", number(l.bond_order_q6)},
                  {"nu_drift_per_strain_max", number(l.nu_drift_per_strain_max)},
                  {"runs", l.runs},
                  {"failed", l.failed},
                  {"unconverged", l.unconverged},
                  {"pending", l.pending}});
  j["levels"] = lv;
  j["scatter_ratio"] = {
      {"mu", number(r.scatter.mu)}, {"mu_p", number(r.scatter.mu_p)}, {"nu", number(r.scatter.nu)}};
  json fits = json::object();
  for (const auto& [key, f] : r.fits()) fits[key] = fit_to_json(*f);
  j["fits"] = fits;
  json pub = json::array(), cmp = json::array();
  for (const PublishedValue& v : r.published) {
    pub.push_back({{"source", v.source},
                   {"citation", v.citation},
                   {"quantity", v.quantity},
                   {"stress_ratio", v.ratio},
                   {"value", v.value},
                   {"conditions", v.conditions},
                   {"note", v.note},
                   {"checked_against_source_text", v.checked}});
    const RheologyFit* from = nullptr;
    if (const FitParameter* f = fitted(r, v, &from))
      cmp.push_back({{"quantity", v.quantity},
                     {"fit", number(f->value)},
                     {"fit_se", number(f->se)},
                     {"fit_law", from->law},
                     {"published", v.value},
                     {"difference", number(f->value - v.value)},
                     {"difference_in_se", number(f->se > 0 ? (f->value - v.value) / f->se : NAN)},
                     {"source", v.source}});
  }
  j["published"] = pub;
  j["comparison"] = cmp;
  j["notes"] = r.notes;
  return j;
}

std::string rheology_to_markdown(const RheologyReport& r) {
  std::string o;
  char b[512];
  auto line = [&](const char* fmt, auto... a) {
    std::snprintf(b, sizeof b, fmt, a...);
    o += b;
  };
  const RheologySpec& s = r.spec;
  line("# Rheology at t* = %g (mu = %g, eps = %g, %s law, N = %d, %d replicas)\n\n", s.tstar,
       s.base.mu, s.base.eps, s.base.law.c_str(), s.base.particles, s.replicas);
  o += "| k* | I | tau_xy/tau_yy | tau_xy/p | nu | Z | homogeneous windows | Q6 | runs |\n"
       "|---|---|---|---|---|---|---|---|---|\n";
  for (const RheologyLevel& l : r.levels)
    line(
        "| %.4g | %.4g | %.4f +- %.4f | %.4f +- %.4f | %.5f +- %.5f | %.2f | %.0f%% | %.3f | "
        "%d%s |\n",
        l.kstar, l.inertial_number, l.mu, l.mu_se, l.mu_p, l.mu_p_se, l.nu, l.nu_se, l.coordination,
        100 * l.homogeneous_window_fraction, l.bond_order_q6, l.runs,
        l.failed ? (" (" + std::to_string(l.failed) + " failed)").c_str() : "");
  line(
      "\nReplica scatter / batch-means error (sqrt of the pooled Birge ratio): mu %.2f, mu_p %.2f, "
      "nu %.2f\n\n",
      r.scatter.mu, r.scatter.mu_p, r.scatter.nu);
  for (const auto& [key, f] : r.fits()) {
    line("## %s\n\n", f->law.c_str());
    if (!f->ok) {
      line("not fitted: %s\n\n", f->why_not.c_str());
      continue;
    }
    for (const FitParameter& p : f->parameters)
      line("- %s = %.5g +- %.2g (95%%: %.5g .. %.5g)\n", p.name.c_str(), p.value, p.se, p.ci95_lo,
           p.ci95_hi);
    line("- chi2/dof = %.3g (%d points, dof %d; p = %.2g)%s\n", f->chi2_per_dof, f->points, f->dof,
         f->chi2_p_value, f->se_scaled ? "; s.e. scaled by sqrt(chi2/dof)" : "");
    line("- law error (scatter beyond the level errors, for chi2/dof = 1): %.2g\n\n", f->law_error);
  }
  o += "## Published values\n\n| quantity | published | source | conditions | this fit |\n"
       "|---|---|---|---|---|\n";
  for (const PublishedValue& v : r.published) {
    const RheologyFit* from = nullptr;
    const FitParameter* f = fitted(r, v, &from);
    std::string mine = "—";
    if (f) {
      std::snprintf(b, sizeof b, "%.4g +- %.2g (%s)", f->value, f->se, from->quantity.c_str());
      mine = b;
    }
    line("| %s | %g%s | %s | %s | %s |\n", v.quantity.c_str(), v.value,
         v.checked ? "" : " (not checked against the source text here)", v.citation.c_str(),
         v.conditions.c_str(), mine.c_str());
  }
  if (!r.notes.empty()) {
    o += "\n## Notes\n\n";
    for (const std::string& n : r.notes) o += "- " + n + "\n";
  }
  return o;
}

namespace {

// The classification find_boundaries needs (best regime, separating evidence) from a map
// point as stored. Points not done count as failed: they have no crossings yet.
Classification stored_classification(const StoredMapPoint& p, engine::Mode mode) {
  Classification c;
  c.mode = mode;
  auto r = p.status == "done" ? regime_from_name(p.regime) : std::nullopt;
  c.regime = c.best = r.value_or(Regime::failed);
  if (c.best == Regime::uncertain) {
    for (const json& x : p.candidates.is_array() ? p.candidates : json::array())
      if (auto rx = x.is_string() ? regime_from_name(x.get<std::string>()) : std::nullopt)
        c.candidates.push_back(*rx);
    c.best = c.candidates.empty() ? Regime::failed : c.candidates.front();
  }
  const json& e = p.evidence;
  if (!e.is_object()) return c;
  auto num = [&](const char* f) { return e.contains(f) && e[f].is_number(); };
  c.evidence.has_slope = num("slope");
  if (c.evidence.has_slope) c.evidence.slope = e["slope"].get<double>();
  if (num("contact_time_ratio")) c.evidence.contact_time_ratio = e["contact_time_ratio"];
  if (num("nu_sensitivity")) c.evidence.nu_sensitivity = e["nu_sensitivity"];
  return c;
}

}  // namespace

FlowMap stored_flow_map(const StoredMap& m) {
  FlowMap fm;
  fm.spec.mode = m.mode == "stress" ? engine::Mode::stress : engine::Mode::volume;
  fm.spec.refine_levels = m.refine_levels;
  fm.spec.refine_along = m.refine_along;
  fm.spec.ratio = m.ratio;
  const std::size_t rows = m.axis_values.size(), cols = m.kstar_values.size();
  if (m.points.size() != rows * cols) return fm;
  // rows in increasing order, as find_boundaries and the refinement join neighbouring rows
  std::vector<std::size_t> order(rows), rank(rows);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return m.axis_values[a] < m.axis_values[b];
  });
  for (std::size_t i = 0; i < rows; ++i) {
    rank[order[i]] = i;
    fm.values.push_back(m.axis_values[order[i]]);
  }
  fm.kstars = m.kstar_values;
  std::vector<MapPoint> points(rows * cols);
  for (const auto& p : m.points) {
    const auto row = static_cast<std::size_t>(p.row), col = static_cast<std::size_t>(p.col);
    if (row >= rows || col >= cols) return fm;
    MapPoint& q = points[rank[row] * cols + col];
    q.row = rank[row];
    q.column = col;
    q.value = m.axis_values[row];
    q.kstar = m.kstar_values[col];
    q.classification = stored_classification(p, fm.spec.mode);
  }
  fm.points = std::move(points);
  for (const StoredRefinedPoint& r : m.refined) {
    RefinedPoint q;
    q.along = r.along;
    q.value = r.value;
    q.kstar = r.kstar;
    q.level = r.level;
    q.classification = stored_classification(r, fm.spec.mode);
    fm.refined.push_back(std::move(q));
  }
  return fm;
}

json stored_boundary_lines(const StoredMap& m) {
  const FlowMap fm = stored_flow_map(m);
  if (fm.points.empty()) return json::array();
  return boundaries_to_json(find_boundaries(fm));
}

}  // namespace regimemap::regime
