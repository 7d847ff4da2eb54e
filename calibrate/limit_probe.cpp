// The rate-independent limit in a calibration: which rows ran inside it, and the probe of the
// chosen model deeper inside.
#include <algorithm>
#include <cmath>

#include "calibrate/calibrator.hpp"
#include "engine/run.hpp"

namespace regimemap::calibrate::internal {

// Which rows run inside the limit, and what was simulated for them (the declared model).
std::vector<std::pair<std::size_t, engine::LimitMapping>> Calibrator::mapped_rows() const {
  std::vector<std::pair<std::size_t, engine::LimitMapping>> out;
  const Model base = make_model("base");
  for (std::size_t i = 0; i < data_.rows.size(); ++i) {
    engine::LimitMapping lm;
    params_for(i, base, {data_.material.mu}, 0, &lm);
    if (lm.mapped) out.push_back({i, lm});
  }
  return out;
}

// The report's `rate_independent_limit`: every mapped row with what was simulated, and the
// probe: one row of the final model (the one at the lowest applied stress, where a cohesive
// force's Bond number is largest) again at t*_sim / 10 and I_sim / 3. It must agree with the
// row's run within their errors (each batch-means error widened by the row's packing scatter).
json Calibrator::limit_report(const Fit& final_fit) {
  const auto mapped = mapped_rows();
  if (mapped.empty()) return json(nullptr);
  json rows = json::array();
  std::size_t probe_row = data_.rows.size();
  for (const auto& [i, lm] : mapped) {
    rows.push_back({{"line", data_.rows[i].line},
                    {"given", {{"tstar", lm.tstar_given}, {"inertial_number", lm.inertial_given}}},
                    {"simulated",
                     {{"tstar", lm.tstar_sim},
                      {"inertial_number", lm.inertial_sim},
                      {"kstar", lm.kstar_sim}}}});
    // the probe reruns a steady row's run; a point of shear to failure's is a shear test
    const bool fitted = std::find(fit_rows_.begin(), fit_rows_.end(), i) != fit_rows_.end() &&
                        !is_failure_point(data_.rows[i]);
    if (fitted &&
        (probe_row == data_.rows.size() || data_.rows[i].tau0_pa < data_.rows[probe_row].tau0_pa))
      probe_row = i;
  }
  json out = {{"overlap_max", opt_.limit.overlap_max},
              {"tstar_max", opt_.limit.tstar_max(data_.material.exponent)},
              {"inertial_max", opt_.limit.inertial_max},
              {"basis",
               "docs/REGIMES.md, \"Stiff particles\": overlaps 1e-3 d against 1e-4 d "
               "and I 0.0095 against 0.003 change mu by -1.4 +- 1.3 % and +1.1 +- "
               "1.2 %, nu by 0.0005 and 0.0017"},
              {"rows", rows}};
  if (probe_row == data_.rows.size()) {
    out["probe"] = nullptr;
    out["summary"] = std::to_string(mapped.size()) +
                     " rows simulated inside the limit; none is fitted, so none was probed";
    return out;
  }
  const std::size_t k =
      std::find(fit_rows_.begin(), fit_rows_.end(), probe_row) - fit_rows_.begin();
  const RunSummary& at_limit = final_fit.eval.runs[k];
  engine::LimitMapping lm;
  const RunParams p = params_for(probe_row, final_fit.model, final_fit.theta, 0, &lm);
  phase_ = "limit probe";
  reserved_ = 0;  // the run kept for it since the plan
  const RunParams q = engine::probe_deeper_in_limit(p, lm);
  const batch::BatchResult res = run_all({q});
  const RunSummary& deeper = res.summaries.at(0);
  json probe = {{"line", data_.rows[probe_row].line},
                {"at",
                 {{"tstar", q.tstar},
                  {"inertial_number", engine::inertial_number(q.tstar, q.kstar)},
                  {"kstar", q.kstar}}}};
  if (deeper.status == "failed" || at_limit.status == "failed") {
    probe["agrees"] = false;
    probe["reason"] = deeper.status == "failed" ? deeper.reason : at_limit.reason;
    out["probe"] = probe;
    out["summary"] = "the probe of the limit failed: " + probe["reason"].get<std::string>();
    return out;
  }
  // stress ratio and solid fraction, the quantities the limit claims independent of t* and I
  auto compare_one = [&](const char* name, double a, double a_se, double b, double b_se,
                         const std::string& scatter_key) {
    const double kap = kappa(probe_row, scatter_key);
    const double d = std::log(b / a);
    const double se = std::sqrt(kap) * std::hypot(a_se / a, b_se / b);
    probe[name] = {{"at_limit", a},     {"at_limit_se", a_se}, {"deeper", b},
                   {"deeper_se", b_se}, {"ln_difference", d},  {"ln_difference_se", se},
                   {"z", d / se}};
    return std::abs(d / se);
  };
  const double z_ratio =
      compare_one("stress_ratio", at_limit.stress_ratio, at_limit.stress_ratio_se,
                  deeper.stress_ratio, deeper.stress_ratio_se, "tau_xy");
  const double z_nu = compare_one("nu", at_limit.nu, at_limit.nu_se, deeper.nu, deeper.nu_se, "nu");
  const bool agrees = z_ratio <= 2.0 && z_nu <= 2.0;
  probe["agrees"] = agrees;
  out["probe"] = probe;
  out["holds"] = agrees;
  out["summary"] = std::to_string(mapped.size()) + " rows simulated inside the limit (t* " +
                   fmt(opt_.limit.tstar_max(data_.material.exponent)) + ", I " +
                   fmt(opt_.limit.inertial_max) + "); the probe at line " +
                   std::to_string(data_.rows[probe_row].line) + " (t* " + fmt(q.tstar) + ", I " +
                   fmt(engine::inertial_number(q.tstar, q.kstar)) + ") " +
                   (agrees ? "agrees within its errors"
                           : "disagrees (|z| " + fmt(std::max(z_ratio, z_nu), 2) +
                                 " > 2): the limit does not hold here; tighten --limit-overlap and "
                                 "--limit-inertial") +
                   " (stress ratio z " + fmt(z_ratio, 2) + ", nu z " + fmt(z_nu, 2) + ")";
  return out;
}

}  // namespace regimemap::calibrate::internal
