// Points of shear to failure as calibration rows (docs/CALIBRATION.md, "The data format"): a
// row with sigma_s_pa is predicted by the shear-cell protocol (engine/shear_test.hpp) at its
// level's preshear, the same run a stress row at tau0 = sigma_p gets, and compared in ln tau_y.
// One shear test per level and parameter set serves all its points and, in the same evaluation,
// the level's preshear row (its stage 1 is that row's steady flow, to the protocol's stricter nu
// target). A shear test is one simulation of one packing, as a tester's test is one test: one run
// in the budget, its 1 + points stages reported beside it. Where one packing's points scatter
// more than the data allow, a level's test is K packings (the error model raises K, not N: a
// point's packing scatter is structural and does not fall with N, and the peak itself moves with
// N; calibrate/measurements/yield_point_n/): peak or plateau decided once on their mean trace,
// each point the mean of K, K runs in the budget. Shear tests chain their stages (stage 2
// starts from stage 1's end state), so they run in this process, J at a time, even where the
// calibration sends its other runs to a server; their results are cached by a key of every
// parameter, the load ratios, the protocol and the engine.
#pragma once
#include <cstddef>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "calibrate/dataset.hpp"
#include "engine/run.hpp"
#include "engine/shear_test.hpp"

namespace regimemap::calibrate {

inline bool is_failure_point(const MeasuredRow& r) {
  return r.sigma_s_pa > 0;
}

// sigma_S / sigma_p of a point of shear to failure; 1 for a row of steady flow (it flows at the
// load it was brought to), so the diagnosis can set the two kinds of row against each other.
inline double load_ratio(const MeasuredRow& r) {
  return is_failure_point(r) ? r.sigma_s_pa / r.tau0_pa : 1.0;
}

// Stages of one shear test: its preshear and one per point (reported; the budget counts the test
// as one run).
inline std::size_t shear_test_stages(std::size_t points) {
  return 1 + points;
}

// Runs one evaluation of these rows costs: one per level of the points of shear to failure among
// them (its shear test, which also serves the level's preshear row where that is among them),
// and one per other row of steady flow.
std::size_t evaluation_runs(const Dataset& d, const std::vector<std::size_t>& rows);

// The content key of a shear test's result: every run parameter, the load ratios, the protocol
// settings and the engine version.
std::string shear_test_key(const engine::ShearTestParams& t, const std::string& engine_version);

// The points of one evaluation, gathered into shear tests: points whose preshear runs agree
// (same canonical parameters: the same level, model, N and seed) and packings share one test.
class FailurePointPlan {
 public:
  // the point's slot in the plan's summaries; packings: K of its level's test (>= 1)
  std::size_t add(const engine::RunParams& preshear, double load_ratio, int packings = 1);
  // a steady row's slot, served by stage 1 of the level whose preshear it is, if the plan
  // has that level (same canonical parameters, any K: the mean preshear of K packings);
  // nullopt: it needs its own run. Call after every point is added.
  std::optional<std::size_t> add_preshear(const engine::RunParams& preshear);
  std::size_t points() const { return slots_.size(); }
  // one per level, the protocol's settings with the level's preshear and load ratios; the
  // preshear's nu target is the protocol's (protocol.preshear.target_se_nu)
  std::vector<engine::ShearTestParams> tests(const engine::ShearTestParams& protocol) const;
  // per level (as tests()), its K
  const std::vector<int>& packings() const { return packings_; }
  // per slot: the point's result as a run summary (failure_point_summary)
  std::vector<engine::RunSummary> summaries(
      const std::vector<engine::ShearTestResult>& results) const;

 private:
  std::vector<std::string> level_keys_;
  std::vector<engine::RunParams> preshear_;
  std::vector<std::vector<double>> ratios_;
  std::vector<int> packings_;
  std::vector<std::pair<std::size_t, std::size_t>> slots_;  // (level, ratio index or kStage1)
  static constexpr std::size_t kStage1 = static_cast<std::size_t>(-1);
};

// A point's result as the summary the calibration compares: the preshear's (its params give
// the stress unit tau0 = t* k*, as any stress row's), with stress.xy = tau_y and stress_se.xy
// its own error in the protocol (point_own_se),
// stress.yy and nu at the peak, the mean contact force scaled by the load ratio (the stage
// logs none; at the preshear's structure the load per contact goes with the applied stress).
// status "failed" where the preshear or the point failed; a point that only missed its load
// stands, as in the protocol, with status "load_missed" and the engine's reason.
engine::RunSummary failure_point_summary(const engine::ShearTestResult& r, std::size_t point);

// A point's own error: a peak is one sample of the smoothed trace, which strays by the smoothed
// trace's scatter in the steady window (smoothed_sd; the batch-means s.e. where larger); a
// plateau is the stage's steady mean, its batch-means s.e. (tau_steady_se; smoothed_sd where
// that is not finite); a point between them (0 < peak_weight < 1) has the error between theirs
// as its tau_y lies between theirs. At N 250 the smoothed scatter is 0.35-0.7 of a plateau, its
// s.e. 0.06-0.17 and the packings' scatter 0.04 (calibrate/measurements/yield_point_n/).
double point_own_se(const engine::FailurePoint& p);

// K packings of one level (seed order, each with its traces) as one test: peak or plateau
// decided once on their mean trace (engine::find_peaks_of_level), then the preshear and each
// point the mean of K: stresses, nu, tau_y, sigma and nu at the peak; their errors
// max(sd / sqrt K, rms(own) / sqrt K), a point's own error written to smoothed_sd and
// tau_steady_se both. The first packing that failed, with its seed, where one did. Traces
// are dropped.
engine::ShearTestResult combine_packings(std::vector<engine::ShearTestResult> packings,
                                         const engine::ShearTestParams& protocol);

struct ShearTestBatch {
  std::vector<engine::ShearTestResult> results;  // per test, in order (traces not kept)
  std::size_t tests = 0, executed_tests = 0, cached_tests = 0, failed_tests = 0;
  std::size_t runs = 0, cached_runs = 0;  // packings of all tests: the budget's runs
  std::size_t stages = 0;                 // (1 + points) x K per test
};

// Runs the tests jobs at a time in this process (each packing single-threaded), reading and
// writing cache_dir/shear-<key>.json (empty: no cache). A failed test is cached too (the engine
// is deterministic); one whose engine threw is not. packings: per test its K (empty: 1 each);
// packing j has seed + j, and each packing's preshear is averaged to sqrt(K) times the targets'
// s.e. (their mean meets the targets). progress(executed, cached, total) after each packing's
// run, all three in packings, the budget's runs (cached: read from the cache before any ran).
// (Counted in tests, the calibration's progress line rose by one per level of 4 packings and
// then jumped to the packings' count: 51 to 67 on the wet-bead set.)
ShearTestBatch run_shear_tests(
    const std::vector<engine::ShearTestParams>& tests, const std::string& cache_dir, int jobs,
    const std::function<void(std::size_t, std::size_t, std::size_t)>& progress = {},
    const std::vector<int>& packings = {});

}  // namespace regimemap::calibrate
