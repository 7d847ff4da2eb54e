#include "engine/shear_test.hpp"

#include <algorithm>
#include <cmath>

#include "engine/sidak.hpp"

namespace regimemap::engine {

namespace {

void validate_test(const ShearTestParams& t) {
  if (t.preshear.mode != Mode::stress)
    throw ParamError("mode", "the shear-cell protocol runs in stress mode (a preshear load)");
  validate(t.preshear);
  if (t.load_ratios.empty())
    throw ParamError("load_ratios", "the shear-cell protocol needs at least one sigma_S/sigma_p");
  for (double r : t.load_ratios)
    if (!(r > 0 && r < 1))
      throw ParamError("load_ratios",
                       "sigma_S/sigma_p must be in (0, 1), got " + std::to_string(r));
  auto positive = [](double v, const char* name) {
    if (!(v > 0 && std::isfinite(v)))
      throw ParamError(name, std::string(name) + " must be > 0, got " + std::to_string(v));
  };
  positive(t.failure_rate, "failure_rate");
  positive(t.failure_strain, "failure_strain");
  positive(t.failure_block_strain, "failure_block_strain");
  positive(t.smoothing_strain, "smoothing_strain");
  positive(t.peak_search_strain, "peak_search_strain");
  if (!(t.stress_relax_collisions == 0 || t.stress_relax_collisions >= 10))
    throw ParamError("stress_relax_collisions", "must be 0 (the engine's rule) or >= 10");
  if (!(t.pause_strain >= 0 && std::isfinite(t.pause_strain)))
    throw ParamError("pause_strain", "pause_strain must be >= 0");
  if (t.failure_min_blocks < 2) throw ParamError("failure_min_blocks", "needs at least 2 blocks");
}

const std::vector<double>& column(const TimeSeries& ts, const char* name) {
  static const std::vector<double> none;
  const std::vector<double>* c = ts.find(name);
  return c ? *c : none;
}

// the noise's bar for a peak: the largest of m independent smoothing windows in the peak
// search exceeds it with probability p_family
double family_wise_z(double m, double p_family) {
  return sidak_normal_quantile(p_family, m);
}

long smoothing_half_width(const FailurePoint& pt, double smoothing_strain) {
  const std::size_t n = pt.tau.size();
  const double ds = n > 1 ? (pt.strain.back() - pt.strain.front()) / double(n - 1) : 0.01;
  return std::max(0L, std::lround(0.5 * smoothing_strain / ds));
}

double smoothed_at(const std::vector<double>& v, std::size_t i, long half) {
  const std::size_t lo = i >= std::size_t(half) ? i - half : 0;
  const std::size_t hi = std::min(v.size() - 1, i + half);
  double s = 0;
  for (std::size_t k = lo; k <= hi; ++k) s += v[k];
  return s / double(hi - lo + 1);
}

// the largest smoothed tau in the search window, sought where the smoothing window is whole
// (at the stage's start it averages fewer samples and strays further)
std::size_t search_window_max(const FailurePoint& pt, long half, double peak_search_strain,
                              bool* interior) {
  const std::size_t n = pt.tau_smoothed.size();
  std::size_t search = 0;
  while (search < n && pt.strain[search] <= peak_search_strain) ++search;
  const std::size_t first = std::min<std::size_t>(std::size_t(half), n - 1);
  const std::size_t at = static_cast<std::size_t>(
      std::max_element(pt.tau_smoothed.begin() + long(first),
                       pt.tau_smoothed.begin() + long(std::max(search, first + 1))) -
      pt.tau_smoothed.begin());
  *interior = search > 0 && at + std::size_t(half) + 1 < search;
  return at;
}

// tau_y and the "at peak" values between the plateau's (weight 0: the sample yields at its
// steady flow at sigma_S; the largest excursion of the noise is not a yield point, it scatters
// 3-5x more between packings, calibrate/measurements/yield_point_scatter/) and the peak's at
// sample `at` (weight 1)
void yield_at(FailurePoint& pt, double weight, std::size_t at, long half) {
  pt.peak_weight = weight;
  pt.peak = weight >= 0.5;
  const std::size_t n = pt.tau.size();
  const double sigma_peak = pt.sigma.size() == n ? smoothed_at(pt.sigma, at, half) : 0;
  const double nu_peak = pt.nu.size() == n ? smoothed_at(pt.nu, at, half) : 0;
  auto between = [weight](double plateau, double peak) {
    return weight == 0 ? plateau : weight == 1 ? peak : plateau + weight * (peak - plateau);
  };
  pt.tau_y = between(pt.tau_steady, pt.tau_smoothed[at]);
  pt.strain_at_peak = between(pt.steady_start_strain, pt.strain[at]);
  pt.sigma_at_peak = between(pt.sigma_steady, sigma_peak);
  pt.nu_at_peak = between(pt.nu_steady, nu_peak);
}

}  // namespace

double peak_weight_of(double z) {
  // centred on the yes/no rule's bar, half a bar wide: noise stays below 0.75 bars (its
  // largest excursion in the window: 0.4 bars in the median), a peak that rule found at
  // 1.25 bars or more keeps its whole height
  const double from = 0.75, to = 1.25;
  if (!(z > from)) return 0;  // (a NaN bar is no peak)
  if (z >= to) return 1;
  const double x = (z - from) / (to - from);
  return x * x * (3 - 2 * x);
}

void find_peak(FailurePoint& pt, double smoothing_strain, double peak_search_strain) {
  const std::size_t n = pt.tau.size();
  pt.tau_smoothed.assign(n, 0.0);
  if (n == 0) return;
  const long half = smoothing_half_width(pt, smoothing_strain);
  for (std::size_t i = 0; i < n; ++i) pt.tau_smoothed[i] = smoothed_at(pt.tau, i, half);
  // the smoothed trace's scatter in the steady window, how far a smoothed value strays by
  // chance: its sd over the values within 5 robust sd (1.4826 x the median absolute
  // deviation) of the median, so that a rare excursion of the steady flow does not widen it
  std::vector<double> steady;
  for (std::size_t i = 0; i < n; ++i)
    if (pt.strain[i] >= pt.steady_start_strain) steady.push_back(pt.tau_smoothed[i]);
  pt.smoothed_sd = 0;
  if (steady.size() > 2) {
    auto median = [](std::vector<double> v) {
      std::nth_element(v.begin(), v.begin() + long(v.size() / 2), v.end());
      return v[v.size() / 2];
    };
    const double mid = median(steady);
    std::vector<double> dev(steady);
    for (double& v : dev) v = std::abs(v - mid);
    const double robust_sd = 1.4826 * median(dev);
    double m = 0, m2 = 0;
    int cnt = 0;
    for (double v : steady)
      if (robust_sd == 0 || std::abs(v - mid) <= 5 * robust_sd) m += v, ++cnt;
    m /= std::max(cnt, 1);
    for (double v : steady)
      if (robust_sd == 0 || std::abs(v - mid) <= 5 * robust_sd) m2 += (v - m) * (v - m);
    pt.smoothed_sd = cnt > 1 ? std::sqrt(m2 / (cnt - 1)) : 0;
  }
  bool interior = false;
  const std::size_t at = search_window_max(pt, half, peak_search_strain, &interior);
  // a peak must stand out of the noise: above the plateau by more than the largest of the
  // search window's smoothed values would stray by chance (family-wise 0.1%; the maximum of a
  // smoothed, hence correlated, trace counted over half-overlapping windows), and by more
  // than 2 s.e. of the plateau itself
  const double ds = n > 1 ? (pt.strain.back() - pt.strain.front()) / double(n - 1) : 0.01;
  const double windows = 2 * peak_search_strain / std::max(smoothing_strain, ds);
  const double se = std::isfinite(pt.tau_steady_se) ? pt.tau_steady_se : 0.0;
  pt.peak_threshold = std::max(family_wise_z(windows, 1e-3) * pt.smoothed_sd, 2.0 * se);
  pt.tau_peak_search_max = pt.tau_smoothed[at];
  const double z = pt.peak_threshold > 0
                       ? (pt.tau_peak_search_max - pt.tau_steady) / pt.peak_threshold
                   : pt.tau_peak_search_max > pt.tau_steady ? 2.0
                                                            : 0.0;
  yield_at(pt, interior ? peak_weight_of(z) : 0.0, at, half);
}

void find_peaks_of_level(const std::vector<FailurePoint*>& points, double smoothing_strain,
                         double peak_search_strain) {
  std::vector<FailurePoint*> with_trace;
  for (FailurePoint* p : points)
    if (!p->tau_smoothed.empty()) with_trace.push_back(p);
  if (with_trace.empty()) return;
  // the decision's point: the lowest sigma_S, the most overconsolidated (the largest peak)
  double lowest = with_trace.front()->load_ratio;
  for (const FailurePoint* p : with_trace) lowest = std::min(lowest, p->load_ratio);
  std::vector<FailurePoint*> replicas;
  for (FailurePoint* p : with_trace)
    if (p->load_ratio == lowest) replicas.push_back(p);
  double weight = replicas.front()->peak_weight;
  double threshold = replicas.front()->peak_threshold;
  if (replicas.size() > 1) {
    // their common stretch of strain (a stage may stop early once steady), sample by sample
    // (a packing's time step sets its sampling interval: they differ by ~0.2%, so the i-th
    // samples must lie within half an interval of each other)
    const FailurePoint& first = *replicas.front();
    std::size_t n = first.tau.size();
    for (const FailurePoint* r : replicas) n = std::min(n, r->tau.size());
    const double ds = n > 1 ? first.strain[1] - first.strain[0] : 0.0;
    bool aligned = n >= 3;
    for (const FailurePoint* r : replicas)
      for (std::size_t i = 0; aligned && i < n; ++i)
        aligned = r->strain.size() >= n && std::abs(r->strain[i] - first.strain[i]) <= 0.5 * ds;
    if (aligned) {
      FailurePoint mean;
      mean.strain.assign(first.strain.begin(), first.strain.begin() + long(n));
      mean.tau.assign(n, 0.0);
      double se2 = 0;
      const double k = double(replicas.size());
      for (const FailurePoint* r : replicas) {
        for (std::size_t i = 0; i < n; ++i) mean.tau[i] += r->tau[i] / k;
        mean.steady_start_strain = std::max(mean.steady_start_strain, r->steady_start_strain);
        mean.tau_steady += r->tau_steady / k;
        se2 += r->tau_steady_se * r->tau_steady_se;
      }
      mean.tau_steady_se = std::sqrt(se2) / k;
      find_peak(mean, smoothing_strain, peak_search_strain);
      weight = mean.peak_weight;
      threshold = mean.peak_threshold;
    }
  }
  for (FailurePoint* p : with_trace) {
    const long half = smoothing_half_width(*p, smoothing_strain);
    bool interior = false;
    const std::size_t at = search_window_max(*p, half, peak_search_strain, &interior);
    p->peak_threshold = threshold;
    yield_at(*p, weight, at, half);
  }
}

ShearTestResult run_shear_test(const ShearTestParams& t, const RunHooks& hooks) {
  validate_test(t);
  ShearTestResult out;
  out.sigma_p = t.preshear.tstar * t.preshear.kstar;  // tau0 = t* k_n / d^(2-n), d = 1
  // stage 1: preshear to steady flow, keeping its end state
  RunCheckpoint end;
  bool ended = false;
  RunHooks h1 = hooks;
  h1.on_end = [&](const RunCheckpoint& cp) {
    end = cp;
    ended = true;
    if (hooks.on_end) hooks.on_end(cp);
  };
  const RunResult pre = run_point(t.preshear, h1);
  out.preshear = pre.summary;
  if (pre.summary.status != "converged" || !ended) {
    out.reason = "preshear did not reach steady flow (" + pre.summary.status +
                 (pre.summary.reason.empty() ? "" : ": " + pre.summary.reason) + ")";
    return out;
  }
  out.ok = true;
  // stage 2 per load: the load lowered with the shear stopped, then shear to failure
  for (double ratio : t.load_ratios) {
    RunParams p = t.preshear;
    p.tstar = ratio * t.preshear.tstar;
    p.max_strain = t.failure_strain;
    p.block_strain = t.failure_block_strain;
    p.min_blocks = t.failure_min_blocks;
    RunStage stage;
    stage.shear_rate = t.failure_rate;
    stage.pause_time = t.pause_strain;  // (gamma_p = 1: strain of stage 1's rate is time)
    stage.stress_relax_collisions = t.stress_relax_collisions;
    const RunResult r = continue_run(p, end, stage, hooks);
    FailurePoint pt;
    pt.load_ratio = ratio;
    pt.sigma_s = ratio * out.sigma_p;
    pt.status = r.summary.status;
    pt.reason = r.summary.reason;
    pt.paused_sigma = r.summary.paused_tau_yy;
    pt.paused_tau = r.summary.paused_tau_xy;
    pt.paused_nu = r.summary.paused_nu;
    pt.tau_steady = r.summary.stress.xy;
    pt.tau_steady_se = r.summary.stress_se.xy;
    pt.sigma_steady = r.summary.stress.yy;
    pt.nu_steady = r.summary.nu;
    pt.steady_start_strain = r.summary.transient_strain;
    pt.strain = column(r.series, "strain");
    pt.tau = column(r.series, "stress_xy");
    pt.sigma = column(r.series, "stress_yy");
    pt.nu = column(r.series, "nu");
    pt.load_held = !(pt.status == "failed" && pt.reason.rfind("could not hold tau0", 0) == 0);
    if (pt.status == "failed" && pt.load_held) {
      out.ok = false;
      out.reason = "shear to failure at sigma_S/sigma_p = " + std::to_string(ratio) +
                   " failed: " + pt.reason;
    } else {
      find_peak(pt, t.smoothing_strain, t.peak_search_strain);
    }
    out.points.push_back(std::move(pt));
  }
  std::vector<FailurePoint*> level;
  for (FailurePoint& pt : out.points) level.push_back(&pt);
  find_peaks_of_level(level, t.smoothing_strain, t.peak_search_strain);
  return out;
}

}  // namespace regimemap::engine
