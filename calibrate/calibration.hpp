// The calibration loop of DESIGN §8: baseline with the declared properties, diagnosis of the
// residual against covariates, fits of the base parameter (mu) and of each candidate effect
// (Levenberg-Marquardt on log residuals, finite-difference sensitivities from runs with common
// random numbers), choice by information criterion and held-out error, and the report as JSON.
// Runs go through regime::run_batch, so they are cached on disk and run J at a time, or go to a
// server's queue (CalibrationOptions::elsewhere).
#pragma once
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "calibrate/dataset.hpp"
#include "regime/run_batch.hpp"

namespace regimemap::calibrate {

// Candidate effects, each a contact sub-model (or a base property) with 1 parameter on top of
// the refitted base friction.
const std::vector<std::string>& candidate_names();  // load_dependent_friction, cohesion, ...

struct CalibrationProgress {
  std::string phase;  // baseline | base fit | candidate <name> | held-out
  std::size_t runs = 0, executed = 0, cached = 0;
  double elapsed_seconds = 0;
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
  std::string cache_dir;   // run summaries <key>.json; empty: no cache
  int max_iterations = 3;  // LM steps per fit after the sensitivities
  // LM steps every fit gets; those up to max_iterations only within the run budget. With 2 on
  // the 12-row +-30% size-spread set (budget 300: 264 runs) the polydispersity fit stopped
  // short (mu 0.433, chi2 66 against 17 at 3 steps) and cohesion was adopted instead.
  int min_iterations = 3;
  // runs the whole calibration may take. The loop's least (every model fitted with
  // min_iterations, evaluated at a second packing, its held-out rows at two) is reserved
  // first; what remains goes to more packings (rows whose packings disagree) and more
  // particles (rows that stay bistable), then to LM steps up to max_iterations.
  std::size_t run_budget = 300;
  int max_particles = 1000;     // the most a bistable row is raised to (4x per step)
  double max_packing_sd = 0.2;  // ln-scatter between packings that calls for more particles
  // adoption: information criterion better by at least this much than the base fit, and the
  // held-out error at most this fraction of the base fit's
  double adopt_min_ic_gain = 10.0;
  double adopt_max_heldout_ratio = 0.75;
  double adopt_max_heldout_noise = 3.0;  // and at most this many times the held-out noise
  double adopt_min_parameter_z = 2.0;    // and the effect's parameter this many s.e. from "off"
  std::function<void(const CalibrationProgress&)> progress;
  regime::Runner runner;  // empty: the engine
  // set: the runs go there instead (a server's queue: worker/service_runs.hpp), jobs unused
  regime::RunElsewhere elsewhere;
};

// Throws DatasetError / engine::ParamError for unusable input, std::runtime_error when the
// declared properties cannot be simulated at some row (the message names its line).
nlohmann::json run_calibration(const Dataset& data, const CalibrationOptions& options);

// calibrate --plan: which rows would best separate the candidates. A pilot of the baseline and
// of one probe step of mu and of each candidate (one packing each, common random numbers) at
// a grid of conditions: nu at the lowest, middle and highest shear rate of the data, and
// controlled stress tau0 over 1.5 decades about the baseline's stress at nu 0.57. Rows are
// chosen greedily to maximise the smallest separation: for each candidate, against no effect
// and against each other candidate, the noise units of its probe-sized pattern left once mu
// (and the other's parameter) are refit. The data's own rows give only the material.
struct PlanOptions {
  std::size_t rows = 12;
  double noise = 0.04;  // the measurement's relative uncertainty assumed
  std::vector<double> nu = {0.50, 0.54, 0.57, 0.60, 0.62};
};
nlohmann::json plan_rows(const Dataset& data, const CalibrationOptions& options,
                         const PlanOptions& plan);

// report.json, report.md and the SVG plots into dir (created).
void write_report(const nlohmann::json& report, const std::string& dir);

}  // namespace regimemap::calibrate
