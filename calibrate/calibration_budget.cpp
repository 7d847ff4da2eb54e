// The run budget: what each part of the loop costs in runs, planned and said before the first
// run, and its estimated CPU time.
#include <algorithm>
#include <cstdio>
#include <map>
#include <numeric>

#include "calibrate/calibrator.hpp"
#include "calibrate/effects.hpp"
#include "engine/run_cost.hpp"

namespace regimemap::calibrate::internal {

std::size_t Calibrator::all_runs() const {
  std::vector<std::size_t> all(data_.rows.size());
  std::iota(all.begin(), all.end(), 0);
  return evaluation_runs(data_, all);
}

// the base fit: mu's probe, `steps` LM steps (the response surface one of them), the ends
std::size_t Calibrator::base_fit_runs(int steps) const {
  return nf() * (1 + static_cast<std::size_t>(steps)) + nf() + 2 * nh();
}

// a candidate's fit: its probe, `steps` LM steps, the ends
std::size_t Calibrator::candidate_fit_runs(int steps) const {
  return nf() * (1 + static_cast<std::size_t>(steps)) + nf() + 2 * nh();
}

BudgetNeeds Calibrator::needs() const {
  const std::size_t C = opt_.candidates.size();
  const int lo = std::max(1, opt_.min_iterations), hi = std::max(lo, opt_.max_iterations);
  BudgetNeeds b;
  const std::size_t probe = probe_runs();
  const std::size_t RR = all_runs();  // one evaluation of every row, in runs
  b.least = 2 * RR + base_fit_runs(lo) + probe;
  b.error_model_typical = 2 * ((RR + 2) / 3);
  b.full = 2 * RR + b.error_model_typical + base_fit_runs(hi) + C * candidate_fit_runs(hi) + probe;
  return b;
}

// 0. the budget, planned before any run. The least a calibration is: the baseline at two
// packings and the base fit; what every candidate fitted needs besides, with an error model
// that gives a third of the rows two more packings.
void Calibrator::plan_budget(Loop& loop) {
  const std::size_t R = data_.rows.size();
  const std::size_t RR = all_runs();  // one evaluation of every row, in runs
  const std::size_t C = opt_.candidates.size();
  const int lo_steps = std::max(1, opt_.min_iterations);
  const int hi_steps = std::max(lo_steps, opt_.max_iterations);
  const BudgetNeeds bn = needs();
  const std::size_t least = bn.least, error_model_typical = bn.error_model_typical, full = bn.full;
  if (opt_.run_budget < least)
    throw engine::ParamError(
        "run_budget", "run_budget must cover at least the baseline at two packings (" +
                          std::to_string(2 * RR) + " runs for " + std::to_string(R) +
                          " rows) and the base fit (" + std::to_string(base_fit_runs(lo_steps)) +
                          "): at least " + std::to_string(least) + ", got " +
                          std::to_string(opt_.run_budget) +
                          "; fitting every candidate needs about " + std::to_string(full));
  json budget = {
      {"limit", opt_.run_budget},
      {"least", least},
      {"full", full},
      {"per_run_kind",
       {{"baseline", 2 * RR},
        {"error_model_typical", error_model_typical},
        {"base_fit", {{"min", base_fit_runs(lo_steps)}, {"max", base_fit_runs(hi_steps)}}},
        {"candidate_fit",
         {{"min", candidate_fit_runs(lo_steps)}, {"max", candidate_fit_runs(hi_steps)}}}}}};
  {
    std::string note = "budget " + std::to_string(opt_.run_budget) + " runs: baseline " +
                       std::to_string(2 * RR) + ", error model as needed (typically " +
                       std::to_string(error_model_typical) + "), base fit " +
                       std::to_string(base_fit_runs(lo_steps)) + "-" +
                       std::to_string(base_fit_runs(hi_steps)) + ", " +
                       std::to_string(candidate_fit_runs(lo_steps)) + "-" +
                       std::to_string(candidate_fit_runs(hi_steps)) +
                       " per candidate fitted, in the order the residual points to";
    if (opt_.run_budget < full)
      note += "; fitting all " + std::to_string(C) + " candidates would need about " +
              std::to_string(full) + " (--run-budget " + std::to_string(full) +
              "): the screening decides which are fitted";
    const json cost = calibration_cost(data_, opt_);
    char cb[240];
    std::snprintf(cb, sizeof cb,
                  "; estimated %.3g CPU-hours at N %d (%.3g per run at the dearest row), at most "
                  "%.3g where rows are raised to --max-particles %d",
                  cost["cpu_hours"].get<double>(), opt_.particles,
                  cost["dearest_row_cpu_hours"].get<double>(),
                  cost["cpu_hours_at_most"].get<double>(), opt_.max_particles);
    note += cb;
    budget["cost_estimate"] = cost;
    budget["plan_note"] = note;
    if (opt_.progress) {
      CalibrationProgress pr;
      pr.phase = "plan";
      pr.note = note;
      opt_.progress(pr);
    }
  }
  loop.lo_steps = lo_steps;
  loop.hi_steps = hi_steps;
  loop.budget = std::move(budget);
}

}  // namespace regimemap::calibrate::internal

