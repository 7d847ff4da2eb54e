// The report: the verdict on what is left after the choice, and its tables (parameters, rows,
// the design's power, the held-out residuals).
#include <algorithm>
#include <boost/math/distributions/chi_squared.hpp>
#include <cmath>

#include "calibrate/calibrator.hpp"
#include "calibrate/candidates.hpp"
#include "engine/param_table.hpp"

namespace regimemap::calibrate::internal {

// 7. the report: the chosen model (or the base fit), the verdict on what is left, where the
// runs went
json Calibrator::report(const Loop& loop) const {
  const Fit& fb = loop.fb;
  const std::vector<Fit>& fits = loop.fits;
  const std::vector<Evaluation>& held = loop.held;
  const Evaluation &hb = loop.hb, &e0 = loop.e0, &h0 = loop.h0, &e_all = loop.e_all;
  const std::vector<std::size_t>& all = loop.all;
  const long n = loop.n, n_ic = loop.n_ic;
  const int chosen = loop.chosen;
  const int lo_steps = loop.lo_steps, hi_steps = loop.hi_steps, base_steps = loop.base_steps;
  const double c_hat = loop.c_hat, base_ic = loop.base_ic, base_chi2_ic = loop.base_chi2_ic;
  const json &alternatives = loop.alternatives, &candidates = loop.candidates;
  const std::string& choice_note = loop.choice_note;
  const json &scatter_report = loop.scatter_report, &diagnosis_before = loop.diagnosis_before,
             &diagnosis_base = loop.diagnosis_base, &bistable_at_fit = loop.bistable_at_fit;
  const json& limit = loop.limit;
  const json screening = screening_json(loop);
  json budget = loop.budget;
  const Fit& final_fit = chosen >= 0 ? fits[chosen] : fb;
  const Evaluation& final_held = chosen >= 0 ? held[chosen] : hb;

  // 5. the verdict on what is left
  Evaluation final_all;
  {
    std::vector<RunSummary> s = final_fit.eval.runs;
    if (final_held.ok) s.insert(s.end(), final_held.runs.begin(), final_held.runs.end());
    final_all = compare(all, s);
  }
  const double dof = static_cast<double>(n - final_fit.theta.size());
  const double chi2_dof = final_fit.eval.chi2 / std::max(1.0, dof);
  const double noise = std::sqrt(e0.sigma.squaredNorm() / std::max<long>(1, n));
  const json diagnosis_after = diagnose(final_all, all, e_all.runs);
  // with errors that carry the real scatter between packings, a chi2 the errors make
  // improbable is a residual the model does not explain (not "consistent with the noise")
  const double chi2_p = dof > 0 && std::isfinite(final_fit.eval.chi2)
                            ? boost::math::cdf(boost::math::complement(
                                  boost::math::chi_squared(dof), final_fit.eval.chi2))
                            : NAN;
  const bool unexplained = std::isfinite(chi2_p) ? chi2_p < 0.01 : chi2_dof > 3.0;
  const json power = stated_power(fb, fits, chosen);

  json j;
  j["effect"] = chosen >= 0 ? json(fits[chosen].model.name) : json(nullptr);
  j["parameters"] = parameters_json(final_fit);
  j["alternatives"] = alternatives;  // supported candidates the data cannot tell from the choice
  if (!choice_note.empty()) j["choice_note"] = choice_note;
  j["base_fit"] = {{"parameters", parameters_json(fb)},
                   {"trace", fb.trace},
                   {"converged", fb.converged},
                   {"stop", fb.stop},
                   {"chi2_second_packing", fb.second.ok ? json(fb.second.chi2) : json(nullptr)},
                   {"declared_mu", data_.material.mu},
                   {"aicc", base_ic},
                   {"bic", bic(base_chi2_ic, c_hat, n_ic, 1)},
                   {"chi2", fb.eval.chi2},
                   {"chi2_two_packings", fb.final.chi2},
                   {"chi2_heldout", hb.ok ? json(hb.chi2) : json(nullptr)},
                   {"rms_log_error", rms(fb.eval.r)},
                   {"heldout_rms_log_error", hb.ok ? json(rms(hb.r)) : json(nullptr)},
                   {"heldout_residuals", heldout_residuals_json(hb)}};
  if (!fb.note.empty()) j["base_fit"]["note"] = fb.note;
  j["rms_log_error_before"] = rms(e0.r);
  j["rms_log_error_after"] = rms(final_fit.eval.r);
  j["heldout_rms_log_error_before"] = h0.ok ? json(rms(h0.r)) : json(nullptr);
  j["heldout_rms_log_error_after"] = final_held.ok ? json(rms(final_held.r)) : json(nullptr);
  j["chi2_per_dof_before"] = e0.chi2 / std::max<long>(1, n);
  j["chi2_per_dof_after"] = chi2_dof;
  j["candidates"] = candidates;
  j["overdispersion"] = c_hat;
  j["replicate"] = scatter_report;          // the simulation's scatter between packings, per row
  if (!loop.scatter_at_base_fit.is_null())  // and again where the fits start
    j["replicate"]["at_base_fit"] = loop.scatter_at_base_fit;
  j["power"] = power;
  j["unexplained_residual"] = {
      {"flag", unexplained},
      {"chi2_per_dof", chi2_dof},
      {"chi2_p_value", std::isfinite(chi2_p) ? json(chi2_p) : json(nullptr)},
      {"follows", unexplained && diagnosis_after["pattern"].is_object()
                      ? diagnosis_after["pattern"]["covariate"]
                      : json(nullptr)},
      {"noise_rms_log", noise},
      {"summary", unexplained
                      ? "a residual beyond the uncertainties remains (chi2/dof " + fmt(chi2_dof) +
                            ", p " + fmt(chi2_p, 2) + "), unexplained by the candidates; " +
                            diagnosis_after["summary"].get<std::string>()
                      : "the remaining residual is consistent with the uncertainties "
                        "(chi2/dof " +
                            fmt(chi2_dof) + ", p " + fmt(chi2_p, 2) + ")"}};
  j["diagnosis_before"] = diagnosis_before;
  j["diagnosis_base_fit"] = diagnosis_base;
  j["diagnosis_after"] = diagnosis_after;
  json rows = row_table(fit_rows_, e0, final_fit.eval, false);
  if (!heldout_rows_.empty())
    for (auto& e : row_table(heldout_rows_, h0, final_held, true)) rows.push_back(e);
  if (!limit.is_null()) {  // every mapped row says what was simulated
    for (json& r : rows)
      for (const json& m : limit["rows"])
        if (m["line"] == r["line"]) r["simulated_at"] = m["simulated"];
  }
  j["rows"] = rows;
  j["rate_independent_limit"] = limit;
  j["fit_rows"] = fit_rows_.size();
  j["heldout_rows"] = heldout_rows_.size();
  j["material"] = {{"name", data_.material.name},
                   {"diameter_m", data_.material.diameter_m},
                   {"density_kg_m3", data_.material.density_kg_m3},
                   {"exponent", data_.material.exponent},
                   {"k_n", data_.material.k_n},
                   {"mu", data_.material.mu},
                   {"eps", data_.material.eps}};
  j["settings"] = {{"particles", opt_.particles},
                   {"max_particles", opt_.max_particles},
                   {"run_budget", opt_.run_budget},
                   {"seed", opt_.seed},
                   {"target_se", opt_.target_se},
                   {"max_strain", opt_.max_strain},
                   {"candidates", opt_.candidates},
                   {"engine_version", engine::engine_version()},
                   {"adopt_min_ic_gain", opt_.adopt_min_ic_gain},
                   {"adopt_max_heldout_ratio", opt_.adopt_max_heldout_ratio},
                   {"adopt_max_heldout_noise", opt_.adopt_max_heldout_noise},
                   {"adopt_min_parameter_z", opt_.adopt_min_parameter_z},
                   {"max_row_noise", opt_.max_row_noise},
                   {"screen_min_t", opt_.screen_min_t},
                   {"max_packing_sd", opt_.max_packing_sd}};
  j["runs"] = runs_;
  j["run_budget"] = opt_.run_budget;
  j["runs_by_phase"] = phase_runs_;
  budget["used"] = phase_runs_;
  // points of shear to failure: their shear tests per phase (one run each, within "used") and
  // those tests' stages, run in this process even where the other runs went to a server
  if (!shear_phase_tests_.empty()) {
    budget["shear_tests"] = shear_phase_tests_;
    budget["shear_test_stages"] = shear_phase_stages_;
    budget["shear_tests_ran_here"] = true;
  }
  budget["total"] = runs_;
  j["budget"] = budget;
  j["screening"] = screening;
  j["packings_disagree_at_fit"] = bistable_at_fit;
  j["lm_steps"] = {{"base_fit", base_steps}, {"max", hi_steps}, {"min", lo_steps}};
  j["runs_executed"] = executed_;
  j["runs_cached"] = cached_;
  j["runs_failed"] = failed_;
  j["wall_seconds"] = elapsed();
  return j;
}

// Each held-out quantity's log residual and its error at a model's fit: which rows a model
// fails to predict (the criterion and the held-out rules see only their sum)
json Calibrator::heldout_residuals_json(const Evaluation& h) const {
  json out = json::array();
  if (!h.ok) return out;
  const std::vector<Quantity> q = quantities(heldout_rows_);
  for (std::size_t k = 0; k < q.size() && static_cast<long>(k) < h.r.size(); ++k)
    out.push_back({{"line", data_.rows[q[k].row].line},
                   {"quantity", q[k].what},
                   {"residual_ln", h.r[k]},
                   {"sigma_ln", h.sigma[k]}});
  return out;
}

// What the design could have seen, from the fitted rows' errors (2 s.e., about 95%): the
// smallest uniform change of tau_xy, were mu held; and per candidate, the smallest effect
// parameter that stands out once mu is refit (its sensitivity's part mu cannot absorb), with
// the tau_xy change it makes, and the effect sizes the data rule out when none is adopted.
json Calibrator::stated_power(const Fit& fb, const std::vector<Fit>& fits, int chosen) const {
  const std::vector<Quantity> q = quantities(fit_rows_);
  const Eigen::VectorXd w = fb.eval.sigma.array().inverse().square();
  double wxy = 0;
  std::vector<long> xy;
  for (std::size_t k = 0; k < q.size(); ++k)
    if (q[k].what == "tau_xy") xy.push_back(static_cast<long>(k)), wxy += w[k];
  auto pct = [](double ln_change) { return 100.0 * (std::exp(ln_change) - 1.0); };
  json out = {{"confidence", "2 s.e. (about 95%)"},
              {"uniform_tau_xy_change_pct", wxy > 0 ? json(pct(2.0 / std::sqrt(wxy))) : json()},
              {"uniform_meaning",
               "the smallest change of tau_xy, the same at every fitted row, that the fitted "
               "rows' errors resolve (mu held)"}};
  json cands = json::array();
  for (std::size_t c = 0; c < fits.size(); ++c) {
    const Fit& f = fits[c];
    if (f.J.cols() < 2) continue;
    const Eigen::VectorXd wf = f.eval.sigma.array().inverse().square();
    const Eigen::VectorXd j0 = f.J.col(0), j1 = f.J.col(1);
    const double a00 = j0.dot(wf.asDiagonal() * j0), a01 = j0.dot(wf.asDiagonal() * j1);
    const Eigen::VectorXd perp = a00 > 0 ? Eigen::VectorXd(j1 - (a01 / a00) * j0) : j1;
    const Parameter& ep = f.model.params.back();
    // the effect column's run noise out, as in information()
    const bool resolved = f.resolved.size() > 1 && f.resolved.back();
    const double jn1 = f.J_noise[f.J_noise.size() - 1];
    const double info = perp.dot(wf.asDiagonal() * perp) - jn1 * run_noise_weights(f.eval).sum();
    json e = {{"name", f.model.name}, {"parameter", ep.name}, {"resolved", resolved}};
    if (resolved && info > 0) {
      const double dmin = 2.0 / std::sqrt(info);
      double rms_xy = 0;
      const Eigen::ArrayXd s2 =
          (f.eval.sigma.array().square() - f.eval.meas_rel.array().square()).max(0.0);
      for (long k : xy)  // its noise out too
        rms_xy += std::max(0.0, perp[k] * perp[k] - jn1 * s2[k]) * dmin * dmin / xy.size();
      e["min_detectable_change"] = dmin;
      e["tau_xy_change_rms_pct_at_it"] = pct(std::sqrt(rms_xy));
    }
    if (static_cast<int>(c) != chosen && std::isfinite(f.se.back())) {
      // the 2 s.e. interval of the fitted parameter: sizes outside it are ruled out
      e["ruled_out_beyond"] = {std::max(ep.lo, f.theta.back() - 2 * f.se.back()),
                               std::min(ep.hi, f.theta.back() + 2 * f.se.back())};
      e["off_value"] = ep.start;
    } else if (static_cast<int>(c) != chosen) {
      e["ruled_out_beyond"] = nullptr;
      e["off_value"] = ep.start;
      e["ruled_out_note"] =
          "nothing: the tau change this parameter makes is within the runs' noise here";
    }
    cands.push_back(e);
  }
  out["candidates"] = cands;
  return out;
}

json Calibrator::parameters_json(const Fit& f) const {
  json j = json::object();
  const engine::Material& mat = data_.material;
  for (std::size_t k = 0; k < f.theta.size(); ++k) {
    const Parameter& p = f.model.params[k];
    json e = {{"value", f.theta[k]}, {"se", f.se[k]}, {"meaning", p.meaning}};
    if (!p.unit.empty()) e["unit"] = p.unit;
    if (k < f.se_from.size() && !f.se_from[k].empty()) e["se_from"] = f.se_from[k];
    const Candidate* c = find_candidate(f.model.name);
    if (k > 0 && c && engine::find_param(c->engine_row)->unit == "k_n d^n") {  // in newtons too
      e["value_n"] = f.theta[k] * engine::elastic_force_unit_n(mat);
      e["se_n"] = f.se[k] * engine::elastic_force_unit_n(mat);
    }
    j[p.name] = e;
  }
  if (f.model.name == "load_dependent_friction")
    j["f_ref_n"] = {{"value", scales_.force_ref * engine::elastic_force_unit_n(mat)},
                    {"meaning", "reference load (fixed: geometric mean contact force)"}};
  return j;
}

json Calibrator::row_table(const std::vector<std::size_t>& rows, const Evaluation& before,
                           const Evaluation& after, bool heldout) const {
  json t = json::array();
  const std::vector<Quantity> q = quantities(rows);
  std::map<std::size_t, std::size_t> pos;
  for (std::size_t k = 0; k < rows.size(); ++k) pos[rows[k]] = k;
  for (std::size_t k = 0; k < q.size(); ++k) {
    const MeasuredRow& r = data_.rows[q[k].row];
    const RunSummary& sb = before.runs[pos[q[k].row]];
    json e = {{"line", r.line},
              {"mode", r.mode == engine::Mode::volume ? "volume" : "stress"},
              {"quantity", q[k].what},
              {"shear_rate_s", r.shear_rate},
              {"measured", q[k].measured},
              {"measured_u", q[k].u},
              {"simulated_before", simulated(sb, r, q[k].what).first},
              {"residual_before", before.r[k]},
              {"heldout", heldout},
              {"kstar", sb.params.kstar},
              {"contact_force_mean_n", sb.contact_force_mean * force_unit_n(sb, r)},
              {"inertial_number", inertial_number(sb, r)},
              {"contact_time_ratio", sb.contact_time_ratio}};
    if (r.mode == engine::Mode::volume)
      e["nu"] = r.nu;
    else
      e["tau0_pa"] = r.tau0_pa;
    if (is_failure_point(r)) e["sigma_s_pa"] = r.sigma_s_pa, e["quantity"] = "tau_y";
    for (const auto& [c, v] : r.covariates) e[c] = v;
    if (after.ok) {
      e["simulated_after"] = simulated(after.runs[pos[q[k].row]], r, q[k].what).first;
      e["residual_after"] = after.r[k];
    }
    t.push_back(e);
  }
  return t;
}

}  // namespace regimemap::calibrate::internal
