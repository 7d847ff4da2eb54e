// The calibration loop of DESIGN §8: baseline with the declared properties, diagnosis of the
// residual against covariates, fits of the base parameter (mu) and of each candidate effect
// (Levenberg-Marquardt on log residuals, finite-difference sensitivities from runs with common
// random numbers), choice by information criterion and held-out error, and the report as JSON.
// Runs go through batch::run_batch, so they are cached on disk and run J at a time, or go to a
// server's queue (CalibrationOptions::elsewhere).
#pragma once
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "batch/run_batch.hpp"
#include "calibrate/candidates.hpp"
#include "calibrate/dataset.hpp"
#include "engine/rate_independent_limit.hpp"
#include "engine/shear_test.hpp"

namespace regimemap::calibrate {

struct CalibrationProgress {
  std::string phase;  // baseline | base fit | candidate <name> | held-out
  std::size_t runs = 0, executed = 0, cached = 0;
  double elapsed_seconds = 0;
  std::string note;  // the budget's plan, said before the first run; empty otherwise
};

struct CalibrationOptions {
  int particles = 250;     // small N: the error budget is set by the data's uncertainty
  std::uint64_t seed = 1;  // one seed for every run: common random numbers
  double target_se = 0.03;
  double max_strain = 30;
  int min_blocks = 8;
  double block_strain = 1.0;
  std::vector<std::string> candidates = candidate_names();
  std::string heldout = "auto";  // auto (the heldout column, else every third row) | none
  int jobs = 1;
  std::string cache_dir;  // run summaries <key>.json; empty: no cache
  // LM steps per fit (the response-surface step counts as one), as many as the run budget
  // allows, at least min_iterations; a fit stops before when chi2 stops falling (< 1%). With 3
  // the hidden-friction set's cohesion fit ended unconverged (held-out 0.103 against 0.084 at 5)
  int max_iterations = 5;
  int min_iterations = 1;
  // runs the whole calibration may take: a hard limit, planned before the first run (report.json
  // `budget`: planned and used per phase). The error model (more packings where they disagree,
  // more particles where they stay bistable) comes first; then the base fit and the fits of the
  // candidates in the order the base fit's residual points to, while the budget lasts.
  std::size_t run_budget = 200;
  int max_particles = 1000;     // the most a bistable row is raised to (4x per step)
  double max_packing_sd = 0.2;  // ln-scatter between packings that calls for more particles
  // the largest stated noise (measurement and simulation, ln units) a kept row may carry where
  // the simulation's part is the larger: such a row is rerun at more particles, and set aside
  // with its reason where it stays above (a row whose measurement alone is less certain keeps
  // the measurement's error)
  double max_row_noise = 0.1;
  // where the base fit's chi2 is consistent with the errors (p >= 0.05), a candidate is fitted
  // only when the residual shows a pattern of its signature with at least this |t|, corrected
  // for the number of relations the strongest is taken from (Sidak: for one relation, this)
  double screen_min_t = 2.0;
  // adoption: information criterion better by at least this much than the base fit, and the
  // held-out error at most this fraction of the base fit's (or its chi2's fall significant at
  // adopt_min_parameter_z)
  double adopt_min_ic_gain = 10.0;
  double adopt_max_heldout_ratio = 0.75;
  double adopt_max_heldout_noise = 3.0;  // and at most this many times the held-out noise
  double adopt_min_parameter_z = 2.0;    // and the effect's parameter this many s.e. from "off"
  // two supported candidates within this much QAICc of each other both have substantial
  // support (Burnham & Anderson 2002, sec. 2.6): neither is adopted, both are named
  double adopt_min_ic_separation = 2.0;
  // stress rows whose t* and I both lie below the rate-independent limit (a powder tester's
  // t* ~ 1e-7, I ~ 1e-6) are simulated inside it, each effect's force kept at its Bond number
  // (engine/rate_independent_limit.hpp); false: every row at its own values
  bool rate_independent_limit = true;
  engine::RateIndependentLimit limit;
  // The shear-cell protocol's settings for rows of shear to failure (calibrate/yield_rows.hpp);
  // its preshear and load_ratios are each level's, set per evaluation, but for the preshear's
  // target_se_nu: stage 2 starts only from a stage 1 that converged in nu too, which at the
  // calibration's small N may need a looser target than the engine's (the steady rows' runs
  // count at their strain limit). Shear tests run in this process `jobs` at a time, also where
  // `elsewhere` is set (their stages chain), cached in cache_dir as shear-<key>.json.
  engine::ShearTestParams shear_test;
  std::function<void(const CalibrationProgress&)> progress;
  // set: called once per evaluation as it is made (phase, model, its parameters, chi2, runs,
  // elapsed seconds), so a calibration stopped part way keeps what its fits found
  std::function<void(const nlohmann::json&)> evaluation_log;
  batch::Runner runner;  // empty: the engine
  // set: the runs go there instead (a server's queue: worker/service_runs.hpp), jobs unused
  batch::RunElsewhere elsewhere;
};

// The run budget these data need: at least `least` (the baseline at two packings and the base
// fit at min_iterations steps; a smaller budget is refused before any run), about `full` to
// probe and fully fit every candidate with an error model that gives a third of the rows two
// more packings. Throws engine::ParamError where the rows cannot be calibrated at all.
struct BudgetNeeds {
  std::size_t least = 0, full = 0, error_model_typical = 0;
};
BudgetNeeds budget_needs(const Dataset& data, const CalibrationOptions& options);

// What the budget's runs cost at most, estimated before any run (engine/run_cost.hpp): every run
// (a steady row's, or a level's shear test: its preshear and each point's stage 2) at the
// calibration's N and strain limit with the declared properties, the budget's runs at the
// dearest run's cost (rows raised to more particles cost more, so this is the first
// estimate, not a bound). JSON {runs, cpu_hours, dearest_row_cpu_hours, ns_per_particle_step}.
nlohmann::json calibration_cost(const Dataset& data, const CalibrationOptions& options);

// What every calibration run takes from the options (one place: the cache keys of the loop, of
// the plan's pilot and of the shear tests must agree): N, seed, the steady-state settings, one
// thread.
engine::RunParams run_settings(const CalibrationOptions& o);

// Maps a row's run into the rate-independent limit where the options ask for it and it lies
// below (a volume row, or one above either limit, is left as it is).
inline engine::LimitMapping into_limit(engine::RunParams& p, const CalibrationOptions& o) {
  return o.rate_independent_limit ? engine::map_into_rate_independent_limit(p, o.limit)
                                  : engine::LimitMapping{};
}

// Throws DatasetError / engine::ParamError for unusable input, std::runtime_error when the
// declared properties cannot be simulated at some row (the message names its line).
nlohmann::json run_calibration(const Dataset& data, const CalibrationOptions& options);

// The declared properties at every row, one packing: the runs (and cache keys) the baseline
// makes and its comparison, per quantity {line, quantity, measured, simulated, residual (ln
// sim/measured), sigma, sim_rel_se}, and the runs it took (shear tests and their stages apart).
nlohmann::json evaluate_declared(const Dataset& data, const CalibrationOptions& options);

// calibrate --plan: which rows would best separate the candidates. A pilot of the baseline and
// of one probe step of mu and of each candidate (one packing each, common random numbers) at
// a grid of conditions: nu at the lowest, middle and highest shear rate of the data, and
// controlled stress tau0 over 1.5 decades about the baseline's stress at nu 0.57, and points of
// shear to failure at those levels (PlanOptions::load_ratios; a point comes with its level's
// preshear row, each counted as a row of the design). Rows are
// chosen greedily to maximise the smallest separation: for each candidate, against no effect
// and against each other candidate, the noise units of its probe-sized pattern left once mu
// (and the other's parameter) are refit. The data's own rows give the material, the rates and
// the load ratios of its points of shear to failure.
struct PlanOptions {
  std::size_t rows = 12;
  double noise = 0.04;  // the measurement's relative uncertainty assumed
  std::vector<double> nu = {0.50, 0.54, 0.57, 0.60, 0.62};
  // points of shear to failure at sigma_S/sigma_p, at every stress level of the lowest rate;
  // empty: the data's own load ratios (none when the data has no such points)
  std::vector<double> load_ratios;
};
nlohmann::json plan_rows(const Dataset& data, const CalibrationOptions& options,
                         const PlanOptions& plan);

// report.json, report.md and the SVG plots into dir (created).
void write_report(const nlohmann::json& report, const std::string& dir);

}  // namespace regimemap::calibrate