namespace regimemap::calibrate {

using engine::RunParams;

BudgetNeeds budget_needs(const Dataset& data, const CalibrationOptions& options) {
  internal::Calibrator c(data, options);
  c.split_rows();
  return c.needs();
}

nlohmann::json calibration_cost(const Dataset& data, const CalibrationOptions& options) {
  engine::RunCostEstimator estimate;
  // per run at N particles: a level's shear test (its preshear and every point's stage 2, at
  // sigma_S for the protocol's strain), which also serves the level's preshear row, or another
  // steady row's; returns (dearest, mean) in CPU-hours
  auto per_run = [&](int particles) {
    auto row_params = [&](const MeasuredRow& row) {
      RunParams p = run_settings(options);
      p.particles = particles;
      set_condition(p, data.material, row.mode, row.nu, row.tau0_pa, row.shear_rate);
      into_limit(p, options);
      return p;
    };
    std::map<std::size_t, double> test_cpu_hours;  // by the level's preshear row
    for (std::size_t i = 0; i < data.rows.size(); ++i) {
      const MeasuredRow& row = data.rows[i];
      if (!is_failure_point(row)) continue;
      RunParams p = row_params(row);
      const std::size_t level = preshear_row_of(data, i);
      if (!test_cpu_hours.count(level)) test_cpu_hours[level] = estimate(p).cpu_hours;
      p.tstar *= load_ratio(row);
      p.max_strain = options.shear_test.failure_strain;
      test_cpu_hours[level] += estimate(p).cpu_hours;
    }
    std::vector<double> run_cpu_hours;
    for (const auto& [level, h] : test_cpu_hours) run_cpu_hours.push_back(h);
    for (std::size_t i = 0; i < data.rows.size(); ++i)
      if (!is_failure_point(data.rows[i]) && !test_cpu_hours.count(i))
        run_cpu_hours.push_back(estimate(row_params(data.rows[i])).cpu_hours);
    double dearest = 0, mean = 0;
    for (double h : run_cpu_hours) dearest = std::max(dearest, h), mean += h;
    if (!run_cpu_hours.empty()) mean /= static_cast<double>(run_cpu_hours.size());
    return std::pair<double, double>{dearest, mean};
  };
  const auto [dearest, mean] = per_run(options.particles);
  // the error model (and a row that turns bistable later) may run a row at up to 4x N per
  // raise, to max_particles: every run at that N bounds the cost
  const double dearest_at_most = per_run(std::max(options.particles, options.max_particles)).first;
  return {{"runs", options.run_budget},
          {"cpu_hours", dearest * static_cast<double>(options.run_budget)},
          {"cpu_hours_at_most", dearest_at_most * static_cast<double>(options.run_budget)},
          {"mean_row_cpu_hours", mean},
          {"dearest_row_cpu_hours", dearest},
          {"particles", options.particles},
          {"max_particles", options.max_particles},
          {"ns_per_particle_step", engine::kNsPerParticleStep}};
}

}  // namespace regimemap::calibrate
