#include "calibrate/yield_rows.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <system_error>
#include <thread>

#include "calibrate/simulated_yield_locus.hpp"
#include "io/summary_json.hpp"
#include "schema/canonical.hpp"

namespace regimemap::calibrate {

using nlohmann::json;

std::size_t evaluation_runs(const Dataset& d, const std::vector<std::size_t>& rows) {
  std::set<std::size_t> levels;  // by the index of the level's preshear row
  for (std::size_t i : rows)
    if (is_failure_point(d.rows.at(i))) levels.insert(preshear_row_of(d, i));
  std::size_t runs = levels.size();  // each level's shear test
  for (std::size_t i : rows)         // a steady row its level's shear test does not serve
    if (!is_failure_point(d.rows.at(i)) && !levels.count(i)) ++runs;
  return runs;
}

namespace {

// Every protocol setting that changes a result (the preshear and the ratios are keyed apart).
json protocol_json(const engine::ShearTestParams& t) {
  return {{"failure_rate", t.failure_rate},
          {"pause_strain", t.pause_strain},
          {"failure_strain", t.failure_strain},
          {"failure_block_strain", t.failure_block_strain},
          {"failure_min_blocks", t.failure_min_blocks},
          {"stress_relax_collisions", t.stress_relax_collisions},
          {"smoothing_strain", t.smoothing_strain},
          {"peak_search_strain", t.peak_search_strain}};
}

// What the calibration reads of a result; the traces are left out (megabytes per test).
json result_json(const engine::ShearTestResult& r, const std::string& key) {
  json pts = json::array();
  for (const engine::FailurePoint& p : r.points)
    pts.push_back({{"load_ratio", p.load_ratio},
                   {"sigma_s", p.sigma_s},
                   {"paused_sigma", p.paused_sigma},
                   {"paused_tau", p.paused_tau},
                   {"paused_nu", p.paused_nu},
                   {"tau_y", p.tau_y},
                   {"strain_at_peak", p.strain_at_peak},
                   {"sigma_at_peak", p.sigma_at_peak},
                   {"nu_at_peak", p.nu_at_peak},
                   {"peak", p.peak},
                   {"peak_weight", p.peak_weight},
                   {"tau_peak_search_max", p.tau_peak_search_max},
                   {"peak_threshold", p.peak_threshold},
                   {"tau_steady", p.tau_steady},
                   {"tau_steady_se", p.tau_steady_se},
                   {"sigma_steady", p.sigma_steady},
                   {"nu_steady", p.nu_steady},
                   {"steady_start_strain", p.steady_start_strain},
                   {"smoothed_sd", p.smoothed_sd},
                   {"status", p.status},
                   {"reason", p.reason},
                   {"load_held", p.load_held}});
  return {{"key", key},           {"preshear", io::summary_to_json(r.preshear, key)},
          {"sigma_p", r.sigma_p}, {"points", pts},
          {"ok", r.ok},           {"reason", r.reason}};
}

engine::ShearTestResult result_from_json(const json& j) {
  engine::ShearTestResult r;
  r.preshear = io::summary_from_json(j.at("preshear"));
  r.sigma_p = j.at("sigma_p");
  r.ok = j.at("ok");
  r.reason = j.at("reason");
  for (const json& p : j.at("points")) {
    engine::FailurePoint f;
    f.load_ratio = p.at("load_ratio");
    f.sigma_s = p.at("sigma_s");
    f.paused_sigma = p.at("paused_sigma");
    f.paused_tau = p.at("paused_tau");
    f.paused_nu = p.at("paused_nu");
    f.tau_y = p.at("tau_y");
    f.strain_at_peak = p.at("strain_at_peak");
    f.sigma_at_peak = p.at("sigma_at_peak");
    f.nu_at_peak = p.at("nu_at_peak");
    f.peak = p.at("peak");
    f.peak_weight = p.at("peak_weight");
    f.tau_peak_search_max = p.at("tau_peak_search_max");
    f.peak_threshold = p.at("peak_threshold");
    f.tau_steady = p.at("tau_steady");
    f.tau_steady_se = p.at("tau_steady_se");
    f.sigma_steady = p.at("sigma_steady");
    f.nu_steady = p.at("nu_steady");
    f.steady_start_strain = p.at("steady_start_strain");
    f.smoothed_sd = p.at("smoothed_sd");
    f.status = p.at("status");
    f.reason = p.at("reason");
    f.load_held = p.at("load_held");
    r.points.push_back(std::move(f));
  }
  return r;
}

std::string cache_file(const std::string& dir, const std::string& key) {
  return (std::filesystem::path(dir) / ("shear-" + key + ".json")).string();
}

}  // namespace

std::string shear_test_key(const engine::ShearTestParams& t, const std::string& engine_version) {
  const json j = {{"preshear", schema::canonical_params(t.preshear)},
                  {"load_ratios", t.load_ratios},
                  {"protocol", protocol_json(t)},
                  {"engine_version", engine_version}};
  return schema::sha256_hex(j.dump());
}

std::size_t FailurePointPlan::add(const engine::RunParams& preshear, double ratio, int packings) {
  packings = std::max(1, packings);
  const std::string canonical = schema::canonical_params_string(preshear);
  std::size_t level = 0;
  while (level < level_keys_.size() &&
         !(level_keys_[level] == canonical && packings_[level] == packings))
    ++level;
  if (level == level_keys_.size()) {
    level_keys_.push_back(canonical);
    preshear_.push_back(preshear);
    ratios_.emplace_back();
    packings_.push_back(packings);
  }
  std::vector<double>& r = ratios_[level];
  std::size_t at = std::find(r.begin(), r.end(), ratio) - r.begin();
  if (at == r.size()) r.push_back(ratio);  // the same point twice is one stage run
  slots_.push_back({level, at});
  return slots_.size() - 1;
}

std::optional<std::size_t> FailurePointPlan::add_preshear(const engine::RunParams& preshear) {
  const std::string key = schema::canonical_params_string(preshear);
  const std::size_t level =
      std::find(level_keys_.begin(), level_keys_.end(), key) - level_keys_.begin();
  if (level == level_keys_.size()) return std::nullopt;
  slots_.push_back({level, kStage1});
  return slots_.size() - 1;
}

std::vector<engine::ShearTestParams> FailurePointPlan::tests(
    const engine::ShearTestParams& protocol) const {
  std::vector<engine::ShearTestParams> out;
  for (std::size_t l = 0; l < preshear_.size(); ++l) {
    engine::ShearTestParams t = protocol;
    t.preshear = preshear_[l];
    // stage 2 needs a stage 1 that converged, nu too: the protocol's own nu target (a steady
    // row's run may end at its strain limit and still count; a preshear may not)
    t.preshear.target_se_nu = protocol.preshear.target_se_nu;
    t.load_ratios = ratios_[l];
    out.push_back(std::move(t));
  }
  return out;
}

std::vector<engine::RunSummary> FailurePointPlan::summaries(
    const std::vector<engine::ShearTestResult>& results) const {
  std::vector<engine::RunSummary> out;
  for (const auto& [level, at] : slots_)
    out.push_back(at == kStage1 ? results.at(level).preshear
                                : failure_point_summary(results.at(level), at));
  return out;
}

engine::RunSummary failure_point_summary(const engine::ShearTestResult& r, std::size_t point) {
  engine::RunSummary s = r.preshear;
  if (point >= r.points.size()) {  // the preshear never reached steady flow: no point ran
    s.status = "failed";
    s.reason = r.reason.empty() ? "the shear test ran no point" : r.reason;
    return s;
  }
  const engine::FailurePoint& p = r.points[point];
  if (p.status == "failed" && p.load_held) {
    s.status = "failed";
    s.reason =
        "shear to failure at sigma_S/sigma_p " + std::to_string(p.load_ratio) + ": " + p.reason;
    return s;
  }
  // a point that only missed its load stands, marked (its run's "failed" is the load's)
  s.status = p.status == "failed" ? "load_missed" : p.status;
  s.reason = p.reason;
  const double own_se = point_own_se(p);
  s.stress.xy = p.tau_y;
  s.stress_se.xy = own_se;
  s.stress.yy = p.sigma_at_peak;
  s.stress_se.yy = 0;
  s.stress_ratio = p.sigma_at_peak > 0 ? p.tau_y / p.sigma_at_peak : 0;
  s.stress_ratio_se = p.sigma_at_peak > 0 ? own_se / p.sigma_at_peak : 0;
  s.nu = p.nu_at_peak;
  s.nu_se = 0;
  s.contact_force_mean *= p.load_ratio;
  return s;
}

double point_own_se(const engine::FailurePoint& p) {
  const double steady_se = std::isfinite(p.tau_steady_se) ? p.tau_steady_se : 0.0;
  const double plateau = steady_se > 0 ? steady_se : p.smoothed_sd;
  const double peak = std::max(p.smoothed_sd, steady_se);
  return plateau + p.peak_weight * (peak - plateau);  // between them as tau_y is
}

namespace {

// mean over packings and the error of that mean: the larger of their scatter's and their own
// errors' (own: one per packing, may be empty)
struct PackingMean {
  double mean = 0, se = 0;
};
PackingMean packing_mean(const std::vector<double>& v, const std::vector<double>& own = {}) {
  const ReplicaStat r = replica_stat(v);
  double own2 = 0;
  for (double e : own) own2 += (std::isfinite(e) ? e * e : 0.0) / double(v.size());
  return {r.mean, std::max(std::isfinite(r.se) ? r.se : 0.0, std::sqrt(own2 / double(v.size())))};
}

}  // namespace

engine::ShearTestResult combine_packings(std::vector<engine::ShearTestResult> packings,
                                         const engine::ShearTestParams& protocol) {
  if (packings.empty()) return {};
  for (const engine::ShearTestResult& r : packings)
    if (!r.ok) {
      engine::ShearTestResult bad = r;
      bad.reason = "packing of seed " + std::to_string(r.preshear.params.seed) + ": " + r.reason;
      for (engine::FailurePoint& f : bad.points)
        f.strain = f.tau = f.sigma = f.nu = f.tau_smoothed = {};
      return bad;
    }
  std::vector<engine::FailurePoint*> level;  // one decision on the mean trace
  for (auto& r : packings)
    for (engine::FailurePoint& f : r.points) level.push_back(&f);
  engine::find_peaks_of_level(level, protocol.smoothing_strain, protocol.peak_search_strain);
  engine::ShearTestResult out = packings.front();
  engine::RunSummary& s = out.preshear;
  // the preshear's quantities, each the mean over packings with the error of that mean
  auto mean_over = [&](auto value_of, auto se_of) {
    std::vector<double> v, own;
    for (const auto& r : packings)
      v.push_back(value_of(r.preshear)), own.push_back(se_of(r.preshear));
    return packing_mean(v, own);
  };
  using RS = engine::RunSummary;
  using SC = engine::StressComponents;
  for (double SC::*c : {&SC::xx, &SC::yy, &SC::zz, &SC::xy}) {
    const PackingMean m = mean_over([c](const RS& r) { return r.stress.*c; },
                                    [c](const RS& r) { return r.stress_se.*c; });
    s.stress.*c = m.mean;
    s.stress_se.*c = m.se;
  }
  for (const auto& [v, e] :
       {std::pair{&RS::stress_ratio, &RS::stress_ratio_se}, std::pair{&RS::nu, &RS::nu_se},
        std::pair{&RS::coordination, &RS::coordination_se}}) {
    const PackingMean m =
        mean_over([v](const RS& r) { return r.*v; }, [e](const RS& r) { return r.*e; });
    s.*v = m.mean;
    s.*e = m.se;
  }
  for (double RS::*v : {&RS::inertial_number, &RS::contact_force_mean, &RS::sliding_fraction})
    s.*v = mean_over([v](const RS& r) { return r.*v; }, [](const RS&) { return 0.0; }).mean;
  for (std::size_t i = 0; i < out.points.size(); ++i) {
    engine::FailurePoint& f = out.points[i];
    std::vector<const engine::FailurePoint*> at;
    for (const auto& r : packings)
      if (i < r.points.size()) at.push_back(&r.points[i]);
    std::vector<double> tau_y, own;
    for (const engine::FailurePoint* p : at) {
      tau_y.push_back(p->tau_y);
      own.push_back(point_own_se(*p));
      f.load_held = f.load_held && p->load_held;
      if (p->status == "failed") f.status = p->status, f.reason = p->reason;
    }
    const PackingMean ty = packing_mean(tau_y, own);
    f.tau_y = ty.mean;
    f.smoothed_sd = f.tau_steady_se = ty.se;  // the point's own error, peak or plateau
    using FP = engine::FailurePoint;
    for (double FP::*q :
         {&FP::sigma_at_peak, &FP::nu_at_peak, &FP::strain_at_peak, &FP::tau_steady,
          &FP::sigma_steady, &FP::nu_steady, &FP::paused_sigma, &FP::paused_tau, &FP::paused_nu}) {
      double m = 0;
      for (const FP* p : at) m += p->*q / double(at.size());
      f.*q = m;
    }
    f.strain = f.tau = f.sigma = f.nu = f.tau_smoothed = {};
  }
  return out;
}

ShearTestBatch run_shear_tests(
    const std::vector<engine::ShearTestParams>& tests, const std::string& cache_dir, int jobs,
    const std::function<void(std::size_t, std::size_t, std::size_t)>& progress,
    const std::vector<int>& packings) {
  ShearTestBatch out;
  out.results.resize(tests.size());
  const std::string version = engine::engine_version();
  if (!cache_dir.empty()) std::filesystem::create_directories(cache_dir);
  auto packings_of = [&](std::size_t k) {
    return k < packings.size() ? std::max(1, packings[k]) : 1;
  };
  std::vector<char> cached(tests.size(), 0), threw(tests.size(), 0);
  std::vector<std::pair<std::size_t, int>> todo;  // (test, packing)
  std::vector<std::string> keys;
  std::vector<std::vector<engine::ShearTestResult>> parts(tests.size());
  std::vector<int> parts_left(tests.size(), 0);
  for (std::size_t k = 0; k < tests.size(); ++k) {
    const int K = packings_of(k);
    const std::string one = shear_test_key(tests[k], version);
    keys.push_back(K == 1 ? one : schema::sha256_hex(one + " packings " + std::to_string(K)));
    if (!cache_dir.empty()) {
      std::ifstream f(cache_file(cache_dir, keys[k]));
      if (f) {
        try {
          out.results[k] = result_from_json(json::parse(f));
          cached[k] = 1;
          continue;
        } catch (const std::exception&) {  // unreadable: run it again
        }
      }
    }
    parts[k].resize(K);
    parts_left[k] = K;
    for (int p = 0; p < K; ++p) todo.push_back({k, p});
  }
  std::atomic<std::size_t> next{0};
  std::size_t ran = 0, n_cached = 0, total = 0;  // in packings
  for (std::size_t k = 0; k < tests.size(); ++k) {
    total += static_cast<std::size_t>(packings_of(k));
    if (cached[k]) n_cached += static_cast<std::size_t>(packings_of(k));
  }
  std::mutex mu;  // serialises the tests' completion, progress and the cache's writes
  auto worker = [&]() {
    for (std::size_t n; (n = next++) < todo.size();) {
      const auto [k, p] = todo[n];
      const int K = packings_of(k);
      engine::ShearTestParams t = tests[k];
      t.preshear.threads = 1;  // J packings at a time, each on one core
      t.preshear.seed += static_cast<std::uint64_t>(p);
      t.preshear.target_se *= std::sqrt(double(K));  // their mean meets the targets
      t.preshear.target_se_nu *= std::sqrt(double(K));
      engine::ShearTestResult r;
      bool failed_hard = false;
      try {
        r = engine::run_shear_test(t);
      } catch (const std::exception& e) {
        r.reason = std::string("the engine threw: ") + e.what();
        failed_hard = true;
      }
      std::lock_guard<std::mutex> lock(mu);
      threw[k] = threw[k] || failed_hard;
      parts[k][p] = std::move(r);
      ++ran;
      if (progress) progress(ran, n_cached, total);
      if (--parts_left[k] > 0) continue;
      if (threw[k]) {
        for (auto& x : parts[k])
          if (!x.reason.empty() && x.reason.rfind("the engine threw", 0) == 0) out.results[k] = x;
      } else {
        out.results[k] =
            K == 1 ? std::move(parts[k][0]) : combine_packings(std::move(parts[k]), tests[k]);
      }
      parts[k].clear();
      if (!cache_dir.empty() && !threw[k]) {
        const std::string path = cache_file(cache_dir, keys[k]);
        std::ofstream f(path + ".tmp");
        f << result_json(out.results[k], keys[k]).dump();
        f.close();
        std::error_code ec;  // a cache that cannot be written costs a rerun, not the result
        if (f) std::filesystem::rename(path + ".tmp", path, ec);
      }
    }
  };
  std::vector<std::thread> pool;
  const std::size_t n_threads = std::min<std::size_t>(std::max(1, jobs), todo.size());
  for (std::size_t j = 0; j < n_threads; ++j) pool.emplace_back(worker);
  for (std::thread& th : pool) th.join();
  out.tests = tests.size();
  for (std::size_t k = 0; k < tests.size(); ++k) {
    out.runs += static_cast<std::size_t>(packings_of(k));
    if (cached[k]) out.cached_runs += static_cast<std::size_t>(packings_of(k));
    out.stages += shear_test_stages(tests[k].load_ratios.size()) * packings_of(k);
    ++(cached[k] ? out.cached_tests : out.executed_tests);
    if (!out.results[k].ok) ++out.failed_tests;
  }
  return out;
}

}  // namespace regimemap::calibrate
