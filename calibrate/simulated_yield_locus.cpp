#include "calibrate/simulated_yield_locus.hpp"

#include <atomic>
#include <cmath>
#include <exception>
#include <mutex>
#include <thread>

#include "regime/classifier.hpp"

namespace regimemap::calibrate {

ReplicaStat replica_stat(const std::vector<double>& v) {
  ReplicaStat s;
  s.n = static_cast<int>(v.size());
  if (s.n == 0) return s;
  for (double x : v) s.mean += x;
  s.mean /= s.n;
  if (s.n < 2) {
    s.se = s.half_width_95 = NAN;
    return s;
  }
  double ss = 0;
  for (double x : v) ss += (x - s.mean) * (x - s.mean);
  s.se = std::sqrt(ss / (s.n - 1) / s.n);
  s.half_width_95 = regime::student_t_quantile(0.975, s.n - 1.0) * s.se;
  return s;
}

SimulatedYieldLocus simulate_yield_locus(const SimulatedYieldLocusRequest& rq,
                                         const engine::RunHooks& hooks) {
  if (rq.replicas < 1)
    throw engine::ParamError("replicas",
                             "replicas must be at least 1, got " + std::to_string(rq.replicas));
  std::vector<engine::ShearTestResult> res(rq.replicas);
  std::vector<std::exception_ptr> errors(rq.replicas);
  std::atomic<int> next{0};
  auto work = [&] {
    for (int k; (k = next++) < rq.replicas;) {
      engine::ShearTestParams t = rq.test;
      t.preshear.seed = rq.test.preshear.seed + static_cast<std::uint64_t>(k);
      try {
        res[k] = engine::run_shear_test(t, hooks);
      } catch (...) {
        errors[k] = std::current_exception();
      }
    }
  };
  const int jobs = std::max(1, std::min(rq.jobs, rq.replicas));
  std::vector<std::thread> pool;
  for (int j = 1; j < jobs; ++j) pool.emplace_back(work);
  work();
  for (auto& th : pool) th.join();
  for (auto& e : errors)
    if (e) std::rethrow_exception(e);
  return assemble_yield_locus(rq, std::move(res));
}

SimulatedYieldLocus assemble_yield_locus(const SimulatedYieldLocusRequest& rq,
                                         std::vector<engine::ShearTestResult> reps) {
  SimulatedYieldLocus y;
  const double sigma_p_sim = rq.test.preshear.tstar * rq.test.preshear.kstar;
  if (rq.sigma_p_pa > 0) {
    y.stress_scale = rq.sigma_p_pa / sigma_p_sim;
    y.stress_unit = "Pa";
  }
  const double c = y.stress_scale;
  y.sigma_p = sigma_p_sim * c;
  y.ok = !reps.empty();
  std::vector<double> tau_p, sig_p, nu;
  for (const auto& r : reps) {
    if (!r.ok) {
      y.ok = false;
      y.reason = "seed " + std::to_string(r.preshear.params.seed) + ": " + r.reason;
      continue;
    }
    tau_p.push_back(r.preshear.stress.xy * c);
    sig_p.push_back(r.preshear.stress.yy * c);
    nu.push_back(r.preshear.nu);
  }
  y.tau_p = replica_stat(tau_p);
  y.sigma_p_measured = replica_stat(sig_p);
  y.nu = replica_stat(nu);
  if (rq.particle_density_kg_m3 > 0) {
    y.rho_b = y.nu;
    y.rho_b.mean *= rq.particle_density_kg_m3;
    y.rho_b.se *= rq.particle_density_kg_m3;
    y.rho_b.half_width_95 *= rq.particle_density_kg_m3;
  }
  std::vector<engine::FailurePoint*> level;  // every replica's points: one decision
  for (auto& r : reps)
    if (r.ok)
      for (engine::FailurePoint& f : r.points) level.push_back(&f);
  engine::find_peaks_of_level(level, rq.test.smoothing_strain, rq.test.peak_search_strain);
  for (std::size_t i = 0; i < rq.test.load_ratios.size(); ++i) {
    SimulatedPoint pt;
    pt.load_ratio = rq.test.load_ratios[i];
    pt.sigma_s = pt.load_ratio * y.sigma_p;
    std::vector<double> sp, ps, ts, np;
    for (const auto& r : reps) {
      if (!r.ok || i >= r.points.size()) continue;
      const engine::FailurePoint& f = r.points[i];
      pt.tau_y_values.push_back(f.tau_y * c);
      sp.push_back(f.sigma_at_peak * c);
      ps.push_back(f.paused_sigma * c);
      ts.push_back(f.tau_steady * c);
      np.push_back(f.nu_at_peak);
      pt.peaks += f.peak;
      pt.load_missed += !f.load_held;
    }
    pt.tau_y = replica_stat(pt.tau_y_values);
    pt.sigma_at_peak = replica_stat(sp);
    pt.paused_sigma = replica_stat(ps);
    pt.tau_steady = replica_stat(ts);
    pt.nu_at_peak = replica_stat(np);
    y.points.push_back(std::move(pt));
  }
  y.replicas = std::move(reps);
  if (!y.ok) return y;
  YieldLocusPoints& lp = y.locus_points;
  lp.sigma_p = y.sigma_p;
  lp.tau_p = y.tau_p.mean;
  if (std::isfinite(y.tau_p.se) && y.tau_p.se > 0) lp.tau_p_se = y.tau_p.se;
  bool errors = true;
  for (const SimulatedPoint& pt : y.points) {
    lp.sigma_s.push_back(pt.sigma_s);
    lp.tau_y.push_back(pt.tau_y.mean);
    lp.tau_y_se.push_back(pt.tau_y.se);
    errors = errors && std::isfinite(pt.tau_y.se) && pt.tau_y.se > 0;
  }
  if (!errors) lp.tau_y_se.clear();  // one replica: the fit's own residuals
  if (rq.particle_density_kg_m3 > 0) lp.bulk_density = y.rho_b.mean;
  try {
    y.locus = evaluate_yield_locus(lp);
  } catch (const std::invalid_argument& e) {
    y.locus_error = e.what();
  }
  return y;
}

namespace {

nlohmann::json stat_json(const ReplicaStat& s, const std::string& unit) {
  auto num = [](double v) {
    return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
  };
  return {{"value", num(s.mean)},
          {"se", num(s.se)},
          {"ci95_half_width", num(s.half_width_95)},
          {"replicas", s.n},
          {"unit", unit}};
}

}  // namespace

nlohmann::json simulated_yield_locus_json(const SimulatedYieldLocus& y, bool with_traces) {
  const std::string u = y.stress_unit;
  nlohmann::json j = {{"ok", y.ok},
                      {"stress_unit", u},
                      {"stress_scale_pa", y.stress_unit == "Pa" ? nlohmann::json(y.stress_scale)
                                                                : nlohmann::json(nullptr)},
                      {"sigma_p", y.sigma_p},
                      {"tau_p", stat_json(y.tau_p, u)},
                      {"sigma_p_measured", stat_json(y.sigma_p_measured, u)},
                      {"solid_fraction", stat_json(y.nu, "1")}};
  if (!y.reason.empty()) j["reason"] = y.reason;
  if (y.rho_b.n > 0) j["bulk_density"] = stat_json(y.rho_b, "kg/m^3");
  j["points"] = nlohmann::json::array();
  for (const SimulatedPoint& p : y.points)
    j["points"].push_back({{"load_ratio", p.load_ratio},
                           {"sigma_s", p.sigma_s},
                           {"tau_y", stat_json(p.tau_y, u)},
                           {"tau_y_replicas", p.tau_y_values},
                           {"peaks", p.peaks},
                           {"load_missed", p.load_missed},
                           {"sigma_yy_at_peak", stat_json(p.sigma_at_peak, u)},
                           {"sigma_yy_after_pause", stat_json(p.paused_sigma, u)},
                           {"tau_steady", stat_json(p.tau_steady, u)},
                           {"solid_fraction_at_peak", stat_json(p.nu_at_peak, "1")}});
  if (y.locus) {
    nlohmann::json l = yield_locus_json(y.locus_points, *y.locus, u);
    l.erase("line");
    j["locus"] = l;
  } else {
    j["locus"] = nullptr;
    if (!y.locus_error.empty()) j["locus_error"] = y.locus_error;
  }
  j["runs"] = nlohmann::json::array();
  for (const auto& r : y.replicas) {
    nlohmann::json rj = {{"seed", r.preshear.params.seed},
                         {"ok", r.ok},
                         {"preshear_status", r.preshear.status},
                         {"preshear_strain", r.preshear.strain},
                         {"preshear_inertial_number", r.preshear.inertial_number},
                         {"points", nlohmann::json::array()}};
    if (!r.reason.empty()) rj["reason"] = r.reason;
    for (const auto& f : r.points) {
      nlohmann::json fj = {{"load_ratio", f.load_ratio},
                           {"status", f.status},
                           {"tau_y", f.tau_y * y.stress_scale},
                           {"peak", f.peak},
                           {"peak_weight", f.peak_weight},
                           {"tau_peak_search_max", f.tau_peak_search_max * y.stress_scale},
                           {"peak_threshold", f.peak_threshold * y.stress_scale},
                           {"load_held", f.load_held},
                           {"strain_at_peak", f.strain_at_peak},
                           {"tau_steady", f.tau_steady * y.stress_scale},
                           {"steady_start_strain", f.steady_start_strain},
                           {"paused_tau", f.paused_tau * y.stress_scale}};
      if (with_traces) {
        std::vector<double> tau, ts;
        for (double v : f.tau) tau.push_back(v * y.stress_scale);
        for (double v : f.tau_smoothed) ts.push_back(v * y.stress_scale);
        fj["trace"] = {{"strain", f.strain}, {"tau", tau}, {"tau_smoothed", ts}, {"nu", f.nu}};
      }
      rj["points"].push_back(fj);
    }
    j["runs"].push_back(rj);
  }
  return j;
}

}  // namespace regimemap::calibrate
