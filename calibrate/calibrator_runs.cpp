// Parameters -> runs: a model's runs at the data's rows (inside the rate-independent limit
// where a row lies below it), in batches counted by the budget, and the shear tests of the
// points of shear to failure.
#include <algorithm>
#include <cmath>
#include <numeric>

#include "calibrate/calibrator.hpp"
#include "calibrate/candidates.hpp"
#include "calibrate/effects.hpp"

namespace regimemap::calibrate::internal {

// mapping: where the row lies below the rate-independent limit, what was simulated instead
RunParams Calibrator::params_for(std::size_t i, const Model& m, const std::vector<double>& th,
                                 std::uint64_t seed_shift, engine::LimitMapping* mapping) const {
  const MeasuredRow& row = data_.rows[i];
  engine::Material mat = data_.material;
  RunParams p = run_settings(opt_);
  p.particles = row_particles_.empty() ? opt_.particles : row_particles_[i];
  p.seed = opt_.seed + seed_shift;
  const Candidate* c = find_candidate(m.name);  // nullptr: the base model
  if (c) apply_to_material(*c, th[1], mat, scales_.overlap_ref);
  mat.mu = th[0];
  set_condition(p, mat, row.mode, row.nu, row.tau0_pa, row.shear_rate);
  if (c) apply_to_run(*c, th[1], p, scales_.force_ref);
  if (c) apply_liquid(*c, data_.liquid_content, p);
  const engine::LimitMapping lm = into_limit(p, opt_);
  if (mapping) *mapping = lm;
  return p;
}

Model Calibrator::make_model(const std::string& name) const {
  Model m;
  m.name = name;
  const engine::Material& mat = data_.material;
  m.params.push_back({"mu", "", "sliding friction (at the reference load for load-dependent)",
                      mat.mu, std::max(0.05, 0.3 * mat.mu), 0.0, 2.0});
  if (name == "base") return m;
  const Candidate* c = find_candidate(name);
  if (!c)
    throw engine::ParamError(
        "candidates", "unknown candidate '" + name + "' (known: " + candidate_names_text() + ")");
  const auto [lo, hi] = candidate_bounds(*c, mat);
  m.params.push_back({c->parameter_name, c->unit, c->meaning, candidate_off_value(*c, mat),
                      candidate_probe_step(*c, mat, scales_.force_ref), lo, hi});
  return m;
}

// Runs every (theta, row) pair in one batch; returns the evaluations in order.
// seed_shift: another packing (the baseline replicate); otherwise common random numbers
std::vector<Evaluation> Calibrator::evaluate(const Model& m,
                                             const std::vector<std::vector<double>>& thetas,
                                             const std::vector<std::size_t>& rows,
                                             std::uint64_t seed_shift) {
  // a point of shear to failure gets its level's preshear run, the same a stress row at
  // sigma_p gets, run through the shear-cell protocol (one test per level and theta), whose
  // stage 1 also serves that stress row
  std::vector<RunParams> runs;
  FailurePointPlan plan;
  // per (theta, row): (from a shear test, index into its slots or into runs)
  // the points first: a steady row is then served by stage 1 of its level's test, if any
  std::vector<std::pair<bool, std::size_t>> at(thetas.size() * rows.size());
  std::vector<RunParams> steady;
  std::vector<std::size_t> steady_at;  // index into at
  for (std::size_t t = 0; t < thetas.size(); ++t)
    for (std::size_t r = 0; r < rows.size(); ++r) {
      const std::size_t i = rows[r], k = t * rows.size() + r;
      RunParams p = params_for(i, m, thetas[t], seed_shift);
      if (is_failure_point(data_.rows[i])) {
        at[k] = {true, plan.add(p, load_ratio(data_.rows[i]),
                                row_packings_.empty() ? 1 : row_packings_[i])};
      } else {
        steady.push_back(std::move(p));
        steady_at.push_back(k);
      }
    }
  for (std::size_t s = 0; s < steady.size(); ++s) {
    if (const auto slot = plan.add_preshear(steady[s])) {
      at[steady_at[s]] = {true, *slot};
    } else {
      at[steady_at[s]] = {false, runs.size()};
      runs.push_back(std::move(steady[s]));
    }
  }
  const batch::BatchResult res = runs.empty() ? batch::BatchResult{} : run_all(runs);
  const std::vector<RunSummary> points = run_failure_points(plan);
  std::vector<Evaluation> out;
  for (std::size_t t = 0; t < thetas.size(); ++t) {
    std::vector<RunSummary> s;
    for (std::size_t k = t * rows.size(); k < (t + 1) * rows.size(); ++k)
      s.push_back(at[k].first ? points[at[k].second] : res.summaries[at[k].second]);
    out.push_back(compare(rows, std::move(s)));
    if (opt_.evaluation_log) {
      json th;
      for (std::size_t k = 0; k < m.params.size(); ++k) th[m.params[k].name] = thetas[t][k];
      const Evaluation& e = out.back();
      // the quantities that carry its chi2: one bistable row (a packing that jammed where the
      // other flows) shows as two quantities far above every other
      json largest = json::array();
      if (e.ok) {
        const std::vector<Quantity> q = quantities(rows);
        std::vector<long> order(e.r.size());
        std::iota(order.begin(), order.end(), 0L);
        auto z = [&](long k) { return std::abs(e.r[k] / e.sigma[k]); };
        std::sort(order.begin(), order.end(), [&](long a, long b) { return z(a) > z(b); });
        for (std::size_t u = 0; u < std::min<std::size_t>(3, order.size()); ++u) {
          const long k = order[u];
          largest.push_back({{"line", data_.rows[q[k].row].line},
                             {"quantity", q[k].what},
                             {"residual_ln", e.r[k]},
                             {"z", e.r[k] / e.sigma[k]}});
        }
      }
      opt_.evaluation_log({{"phase", phase_},
                           {"model", m.name},
                           {"theta", th},
                           {"rows", rows.size()},
                           {"seed_shift", seed_shift},
                           {"ok", e.ok},
                           {"chi2", e.ok && std::isfinite(e.chi2) ? json(e.chi2) : json(nullptr)},
                           {"failure", e.failure},
                           {"largest_residuals", largest},
                           {"runs", runs_},
                           {"elapsed_seconds", elapsed()}});
    }
  }
  return out;
}

// Runs a batch (cached, J at a time or elsewhere) and counts it in the budget's phase.
batch::BatchResult Calibrator::run_all(const std::vector<RunParams>& runs) {
  batch::BatchOptions bo;
  bo.cache_dir = opt_.cache_dir;
  bo.jobs = std::max(1, opt_.jobs);
  bo.runner = opt_.runner;
  bo.elsewhere = opt_.elsewhere;
  const std::size_t runs0 = runs_, ex0 = executed_, ca0 = cached_;
  bo.progress = [&](const batch::BatchProgress& bp) {
    if (!opt_.progress || !bp.run_finished) return;
    CalibrationProgress pr;
    pr.phase = step_.empty() ? phase_ : phase_ + " " + step_;
    pr.runs = runs0 + bp.done;
    pr.executed = ex0 + bp.executed;
    pr.cached = ca0 + bp.cached;
    pr.elapsed_seconds = elapsed();
    opt_.progress(pr);
  };
  const batch::BatchResult res = batch::run_batch(runs, bo);
  runs_ += res.distinct;
  phase_runs_[phase_] += res.distinct;
  executed_ += res.executed;
  cached_ += res.cached;
  failed_ += res.failed;
  return res;
}

// The plan's shear tests, in this process J packings at a time (their stages chain: not for a
// queue), counted in the budget's phase as one run per packing (its 1 + points stages apart).
std::vector<RunSummary> Calibrator::run_failure_points(const FailurePointPlan& plan) {
  if (plan.points() == 0) return {};
  const std::vector<engine::ShearTestParams> tests = plan.tests(opt_.shear_test);
  const std::size_t runs0 = runs_, ex0 = executed_, ca0 = cached_;
  const ShearTestBatch b = run_shear_tests(
      tests, opt_.cache_dir, opt_.jobs,
      [&](std::size_t ran, std::size_t n_cached, std::size_t) {
        if (!opt_.progress) return;
        CalibrationProgress pr;  // (in packings, as the budget counts runs)
        pr.phase = (step_.empty() ? phase_ : phase_ + " " + step_) + " (shear tests)";
        pr.runs = runs0 + ran + n_cached;
        pr.executed = ex0 + ran;
        pr.cached = ca0 + n_cached;
        pr.elapsed_seconds = elapsed();
        opt_.progress(pr);
      },
      plan.packings());
  runs_ += b.runs;
  phase_runs_[phase_] += b.runs;
  shear_phase_tests_[phase_] += b.tests;
  shear_phase_stages_[phase_] += b.stages;
  executed_ += b.runs - b.cached_runs;
  cached_ += b.cached_runs;
  failed_ += b.failed_tests;
  return plan.summaries(b.results);
}

}  // namespace regimemap::calibrate::internal
