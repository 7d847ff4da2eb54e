#include "regime/rheology.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <boost/math/distributions/chi_squared.hpp>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <unsupported/Eigen/NonLinearOptimization>

#include "regime/classifier.hpp"

namespace regimemap::regime {

using engine::ParamError;
using engine::RunSummary;

namespace {

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

bool usable(const RunSummary& s) {
  return (s.status == "converged" || s.status == "strain_limit") && s.stress.yy > 0 &&
         std::isfinite(s.stress.xy) && std::isfinite(s.nu);
}

}  // namespace

MapSpec rheology_map_spec(const RheologySpec& spec) {
  if (!(spec.tstar > 0 && spec.tstar <= 0.05))
    throw ParamError("tstar", "tstar must be in (0, 0.05], got " + num(spec.tstar));
  const char* axis = spec.by_inertial_number ? "inertial" : "kstar";
  if (!(spec.lo > 0) || !(spec.hi >= spec.lo) || !std::isfinite(spec.hi))
    throw ParamError(axis, std::string(axis) + " range must satisfy 0 < lo <= hi, got " +
                               num(spec.lo) + ":" + num(spec.hi));
  if (spec.count < 1 || spec.count > 64)
    throw ParamError(
        axis, std::string(axis) + " count must be in [1, 64], got " + std::to_string(spec.count));
  if (spec.lo == spec.hi && spec.count != 1)
    throw ParamError(axis, std::string(axis) + ": lo = hi needs count 1");
  if (spec.lo < spec.hi && spec.count < 2)
    throw ParamError(axis, std::string(axis) + ": lo < hi needs count >= 2");
  if (spec.by_inertial_number && spec.hi > 10)
    throw ParamError("inertial", "inertial number must be <= 10, got " + num(spec.hi));
  MapSpec m;
  m.mode = engine::Mode::stress;
  m.values = {spec.tstar};
  m.base = spec.base;
  m.base.mode = engine::Mode::stress;
  m.base.tstar = spec.tstar;
  m.replicas = spec.replicas;
  if (spec.by_inertial_number) {
    // k* = 1 / (t* I^2): the largest I is the softest column
    m.kstar_min = snap(1.0 / (spec.tstar * spec.hi * spec.hi));
    m.kstar_max = snap(1.0 / (spec.tstar * spec.lo * spec.lo));
  } else {
    m.kstar_min = spec.lo;
    m.kstar_max = spec.hi;
  }
  m.kstar_count = spec.count;
  validate(m);
  return m;
}

MapPlan plan_rheology(const RheologySpec& spec) {
  MapPlan plan = plan_map(rheology_map_spec(spec));
  if (plan.extended) {
    // a single level needs no k* neighbours (a map's single column runs them to classify)
    MapPlan one = plan;
    one.extended = false;
    one.runs.clear();
    for (int r = 0; r < plan.replicas; ++r) one.runs.push_back(plan.runs[plan.run_index(0, 0, r)]);
    return one;
  }
  return plan;
}

const FitParameter* RheologyFit::find(const std::string& name) const {
  for (const FitParameter& p : parameters)
    if (p.name == name) return &p;
  return nullptr;
}

std::vector<RheologyLevel> rheology_levels(const MapPlan& plan,
                                           const std::vector<RunSummary>& summaries,
                                           ScatterRatios* scatter) {
  if (summaries.size() != plan.runs.size())
    throw std::invalid_argument("rheology: " + std::to_string(summaries.size()) +
                                " summaries for " + std::to_string(plan.runs.size()) + " runs");
  if (plan.values.size() != 1) throw std::invalid_argument("rheology: a sweep is one row of t*");
  std::vector<RheologyGroup> groups(plan.kstars.size());
  for (std::size_t c = 0; c < groups.size(); ++c) {
    groups[c].kstar = plan.kstars[c];
    for (int r = 0; r < plan.replicas; ++r)
      groups[c].runs.push_back(&summaries[plan.run_index(0, static_cast<int>(c), r)]);
  }
  return rheology_levels(groups, scatter);
}

std::vector<RheologyLevel> rheology_levels(const std::vector<RheologyGroup>& groups,
                                           ScatterRatios* scatter) {
  // per level, per quantity: replica values and batch-means s.e.
  struct Values {
    std::vector<double> x, se;
  };
  const std::size_t L = groups.size();
  std::vector<RheologyLevel> levels(L);
  std::vector<Values> mu(L), mup(L), nu(L), inum(L), z(L);
  for (std::size_t c = 0; c < L; ++c) {
    levels[c].kstar = groups[c].kstar;
    for (const RunSummary* run : groups[c].runs) {
      const RunSummary& s = *run;
      if (s.status != "failed" && s.status != "converged" && s.status != "strain_limit") {
        ++levels[c].pending;  // not finished yet
        continue;
      }
      if (!usable(s)) {
        ++levels[c].failed;
        continue;
      }
      if (s.status != "converged") ++levels[c].unconverged;
      ++levels[c].runs;
      const double p = (s.stress.xx + s.stress.yy + s.stress.zz) / 3.0;
      const double m = s.stress.xy / s.stress.yy;
      const double mse = std::isfinite(s.stress_ratio_se) && s.stress_ratio_se > 0
                             ? s.stress_ratio_se
                             : std::abs(m) * s.stress_se.xy / std::abs(s.stress.xy);
      // tau_xy/p with the relative s.e. of tau_xy/tau_yy: p and tau_yy move together, and
      // propagating their separate batch-means errors as if independent overstates it ~15x
      // (the replica scatter below corrects either way)
      const double mp = s.stress.xy / p;
      const double mpse = std::abs(mp) * mse / std::abs(m);
      mu[c].x.push_back(m);
      mu[c].se.push_back(mse);
      mup[c].x.push_back(mp);
      mup[c].se.push_back(mpse);
      nu[c].x.push_back(s.nu);
      nu[c].se.push_back(s.nu_se);
      const double i = 1.0 / std::sqrt(s.stress.yy);  // gamma = rho = d = 1
      inum[c].x.push_back(i);
      inum[c].se.push_back(0.5 * i * s.stress_se.yy / s.stress.yy);
      RheologyLevel& lv = levels[c];
      lv.homogeneous_window_fraction =
          std::min(lv.homogeneous_window_fraction, s.homogeneous_window_fraction);
      lv.bond_order_q6 = std::max(lv.bond_order_q6, s.bond_order_q6);
      lv.local_shear_rate_min = std::min(lv.local_shear_rate_min, s.local_shear_rate_min);
      lv.local_shear_rate_max = std::max(lv.local_shear_rate_max, s.local_shear_rate_max);
      if (std::isfinite(s.nu_drift_per_strain))
        lv.nu_drift_per_strain_max =
            std::max(lv.nu_drift_per_strain_max, std::abs(s.nu_drift_per_strain));
      z[c].x.push_back(s.coordination);
      z[c].se.push_back(s.coordination_se);
    }
  }
  // level means, batch-means s.e. of the mean, and the pooled Birge ratio of the replicas
  auto combine = [&](std::vector<Values>& v, double RheologyLevel::*val,
                     double RheologyLevel::*se) {
    double chi2 = 0;
    int runs = 0, used = 0;
    for (std::size_t c = 0; c < L; ++c) {
      const std::size_t k = v[c].x.size();
      if (k == 0) continue;
      double m = 0, s2 = 0;
      for (std::size_t r = 0; r < k; ++r) {
        m += v[c].x[r];
        s2 += v[c].se[r] * v[c].se[r];
      }
      m /= double(k);
      levels[c].*val = m;
      if (se) levels[c].*se = std::sqrt(s2) / double(k);
      for (std::size_t r = 0; r < k; ++r)
        if (v[c].se[r] > 0) chi2 += std::pow((v[c].x[r] - m) / v[c].se[r], 2);
      runs += static_cast<int>(k);
      ++used;
    }
    const double phi = runs > used ? chi2 / double(runs - used) : NAN;
    if (se && std::isfinite(phi) && phi > 1)
      for (std::size_t c = 0; c < L; ++c) levels[c].*se *= std::sqrt(phi);
    return std::isfinite(phi) ? std::sqrt(phi) : NAN;
  };
  ScatterRatios sr;
  sr.mu = combine(mu, &RheologyLevel::mu, &RheologyLevel::mu_se);
  sr.mu_p = combine(mup, &RheologyLevel::mu_p, &RheologyLevel::mu_p_se);
  sr.nu = combine(nu, &RheologyLevel::nu, &RheologyLevel::nu_se);
  combine(inum, &RheologyLevel::inertial_number, &RheologyLevel::inertial_number_se);
  combine(z, &RheologyLevel::coordination, nullptr);
  if (scatter) *scatter = sr;
  // by increasing I (decreasing k* at fixed t*); a level without usable runs stays, with its
  // failure count, and the fits skip it
  std::sort(levels.begin(), levels.end(),
            [](const RheologyLevel& a, const RheologyLevel& b) { return a.kstar > b.kstar; });
  return levels;
}

namespace {

// A law y(x; theta) fitted by weighted least squares (Eigen's Levenberg-Marquardt, MINPACK).
struct Law {
  std::function<double(double, const Eigen::VectorXd&)> f;
  std::function<Eigen::VectorXd(double, const Eigen::VectorXd&)> grad;
};

struct Residuals {
  using Scalar = double;
  const Law& law;
  const std::vector<double>&x, &y, &s;
  int n;
  int inputs() const { return n; }
  int values() const { return static_cast<int>(x.size()); }
  int operator()(const Eigen::VectorXd& th, Eigen::VectorXd& r) const {
    for (std::size_t i = 0; i < x.size(); ++i) r[i] = (law.f(x[i], th) - y[i]) / s[i];
    return 0;
  }
  int df(const Eigen::VectorXd& th, Eigen::MatrixXd& J) const {
    for (std::size_t i = 0; i < x.size(); ++i)
      J.row(static_cast<Eigen::Index>(i)) = law.grad(x[i], th).transpose() / s[i];
    return 0;
  }
};

struct RawFit {
  bool ok = false;
  std::string why_not;
  Eigen::VectorXd theta;
  Eigen::MatrixXd cov;  // unscaled (J^T W J)^-1
  double chi2 = 0;
  std::vector<double> residual_se;
};

RawFit least_squares(const Law& law, Eigen::VectorXd theta, const std::vector<double>& x,
                     const std::vector<double>& y, const std::vector<double>& s) {
  RawFit out;
  Residuals fn{law, x, y, s, static_cast<int>(theta.size())};
  Eigen::LevenbergMarquardt<Residuals, double> lm(fn);
  lm.parameters.maxfev = 2000;
  lm.parameters.xtol = 1e-12;
  lm.parameters.ftol = 1e-12;
  const int status = lm.minimize(theta);
  if (status < 1 || status > 4) {  // 1-4: converged by one of MINPACK's tests
    out.why_not = "the fit did not converge (MINPACK status " + std::to_string(status) + ")";
    return out;
  }
  Eigen::VectorXd r(x.size());
  fn(theta, r);
  Eigen::MatrixXd J(x.size(), theta.size());
  fn.df(theta, J);
  const Eigen::MatrixXd A = J.transpose() * J;
  Eigen::FullPivLU<Eigen::MatrixXd> lu(A);
  if (!lu.isInvertible() || !r.allFinite()) {
    out.why_not = "the data do not determine every parameter (singular normal matrix)";
    return out;
  }
  out.ok = true;
  out.theta = theta;
  out.cov = lu.inverse();
  out.chi2 = r.squaredNorm();
  out.residual_se.assign(r.data(), r.data() + r.size());
  for (double& v : out.residual_se) v = -v;  // (data - law) / s.e.
  return out;
}

// Fills a RheologyFit from a raw fit, with parameters mapped by `report` (value and gradient of
// each reported parameter in theta).
struct Reported {
  std::string name;
  std::function<double(const Eigen::VectorXd&)> value;
  std::function<Eigen::VectorXd(const Eigen::VectorXd&)> grad;
};

// The scatter the law leaves beyond the errors: sigma such that refitting with errors
// sqrt(s^2 + sigma^2) gives chi2/dof = 1 (bisection; 0 when chi2/dof <= 1 already).
double law_error(const Law& law, const Eigen::VectorXd& theta, const std::vector<double>& x,
                 const std::vector<double>& y, const std::vector<double>& s, int dof) {
  auto chi2_per_dof = [&](double sigma) {
    std::vector<double> se(s);
    for (double& v : se) v = std::sqrt(v * v + sigma * sigma);
    const RawFit r = least_squares(law, theta, x, y, se);
    return r.ok ? r.chi2 / dof : NAN;
  };
  if (!(chi2_per_dof(0) > 1)) return 0;
  double lo = 0, hi = *std::max_element(s.begin(), s.end());
  for (int k = 0; k < 40 && chi2_per_dof(hi) > 1; ++k) hi *= 2;
  for (int k = 0; k < 50; ++k) {
    const double mid = 0.5 * (lo + hi);
    (chi2_per_dof(mid) > 1 ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

RheologyFit finish(RheologyFit f, const RawFit& raw, const std::vector<Reported>& rep, int points,
                   const Law& law, const std::vector<double>& x, const std::vector<double>& y,
                   const std::vector<double>& s) {
  f.points = points;
  if (!raw.ok) {
    f.why_not = raw.why_not;
    return f;
  }
  f.ok = true;
  f.dof = points - static_cast<int>(raw.theta.size());
  f.chi2 = raw.chi2;
  f.chi2_per_dof = f.dof > 0 ? raw.chi2 / f.dof : NAN;
  if (f.dof > 0) {
    f.chi2_p_value =
        boost::math::cdf(boost::math::complement(boost::math::chi_squared(f.dof), raw.chi2));
    f.law_error = law_error(law, raw.theta, x, y, s, f.dof);
  }
  double scale = 1;
  if (f.dof > 0 && f.chi2_per_dof > 1) {
    scale = f.chi2_per_dof;
    f.se_scaled = true;
  }
  const double t = f.dof > 0 ? student_t_quantile(0.975, f.dof) : NAN;
  for (const Reported& r : rep) {
    FitParameter p;
    p.name = r.name;
    p.value = r.value(raw.theta);
    const Eigen::VectorXd g = r.grad(raw.theta);
    p.se = std::sqrt(scale * g.dot(raw.cov * g));
    p.ci95_lo = p.value - t * p.se;
    p.ci95_hi = p.value + t * p.se;
    f.parameters.push_back(p);
  }
  f.residual_se = raw.residual_se;
  if (!x.empty()) {
    const auto [lo, hi] = std::minmax_element(x.begin(), x.end());
    constexpr int kBand = 33;
    for (int k = 0; k < kBand; ++k) {
      const double i = *lo * std::pow(*hi / *lo, double(k) / (kBand - 1));
      const Eigen::VectorXd g = law.grad(i, raw.theta);
      f.band.push_back({i, law.f(i, raw.theta), std::sqrt(scale * g.dot(raw.cov * g))});
    }
  }
  return f;
}

Eigen::VectorXd unit(int n, int i) {
  Eigen::VectorXd v = Eigen::VectorXd::Zero(n);
  v[i] = 1;
  return v;
}

// (I, stress ratio, s.e.) of the levels that have one: tau_xy/p or tau_xy/tau_yy
void stress_ratio_points(const std::vector<RheologyLevel>& levels, bool use_mean_pressure,
                         std::vector<double>& x, std::vector<double>& y, std::vector<double>& s) {
  for (const RheologyLevel& l : levels) {
    const double v = use_mean_pressure ? l.mu_p : l.mu, e = use_mean_pressure ? l.mu_p_se : l.mu_se;
    if (!(e > 0) || !std::isfinite(v)) continue;
    x.push_back(l.inertial_number);
    y.push_back(v);
    s.push_back(e);
  }
}

}  // namespace

RheologyFit fit_mu_of_inertial(const std::vector<RheologyLevel>& levels, bool use_mean_pressure) {
  RheologyFit f;
  f.quantity = use_mean_pressure ? "mu_p" : "mu";
  f.law = use_mean_pressure ? "tau_xy/p = mu_s + (mu_2 - mu_s)/(1 + I_0/I), p = tr(sigma)/3"
                            : "tau_xy/tau_yy = mu_s + (mu_2 - mu_s)/(1 + I_0/I)";
  std::vector<double> x, y, s;
  stress_ratio_points(levels, use_mean_pressure, x, y, s);
  f.points = static_cast<int>(x.size());
  if (x.size() < 4) {
    f.why_not =
        "a three-parameter law needs 4 or more levels with errors, got " + std::to_string(x.size());
    return f;
  }
  // theta = (mu_s, mu_2 - mu_s, ln I_0): I_0 > 0 by construction
  Law law;
  law.f = [](double i, const Eigen::VectorXd& th) {
    return th[0] + th[1] / (1.0 + std::exp(th[2]) / i);
  };
  law.grad = [](double i, const Eigen::VectorXd& th) {
    const double q = std::exp(th[2]) / i, d = 1.0 + q;
    Eigen::VectorXd g(3);
    g << 1, 1.0 / d, -th[1] * q / (d * d);
    return g;
  };
  const auto [lo, hi] = std::minmax_element(y.begin(), y.end());
  const double range = std::max(*hi - *lo, 1e-3);
  // start: mu_s below the smallest value, mu_2 above the largest, I_0 mid-sweep (log scale)
  Eigen::VectorXd th0(3);
  th0 << *lo - 0.1 * range, 1.5 * range, 0.5 * (std::log(x.front()) + std::log(x.back()));
  RawFit best;
  for (double shift : {0.0, 1.5, -1.5, 3.0}) {  // a few starts in ln I_0: the law is not convex
    Eigen::VectorXd th = th0;
    th[2] += shift;
    RawFit r = least_squares(law, th, x, y, s);
    if (r.ok && (!best.ok || r.chi2 < best.chi2)) best = r;
    if (!best.ok && !r.ok) best.why_not = r.why_not;
  }
  // mu_2 and I_0 run off together when mu does not level off within the sweep
  if (!best.ok || std::exp(best.theta[2]) > 100 * x.back()) {
    best.ok = false;
    char b[160];
    std::snprintf(b, sizeof b,
                  "mu_2 and I_0 are not determined: mu does not level off up to I = %.3g (see "
                  "the linear law)",
                  x.back());
    best.why_not = b;
  }
  const std::vector<Reported> rep = {
      {"mu_s", [](const Eigen::VectorXd& t) { return t[0]; },
       [](const Eigen::VectorXd&) { return unit(3, 0); }},
      {"mu_2", [](const Eigen::VectorXd& t) { return t[0] + t[1]; },
       [](const Eigen::VectorXd&) {
         Eigen::VectorXd g(3);
         g << 1, 1, 0;
         return g;
       }},
      {"I_0", [](const Eigen::VectorXd& t) { return std::exp(t[2]); },
       [](const Eigen::VectorXd& t) {
         Eigen::VectorXd g = Eigen::VectorXd::Zero(3);
         g[2] = std::exp(t[2]);
         return g;
       }}};
  return finish(f, best, rep, static_cast<int>(x.size()), law, x, y, s);
}

RheologyFit fit_mu_linear(const std::vector<RheologyLevel>& levels, bool use_mean_pressure) {
  RheologyFit f;
  f.quantity = use_mean_pressure ? "mu_p" : "mu";
  f.law = use_mean_pressure ? "tau_xy/p = mu_s + a I" : "tau_xy/tau_yy = mu_s + a I";
  std::vector<double> x, y, s;
  stress_ratio_points(levels, use_mean_pressure, x, y, s);
  f.points = static_cast<int>(x.size());
  if (x.size() < 3) {
    f.why_not =
        "a two-parameter law needs 3 or more levels with errors, got " + std::to_string(x.size());
    return f;
  }
  Law lin;
  lin.f = [](double i, const Eigen::VectorXd& th) { return th[0] + th[1] * i; };
  lin.grad = [](double i, const Eigen::VectorXd&) {
    Eigen::VectorXd g(2);
    g << 1, i;
    return g;
  };
  Eigen::VectorXd t2(2);
  t2 << y.front(), 1.0;
  const std::vector<Reported> rep = {{"mu_s", [](const Eigen::VectorXd& t) { return t[0]; },
                                      [](const Eigen::VectorXd&) { return unit(2, 0); }},
                                     {"a", [](const Eigen::VectorXd& t) { return t[1]; },
                                      [](const Eigen::VectorXd&) { return unit(2, 1); }}};
  return finish(f, least_squares(lin, t2, x, y, s), rep, f.points, lin, x, y, s);
}

RheologyFit fit_phi_of_inertial(const std::vector<RheologyLevel>& levels, bool beta_free) {
  RheologyFit f;
  f.quantity = "nu";
  f.law = beta_free ? "phi = phi_c - b I^beta" : "phi = phi_c - b I";
  std::vector<double> x, y, s;
  for (const RheologyLevel& l : levels) {
    if (!(l.nu_se > 0) || !std::isfinite(l.nu)) continue;
    x.push_back(l.inertial_number);
    y.push_back(l.nu);
    s.push_back(l.nu_se);
  }
  f.points = static_cast<int>(x.size());
  const std::size_t need = beta_free ? 4 : 3;
  if (x.size() < need) {
    f.why_not = std::string(beta_free ? "a three" : "a two") + "-parameter law needs " +
                std::to_string(need) + " or more levels with errors, got " +
                std::to_string(x.size());
    return f;
  }
  // the linear law first (it also starts the free-beta fit)
  Law lin;
  lin.f = [](double i, const Eigen::VectorXd& th) { return th[0] - th[1] * i; };
  lin.grad = [](double i, const Eigen::VectorXd&) {
    Eigen::VectorXd g(2);
    g << 1, -i;
    return g;
  };
  Eigen::VectorXd t2(2);
  t2 << *std::max_element(y.begin(), y.end()), 0.1;
  const RawFit rl = least_squares(lin, t2, x, y, s);
  if (!beta_free) {
    const std::vector<Reported> rep = {{"phi_c", [](const Eigen::VectorXd& t) { return t[0]; },
                                        [](const Eigen::VectorXd&) { return unit(2, 0); }},
                                       {"b", [](const Eigen::VectorXd& t) { return t[1]; },
                                        [](const Eigen::VectorXd&) { return unit(2, 1); }}};
    return finish(f, rl, rep, static_cast<int>(x.size()), lin, x, y, s);
  }
  // theta = (phi_c, ln b, beta)
  Law law;
  law.f = [](double i, const Eigen::VectorXd& th) {
    return th[0] - std::exp(th[1]) * std::pow(i, th[2]);
  };
  law.grad = [](double i, const Eigen::VectorXd& th) {
    const double v = std::exp(th[1]) * std::pow(i, th[2]);
    Eigen::VectorXd g(3);
    g << 1, -v, -v * std::log(i);
    return g;
  };
  RawFit best;
  for (double beta : {1.0, 0.5, 1.5, 0.3}) {
    Eigen::VectorXd th(3);
    const double b0 = rl.ok && rl.theta[1] > 0 ? rl.theta[1] : 0.1;
    th << (rl.ok ? rl.theta[0] : y.front()), std::log(b0), beta;
    RawFit r = least_squares(law, th, x, y, s);
    if (r.ok && (!best.ok || r.chi2 < best.chi2)) best = r;
    if (!best.ok && !r.ok) best.why_not = r.why_not;
  }
  const std::vector<Reported> rep = {{"phi_c", [](const Eigen::VectorXd& t) { return t[0]; },
                                      [](const Eigen::VectorXd&) { return unit(3, 0); }},
                                     {"b", [](const Eigen::VectorXd& t) { return std::exp(t[1]); },
                                      [](const Eigen::VectorXd& t) {
                                        Eigen::VectorXd g = Eigen::VectorXd::Zero(3);
                                        g[1] = std::exp(t[1]);
                                        return g;
                                      }},
                                     {"beta", [](const Eigen::VectorXd& t) { return t[2]; },
                                      [](const Eigen::VectorXd&) { return unit(3, 2); }}};
  return finish(f, best, rep, static_cast<int>(x.size()), law, x, y, s);
}

std::vector<PublishedValue> published_rheology(double mu, double eps) {
  // Values are given with the conditions they hold for; `checked` says whether the number was
  // read in the source's own text while this table was written (see docs/RHEOLOGY.md).
  std::vector<PublishedValue> v;
  const std::string jop =
      "Jop, Forterre & Pouliquen, Nature 441, 727 (2006); GDR MiDi, Eur. Phys. J. E 14, 341 "
      "(2004)";
  const std::string beads =
      "glass beads (d = 0.5 mm), experiments: inclined plane and heap flows; mu = shear / normal "
      "stress on the flow plane";
  v.push_back({"Jop et al. 2006", jop, "mu_s", "mu", beads, "tan 20.9 deg", 0.38, false});
  v.push_back({"Jop et al. 2006", jop, "mu_2", "mu", beads, "tan 32.76 deg", 0.64, false});
  v.push_back({"Jop et al. 2006", jop, "I_0", "mu", beads, "", 0.279, false});
  const std::string chialvo = "Chialvo, Sun & Sundaresan, Phys. Rev. E 85, 021305 (2012)";
  const std::string cond = "3D DEM simple shear, soft frictional spheres, particle friction 0.5";
  v.push_back({"Chialvo et al. 2012", chialvo, "phi_c", "", cond,
               "critical (jamming) volume fraction at particle friction 0.5; about 0.58-0.59, "
               "falling with friction from 0.64 at 0",
               0.585, false});
  const std::string dacruz =
      "da Cruz, Emam, Prochnow, Roux & Chevoir, Phys. Rev. E 72, 021309 (2005)";
  v.push_back({"da Cruz et al. 2005", dacruz, "mu_s", "mu_linear",
               "2D DEM discs, particle friction 0.4, controlled pressure; linear law mu = mu_min "
               "+ b I",
               "mu_min of the linear law; 2D, so phi is not comparable", 0.26, false});
  (void)mu;
  (void)eps;
  return v;
}

RheologyReport fit_rheology(const RheologySpec& spec, const MapPlan& plan,
                            const std::vector<RunSummary>& summaries) {
  ScatterRatios sr;
  std::vector<RheologyLevel> levels = rheology_levels(plan, summaries, &sr);
  return fit_rheology_levels(spec, std::move(levels), sr);
}

RheologyReport fit_rheology_levels(const RheologySpec& spec, std::vector<RheologyLevel> levels,
                                   const ScatterRatios& scatter) {
  RheologyReport r;
  r.spec = spec;
  r.levels = std::move(levels);
  r.scatter = scatter;
  r.mu_fit = fit_mu_of_inertial(r.levels, false);
  r.mu_p_fit = fit_mu_of_inertial(r.levels, true);
  r.mu_linear_fit = fit_mu_linear(r.levels, false);
  r.mu_p_linear_fit = fit_mu_linear(r.levels, true);
  r.phi_fit = fit_phi_of_inertial(r.levels, true);
  r.phi_linear_fit = fit_phi_of_inertial(r.levels, false);
  r.published = published_rheology(spec.base.mu, spec.base.eps);
  int failed = 0, unconverged = 0, pending = 0;
  for (const RheologyLevel& l : r.levels) {
    failed += l.failed;
    unconverged += l.unconverged;
    pending += l.pending;
  }
  if (pending)
    r.notes.push_back(std::to_string(pending) +
                      " runs have not finished: the fits use the finished ones");
  if (failed) r.notes.push_back(std::to_string(failed) + " runs failed and are left out");
  if (unconverged)
    r.notes.push_back(std::to_string(unconverged) +
                      " runs reached the strain limit before their error targets; their errors "
                      "are used as measured");
  if (spec.replicas < 2)
    r.notes.push_back(
        "one seed per level: the errors are batch-means errors only, which "
        "understate the scatter between packings (use replicas >= 2)");
  return r;
}

}  // namespace regimemap::regime
