#include "regime/classifier.hpp"

#include <algorithm>
#include <boost/math/distributions/normal.hpp>
#include <boost/math/distributions/students_t.hpp>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <string>

#include "schema/canonical.hpp"

namespace regimemap::regime {

using engine::RunSummary;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string fmt(const char* f, double a) {
  char b[64];
  std::snprintf(b, sizeof b, f, a);
  return b;
}

// One measured value of a run on the fit's axes; dof: the degrees of freedom of sigma.
struct Measured {
  double x = 0, y = 0, sigma = 0, dof = kInf;
  bool strain_limited = false;  // its run stopped at the strain limit short of its s.e. target
};

// Degrees of freedom of a run's batch-means s.e.: its steady blocks - 1 (unknown: infinite).
double block_dof(const RunSummary& s) {
  return s.steady_blocks >= 2 ? s.steady_blocks - 1.0 : kInf;
}

// Welch-Satterthwaite degrees of freedom of a sum of variance components {variance, dof}.
double welch_dof(const std::vector<std::pair<double, double>>& parts) {
  double sum = 0, den = 0;
  for (const auto& [v, dof] : parts) {
    sum += v;
    if (std::isfinite(dof) && dof > 0) den += v * v / dof;
  }
  if (!(den > 0)) return kInf;
  return sum * sum / den;
}

// Reads (x, y, sigma) from a run; returns why the run cannot be used (empty: usable).
using Extract = std::string (*)(const RunSummary&, const Thresholds&, Measured&);

std::string failed_reason(const RunSummary& s) {
  if (s.status == "failed") return "run failed: " + (s.reason.empty() ? "no reason" : s.reason);
  return {};
}

// ln tau^_yy against ln K^ (volume mode).
std::string extract_elastic(const RunSummary& s, const Thresholds& t, Measured& m) {
  if (std::string r = failed_reason(s); !r.empty()) return r;
  const double n = s.exponent > 0 ? s.exponent : 1.0;
  const double tau = s.stress.yy, hat = s.stress_elastic_scaled_yy;
  if (!(tau > 0) || !std::isfinite(tau) || !(hat > 0) || !std::isfinite(hat))
    return "no positive tau_yy to take the logarithm of";
  if (!(s.params.kstar > 0)) return "k* not positive";
  double rel = std::isfinite(s.stress_se.yy) && s.stress_se.yy > 0 ? s.stress_se.yy / tau : 0;
  rel = std::max(rel, t.min_relative_se);
  m.x = std::log(s.params.kstar) / n;
  m.y = std::log(hat);
  m.sigma = rel / n;  // s.e. of ln tau^ = s.e.(tau_yy) / (n tau_yy)
  return {};
}

// nu against ln k* (stress mode, fixed t*).
std::string extract_nu(const RunSummary& s, const Thresholds& t, Measured& m) {
  if (std::string r = failed_reason(s); !r.empty()) return r;
  if (!(s.nu > 0) || !std::isfinite(s.nu)) return "no measured nu";
  m.x = std::log(s.params.kstar);
  m.y = s.nu;
  m.sigma = std::max(std::isfinite(s.nu_se) ? s.nu_se : 0.0, t.min_relative_se * s.nu);
  return {};
}

// nu against ln t* (stress mode, fixed k*).
std::string extract_nu_tstar(const RunSummary& s, const Thresholds& t, Measured& m) {
  std::string r = extract_nu(s, t, m);
  if (r.empty() && !(s.params.tstar > 0)) r = "t* not positive";
  if (r.empty()) m.x = std::log(s.params.tstar);
  return r;
}

// tau_xy/tau_yy against ln k* (stress mode, fixed t*).
std::string extract_ratio(const RunSummary& s, const Thresholds& t, Measured& m) {
  if (std::string r = failed_reason(s); !r.empty()) return r;
  if (!std::isfinite(s.stress_ratio)) return "no stress ratio";
  m.x = std::log(s.params.kstar);
  m.y = s.stress_ratio;
  const double se = std::isfinite(s.stress_ratio_se) ? s.stress_ratio_se : 0.0;
  m.sigma = std::max(se, t.min_relative_se * std::abs(s.stress_ratio));
  if (!(m.sigma > 0)) m.sigma = t.min_relative_se;
  return {};
}

// One level of a fit (a k* or t* neighbour) and its runs, replica 0 first (empty: none).
struct Role {
  const char* name;
  std::vector<const RunSummary*> runs;
};

Role role_of(const char* name, const RunSummary* first,
             const std::vector<const RunSummary*>& more) {
  Role r{name, {}};
  if (first) r.runs.push_back(first);
  for (const RunSummary* s : more)
    if (s) r.runs.push_back(s);
  return r;
}

// The fit through the usable runs of `roles` (the centre is roles[1]).
struct Fit {
  bool ok = false;
  std::string method = "none";
  Slope slope;
  double scatter_ratio = kNaN;  // sqrt(phi), the between-replica scatter over the runs' s.e.
  std::string why_not;          // when !ok
};

std::string key_of(const RunSummary& s) {
  return schema::run_key(s.params, s.engine_version);
}

void record_use(Evidence& ev, const char* role, int replica, const RunSummary& s,
                const std::string& reason) {
  const std::string key = key_of(s);
  for (RunUse& u : ev.runs)
    if (u.role == role && u.key == key) {
      u.used = u.used || reason.empty();
      if (u.used) u.reason.clear();
      return;
    }
  RunUse u;
  u.role = role;
  u.replica = replica;
  u.kstar = s.params.kstar;
  u.tstar = s.params.mode == engine::Mode::stress ? s.params.tstar : 0.0;
  u.key = key;
  u.status = s.status;
  u.reason = reason;
  u.used = reason.empty();
  u.seed = s.params.seed;
  u.strain = s.strain;
  u.max_strain = s.params.max_strain;
  u.relative_se_yy = s.stress.yy != 0 ? std::abs(s.stress_se.yy / s.stress.yy) : kNaN;
  u.target_se = s.params.target_se;
  ev.runs.push_back(u);
}

// Replicas at a level are averaged with inverse-variance weights; the slope through the level
// means has the within-run s.e. (dof by Welch-Satterthwaite over the runs' block dof) or, when
// the replicas scatter more than their errors say (Birge ratio phi = chi2 / (runs - levels) > 1),
// that s.e. times sqrt(phi) with runs - levels dof (classifier.hpp, docs/REGIMES.md).
Fit fit_along(const Role (&roles)[3], Extract extract, const Thresholds& t, Evidence& ev,
              const char* what) {
  Fit f;
  bool have[3] = {false, false, false};
  std::string why[3];
  std::vector<Measured> got[3];
  int strain_limited = 0, runs_used = 0;
  for (int i = 0; i < 3; ++i) {
    if (roles[i].runs.empty()) {
      why[i] = "no neighbour";
      continue;
    }
    std::vector<std::pair<int, std::string>> unused;
    for (std::size_t r = 0; r < roles[i].runs.size(); ++r) {
      const RunSummary& run = *roles[i].runs[r];
      Measured m;
      const std::string w = extract(run, t, m);
      record_use(ev, roles[i].name, static_cast<int>(r), run, w);
      if (!w.empty()) {
        unused.emplace_back(static_cast<int>(r), w);
        continue;
      }
      m.dof = block_dof(run);
      if (run.status == "strain_limit") {
        m.strain_limited = true;
        ++strain_limited;
      }
      ++runs_used;
      got[i].push_back(m);
    }
    // a failed centre replica fails the point (the point's parameters are beyond what the
    // engine can run at that seed); a failed neighbour replica is only left out
    have[i] = !got[i].empty() && (i != 1 || unused.empty());
    if (!have[i]) {
      why[i] = unused.front().second;
      continue;
    }
    for (const auto& [r, w] : unused)
      ev.notes.push_back(
          std::string(what) + ": " + roles[i].name + " replica " + std::to_string(r) + " (k* " +
          fmt("%g", roles[i].runs[static_cast<std::size_t>(r)]->params.kstar) + ") not used: " + w);
  }
  if (!have[1]) {
    f.why_not = "centre run unusable: " + why[1];
    return f;
  }
  if (strain_limited > 0)
    ev.notes.push_back(std::string(what) + ": " + std::to_string(strain_limited) + " of " +
                       std::to_string(runs_used) +
                       " runs stopped at the strain limit short of their s.e. target: their s.e. "
                       "counted x" +
                       fmt("%g", t.strain_limit_se_factor));
  for (int i : {0, 2})
    if (!roles[i].runs.empty() && !have[i])
      ev.notes.push_back(std::string(what) + ": " + roles[i].name + " run (k* " +
                         fmt("%g", roles[i].runs.front()->params.kstar) + ") not used: " + why[i]);
  // level means (inverse-variance weighted over replicas) and the replicas' chi2 about them
  std::vector<double> x, y, sg;
  std::vector<const std::vector<Measured>*> levels;
  double chi2 = 0;
  int between_dof = 0;
  for (int i = 0; i < 3; ++i) {
    if (!have[i]) continue;
    double sw = 0, swy = 0;
    for (const Measured& m : got[i]) {
      sw += 1 / (m.sigma * m.sigma);
      swy += m.y / (m.sigma * m.sigma);
    }
    const double mean = swy / sw;
    for (const Measured& m : got[i]) chi2 += (m.y - mean) * (m.y - mean) / (m.sigma * m.sigma);
    between_dof += static_cast<int>(got[i].size()) - 1;
    x.push_back(got[i].front().x);
    y.push_back(mean);
    sg.push_back(1 / std::sqrt(sw));
    levels.push_back(&got[i]);
  }
  if (x.size() < 2) {
    f.why_not = std::string("no usable neighbour for ") + what + " (" + roles[0].name + ": " +
                why[0] + "; " + roles[2].name + ": " + why[2] + ")";
    return f;
  }
  try {
    f.slope = weighted_slope(x, y, sg);
  } catch (const std::invalid_argument& e) {
    f.why_not = std::string(what) + ": " + e.what();
    return f;
  }
  // within-run dof: the slope is sum over runs of (x_i - xm) w_ir y_ir / Sxx
  double sw = 0, swx = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sw += 1 / (sg[i] * sg[i]);
    swx += x[i] / (sg[i] * sg[i]);
  }
  const double xm = swx / sw, sxx = 1 / (f.slope.se * f.slope.se);
  std::vector<std::pair<double, double>> parts;
  // the slope's variance with the strain-limited runs' s.e. counted strain_limit_se_factor times
  // (the same weights, so the same slope: only its error grows)
  double var = 0, var_limited = 0;
  const double f2 = t.strain_limit_se_factor * t.strain_limit_se_factor;
  for (std::size_t i = 0; i < x.size(); ++i)
    for (const Measured& m : *levels[i]) {
      const double c = (x[i] - xm) / (m.sigma * m.sigma) / sxx;
      parts.emplace_back(c * c * m.sigma * m.sigma, m.dof);
      var += c * c * m.sigma * m.sigma;
      var_limited += c * c * m.sigma * m.sigma * (m.strain_limited ? f2 : 1.0);
    }
  f.slope.dof = welch_dof(parts);
  // the larger of the error scales: the replicas' scatter (Birge ratio) and the strain-limited
  // runs' s.e. counted strain_limit_se_factor times (both say the batch-means s.e. is too small)
  const double limited_ratio = var > 0 && var_limited > var ? std::sqrt(var_limited / var) : 1.0;
  double scale = limited_ratio;
  if (between_dof > 0) {
    const double phi = chi2 / between_dof;
    f.scatter_ratio = std::sqrt(phi);
    if (phi > 1 && std::sqrt(phi) > limited_ratio) {
      scale = std::sqrt(phi);
      f.slope.dof = between_dof;
    }
  }
  f.slope.se *= scale;
  f.ok = true;
  f.method = x.size() == 3 ? "three_point" : have[0] ? "two_point_lower" : "two_point_upper";
  return f;
}

// Coarse classes of the first decision; inertial is split afterwards.
enum class Coarse { quasistatic, elastic_inertial, inertial };

Regime coarse_to_regime(Coarse c, Regime inertial_side) {
  switch (c) {
    case Coarse::quasistatic:
      return Regime::elastic_quasistatic;
    case Coarse::elastic_inertial:
      return Regime::elastic_inertial;
    case Coarse::inertial:
      return inertial_side;
  }
  return Regime::failed;
}

// A two-sided decision at one threshold: the side the evidence is on, the other side, and the
// distance in standard errors (or band units).
struct Decision {
  bool upper = false;  // evidence above the threshold
  double z = 0;
  double dof = kInf;  // of the s.e. z is measured in
  double confidence() const { return confidence_from_z(z, dof); }
};

Decision decide(double value, double se, double threshold, double dof) {
  Decision d;
  d.upper = value > threshold;
  d.z = se > 0 ? std::abs(value - threshold) / se : kInf;
  d.dof = dof;
  return d;
}

// A positive quantity of the centre run(s) without an s.e. (t_c/T_bc, I): the geometric mean
// over replicas and the s.e. of the mean of its logarithm (n >= 2).
struct LogMean {
  double value = kNaN, se = kNaN;
  int n = 0;
};

LogMean log_mean(const std::vector<double>& v) {
  LogMean m;
  double s = 0, s2 = 0;
  for (double x : v)
    if (x > 0 && std::isfinite(x)) {
      s += std::log(x);
      s2 += std::log(x) * std::log(x);
      ++m.n;
    }
  if (m.n == 0) return m;
  const double mean = s / m.n;
  m.value = std::exp(mean);
  if (m.n >= 2) m.se = std::sqrt(std::max(0.0, (s2 - m.n * mean * mean) / (m.n - 1)) / m.n);
  return m;
}

// Relative-band decision for quantities without s.e. (t_c/T_bc, I): the distance of ln x from
// ln threshold in units of ln(1 + band), or of the replicas' s.e. (Student-t, n - 1 dof) when
// that is wider.
Decision decide_ratio(const LogMean& v, double threshold, double band) {
  Decision d;
  d.upper = v.value > threshold;
  const double dist = std::abs(std::log(v.value / threshold)), b = std::log1p(band);
  if (v.n >= 2 && v.se > b) {
    d.z = dist / v.se;
    d.dof = v.n - 1;
  } else {
    d.z = dist / b;
  }
  return d;
}

struct Split {
  Regime side = Regime::inertial_collisional, other = Regime::inertial_noncollisional;
  double z = 0, dof = kInf;
  std::string words;
};

Split split_inertial(const std::vector<const RunSummary*>& centres, const Thresholds& t,
                     Evidence& ev) {
  Split s;
  std::vector<double> ratios;
  for (const RunSummary* c : centres) ratios.push_back(c->contact_time_ratio);
  const LogMean lm = log_mean(ratios);
  const double r = lm.value, thr = t.collisional_contact_time_ratio;
  if (lm.n == 0) {
    ev.notes.push_back("no contact ended in the averaging window: t_c/T_bc unknown");
    s.words = "t_c/T_bc unknown";
    return s;
  }
  const Decision d = decide_ratio(lm, thr, t.relative_band);
  if (d.upper) std::swap(s.side, s.other);
  s.z = d.z;
  s.dof = d.dof;
  s.words = "t_c/T_bc " + fmt("%.3g", r) + (d.upper ? " > " : " <= ") + fmt("%g", thr) +
            (d.upper ? " (non-collisional)" : " (collisional)");
  return s;
}

// The centre runs that did not fail (replica 0 first); replica 0 alone when all failed.
std::vector<const RunSummary*> usable_centres(const Neighbourhood& n) {
  std::vector<const RunSummary*> out;
  for (const RunSummary* s : role_of("center", n.center, n.more.center).runs)
    if (s->status != "failed") out.push_back(s);
  if (out.empty()) out.push_back(n.center);
  return out;
}

int replica_count(const Neighbourhood& n) {
  std::size_t r = 0;
  const Role roles[] = {role_of("", n.lower, n.more.lower), role_of("", n.center, n.more.center),
                        role_of("", n.upper, n.more.upper),
                        role_of("", n.tstar_lower, n.more.tstar_lower),
                        role_of("", n.tstar_upper, n.more.tstar_upper)};
  for (const Role& x : roles) r = std::max(r, x.runs.size());
  return static_cast<int>(r);
}

// The point and the centre run's values (with replicas: their mean; t_c/T_bc and I their
// geometric mean, as the decisions use them).
void fill_centre(Classification& c, const Neighbourhood& n,
                 const std::vector<const RunSummary*>& cs) {
  const RunSummary& s = *n.center;
  auto mean = [&](double RunSummary::*f) {
    double sum = 0;
    int k = 0;
    for (const RunSummary* r : cs)
      if (std::isfinite(r->*f)) {
        sum += r->*f;
        ++k;
      }
    return k ? sum / k : s.*f;
  };
  auto gmean = [&](double RunSummary::*f) {
    std::vector<double> v;
    for (const RunSummary* r : cs) v.push_back(r->*f);
    const LogMean m = log_mean(v);
    return m.n ? m.value : s.*f;
  };
  c.mode = s.params.mode;
  c.nu = s.params.mode == engine::Mode::volume ? s.params.nu : mean(&RunSummary::nu);
  c.tstar = s.params.mode == engine::Mode::stress ? s.params.tstar : 0.0;
  c.kstar = s.params.kstar;
  Evidence& e = c.evidence;
  e.replicas = replica_count(n);
  e.steady_blocks = cs.front()->steady_blocks;
  for (const RunSummary* r : cs) e.steady_blocks = std::min(e.steady_blocks, r->steady_blocks);
  e.contact_time_ratio = gmean(&RunSummary::contact_time_ratio);
  e.coordination = mean(&RunSummary::coordination);
  e.inertial_number = gmean(&RunSummary::inertial_number);
  e.stress_elastic_scaled_yy = mean(&RunSummary::stress_elastic_scaled_yy);
  e.stress_elastic_scaled_xy = mean(&RunSummary::stress_elastic_scaled_xy);
  e.stress_inertial_scaled_yy = mean(&RunSummary::stress_inertial_scaled_yy);
  e.stress_inertial_scaled_xy = mean(&RunSummary::stress_inertial_scaled_xy);
  e.nu = mean(&RunSummary::nu);
  e.stress_ratio = mean(&RunSummary::stress_ratio);
  // the s.e. of those means: sqrt(sum of the runs' se^2) / runs, each run's from its batch means
  // (a scaled stress has the relative s.e. of the stress, over n for tau^ = (tau/k)^(1/n))
  auto se_of_mean = [&](auto se_of) {
    double sum = 0;
    int k = 0;
    for (const RunSummary* r : cs) {
      const double v = se_of(*r);
      if (std::isfinite(v)) {
        sum += v * v;
        ++k;
      }
    }
    return k ? std::sqrt(sum) / k : kNaN;
  };
  auto rel = [](double se, double v) { return v != 0 ? std::abs(se / v) : kNaN; };
  auto expo = [](const RunSummary& r) { return r.exponent > 0 ? r.exponent : 1.0; };
  e.stress_elastic_scaled_yy_se = se_of_mean([&](const RunSummary& r) {
    return r.stress_elastic_scaled_yy * rel(r.stress_se.yy, r.stress.yy) / expo(r);
  });
  e.stress_elastic_scaled_xy_se = se_of_mean([&](const RunSummary& r) {
    return r.stress_elastic_scaled_xy * rel(r.stress_se.xy, r.stress.xy) / expo(r);
  });
  e.stress_inertial_scaled_yy_se = se_of_mean([&](const RunSummary& r) {
    return r.stress_inertial_scaled_yy * rel(r.stress_se.yy, r.stress.yy);
  });
  e.stress_inertial_scaled_xy_se = se_of_mean([&](const RunSummary& r) {
    return r.stress_inertial_scaled_xy * rel(r.stress_se.xy, r.stress.xy);
  });
  e.nu_se = se_of_mean([](const RunSummary& r) { return r.nu_se; });
  e.stress_ratio_se = se_of_mean([](const RunSummary& r) { return r.stress_ratio_se; });
  e.coordination_se = se_of_mean([](const RunSummary& r) { return r.coordination_se; });
}

Classification fail(Classification c, const std::string& why) {
  c.regime = c.best = Regime::failed;
  c.candidates.clear();
  c.confidence = 0;
  c.reason = why;
  return c;
}

// Finishes a classification from the first (coarse) decision: `coarse` is the side the evidence
// lies on, `across` the class across the nearest threshold, z the distance in s.e.; inertial is
// resolved by the contact-time split.
// conf: the first decision's (unrounded) confidence.
void conclude_raw(Classification& c, Coarse coarse, Coarse across, double z, double conf,
                  const Split& split, const Thresholds& t, std::string words) {
  if (z < t.uncertain_se) {
    c.regime = Regime::uncertain;
    c.candidates = {coarse_to_regime(coarse, split.side), coarse_to_regime(across, split.side)};
    c.best = c.candidates[0];
    c.confidence = conf;
    c.reason = words + ": within " + fmt("%g", t.uncertain_se) + " s.e. of the threshold";
    if (coarse == Coarse::inertial || across == Coarse::inertial) c.reason += "; " + split.words;
    return;
  }
  if (coarse != Coarse::inertial) {
    c.regime = c.best = coarse_to_regime(coarse, split.side);
    c.confidence = conf;
    c.reason = words;
    return;
  }
  words += "; " + split.words;
  const double conf_split = confidence_from_z(split.z, split.dof);
  if (split.z < t.uncertain_se) {
    c.regime = Regime::uncertain;
    c.candidates = {split.side, split.other};
    c.best = split.side;
    c.confidence = std::min(conf, conf_split);
    c.reason = words + ": within the t_c/T_bc band";
    return;
  }
  c.regime = c.best = split.side;
  c.confidence = std::min(conf, conf_split);
  c.reason = words;
}

void conclude(Classification& c, Coarse coarse, Coarse across, double z, double conf,
              const Split& split, const Thresholds& t, const std::string& words) {
  conclude_raw(c, coarse, across, z, conf, split, t, words);
  c.confidence = reported_confidence(c.confidence);
}

}  // namespace

double confidence_from_z(double z, double dof) {
  if (!(z >= 0)) return 0.0;
  if (std::isinf(z)) return 1.0;
  if (!(dof > 0) || !std::isfinite(dof)) return std::erf(z / std::sqrt(2.0));
  const boost::math::students_t dist(dof);
  // 2 F(z) - 1 = 1 - 2 F(-z), without the cancellation near 1
  return 1.0 - 2.0 * boost::math::cdf(dist, -z);
}

double reported_confidence(double c) {
  if (!(c > 0)) return 0.0;
  char b[32];
  std::snprintf(b, sizeof b, "%.3g", std::min(c, 1.0));
  return std::min(std::strtod(b, nullptr), 0.999);
}

double student_t_quantile(double p, double dof) {
  if (!(p > 0 && p < 1)) throw std::invalid_argument("student_t_quantile: p must be in (0, 1)");
  if (!(dof > 0) || !std::isfinite(dof))
    return boost::math::quantile(boost::math::normal_distribution<double>(), p);
  return boost::math::quantile(boost::math::students_t(dof), p);
}

Slope weighted_slope(const std::vector<double>& x, const std::vector<double>& y,
                     const std::vector<double>& sigma) {
  if (x.size() < 2 || y.size() != x.size() || sigma.size() != x.size())
    throw std::invalid_argument("a slope needs two or more points");
  double sw = 0, swx = 0, swy = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double w = 1.0 / (sigma[i] * sigma[i]);
    sw += w;
    swx += w * x[i];
    swy += w * y[i];
  }
  const double xm = swx / sw, ym = swy / sw;
  double sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double w = 1.0 / (sigma[i] * sigma[i]);
    sxx += w * (x[i] - xm) * (x[i] - xm);
    sxy += w * (x[i] - xm) * (y[i] - ym);
  }
  if (!(sxx > 0) || !std::isfinite(sxx))
    throw std::invalid_argument("the points have no spread in x");
  return {sxy / sxx, 1.0 / std::sqrt(sxx)};
}

// What both modes start from: the centre's values filled in (fill_centre), its usable runs, and
// the three levels along k* with their runs.
struct AlongKstar {
  std::vector<const RunSummary*> centres;
  Role roles[3];
};

AlongKstar start_classification(Classification& c, const Neighbourhood& n, const char* who) {
  if (!n.center) throw std::invalid_argument(std::string(who) + ": no centre run");
  AlongKstar a;
  a.centres = usable_centres(n);
  fill_centre(c, n, a.centres);
  a.roles[0] = role_of("lower", n.lower, n.more.lower);
  a.roles[1] = role_of("center", n.center, n.more.center);
  a.roles[2] = role_of("upper", n.upper, n.more.upper);
  return a;
}

Classification classify_volume(const Neighbourhood& n, const Thresholds& t) {
  Classification c;
  const AlongKstar along = start_classification(c, n, "classify_volume");
  const std::vector<const RunSummary*>& centres = along.centres;
  const auto& roles = along.roles;
  Evidence& ev = c.evidence;
  const Fit f = fit_along(roles, extract_elastic, t, ev, "slope");
  if (!f.ok) return fail(c, f.why_not);
  ev.method = f.method;
  ev.has_slope = true;
  ev.slope = f.slope.value;
  ev.slope_se = f.slope.se;
  ev.slope_dof = f.slope.dof;
  ev.slope_scatter_ratio = f.scatter_ratio;
  const double s = f.slope.value, se = f.slope.se;
  const Decision dq = decide(s, se, t.quasistatic_slope, f.slope.dof);
  const Decision di = decide(s, se, t.inertial_slope, f.slope.dof);
  const Coarse coarse = dq.upper   ? Coarse::quasistatic
                        : di.upper ? Coarse::elastic_inertial
                                   : Coarse::inertial;
  Coarse across;
  const Decision* d;
  if (coarse == Coarse::quasistatic) {
    across = Coarse::elastic_inertial;
    d = &dq;
  } else if (coarse == Coarse::inertial) {
    across = Coarse::elastic_inertial;
    d = &di;
  } else {
    across = dq.z < di.z ? Coarse::quasistatic : Coarse::inertial;
    d = dq.z < di.z ? &dq : &di;
  }
  const Split split = split_inertial(centres, t, ev);
  std::string words = "slope " + fmt("%.3f", s) + " +- " + fmt("%.3f", se);
  if (coarse == Coarse::quasistatic)
    words += " > " + fmt("%g", t.quasistatic_slope) + " (quasistatic)";
  else if (coarse == Coarse::inertial)
    words += " <= " + fmt("%g", t.inertial_slope) + " (inertial)";
  else
    words += " in (" + fmt("%g", t.inertial_slope) + ", " + fmt("%g", t.quasistatic_slope) +
             "] (elastic-inertial)";
  conclude(c, coarse, across, d->z, d->confidence(), split, t, words);
  return c;
}

Classification classify_stress(const Neighbourhood& n, const Thresholds& t) {
  Classification c;
  const AlongKstar along = start_classification(c, n, "classify_stress");
  const std::vector<const RunSummary*>& centres = along.centres;
  const auto& roles = along.roles;
  Evidence& ev = c.evidence;
  const Fit fnu = fit_along(roles, extract_nu, t, ev, "d nu/d ln k*");
  if (!fnu.ok) return fail(c, fnu.why_not);
  ev.method = fnu.method;
  ev.nu_sensitivity = fnu.slope.value;
  ev.nu_sensitivity_se = fnu.slope.se;
  ev.nu_sensitivity_dof = fnu.slope.dof;
  const Fit fr = fit_along(roles, extract_ratio, t, ev, "d(tau_xy/tau_yy)/d ln k*");
  if (fr.ok) {
    ev.stress_ratio_sensitivity = fr.slope.value;
    ev.stress_ratio_sensitivity_se = fr.slope.se;
    ev.stress_ratio_sensitivity_dof = fr.slope.dof;
  } else {
    ev.notes.push_back("stress ratio not used: " + fr.why_not);
  }

  // 1. flat (quasistatic) or rate dependent: the larger excess over a threshold, in s.e.
  auto excess = [](const Slope& s, double thr) { return (std::abs(s.value) - thr) / s.se; };
  double zr = excess(fnu.slope, t.nu_sensitivity), dof_r = fnu.slope.dof;
  std::string words =
      "d nu/d ln k* " + fmt("%.4f", fnu.slope.value) + " +- " + fmt("%.4f", fnu.slope.se);
  if (fr.ok) {
    const double z2 = excess(fr.slope, t.stress_ratio_sensitivity);
    if (z2 > zr) {
      zr = z2;
      dof_r = fr.slope.dof;
    }
    words += ", d(tau_xy/tau_yy)/d ln k* " + fmt("%.4f", fr.slope.value) + " +- " +
             fmt("%.4f", fr.slope.se);
  }
  words += zr > 0 ? " (rate dependent)" : " (flat: quasistatic)";

  // 2. rate dependent: elastic-inertial or inertial, by the implied slope or by I
  Coarse rate = Coarse::elastic_inertial;
  Decision d_rate;
  d_rate.z = kInf;
  std::string rate_words;
  const Role troles[3] = {role_of("tstar_lower", n.tstar_lower, n.more.tstar_lower),
                          role_of("center", n.center, n.more.center),
                          role_of("tstar_upper", n.tstar_upper, n.more.tstar_upper)};
  bool have_slope = false;
  if (!troles[0].runs.empty() || !troles[2].runs.empty()) {
    const Fit ft = fit_along(troles, extract_nu_tstar, t, ev, "d nu/d ln t*");
    if (ft.ok) {
      ev.method_tstar = ft.method;
      ev.nu_tstar_sensitivity = ft.slope.value;
      ev.nu_tstar_sensitivity_se = ft.slope.se;
      ev.nu_tstar_sensitivity_dof = ft.slope.dof;
      const double a = fnu.slope.value, b = ft.slope.value;
      if (b > 2 * ft.slope.se) {
        const double s = -a / b;
        const double va = fnu.slope.se / b, vb = a * ft.slope.se / (b * b);
        const double se = std::hypot(va, vb);
        const double dof = welch_dof({{va * va, fnu.slope.dof}, {vb * vb, ft.slope.dof}});
        ev.has_slope = true;
        ev.slope = s;
        ev.slope_se = se;
        ev.slope_dof = dof;
        const Decision di = decide(s, se, t.inertial_slope, dof);
        rate = di.upper ? Coarse::elastic_inertial : Coarse::inertial;
        d_rate = di;
        rate_words = "implied slope " + fmt("%.3f", s) + " +- " + fmt("%.3f", se) +
                     (di.upper ? " > " : " <= ") + fmt("%g", t.inertial_slope);
        have_slope = true;
      } else {
        ev.notes.push_back("d nu/d ln t* not resolved (" + fmt("%.4f", b) + " +- " +
                           fmt("%.4f", ft.slope.se) + "): inertial number used instead");
      }
    } else {
      ev.notes.push_back("t* neighbours not used: " + ft.why_not);
    }
  }
  const Split split = split_inertial(centres, t, ev);
  if (!have_slope) {
    // Softness decides, not I: with rigid particles every flowing state has Bagnold scaling
    // (nu and mu depend on I alone), however small I and however flat nu looks along k*.
    LogMean soft;
    soft.value = c.tstar;
    soft.n = 1;
    const Decision d = decide_ratio(soft, t.rigid_tstar, t.relative_band);
    const std::string soft_words = "t* " + fmt("%.3g", c.tstar) + (d.upper ? " > " : " <= ") +
                                   fmt("%g", t.rigid_tstar) +
                                   (d.upper ? " (soft)" : " (rigid limit: inertial)");
    ev.notes.push_back("no resolved t* slope: softness t* against the rigid limit " +
                       fmt("%g", t.rigid_tstar) + " decides elastic from inertial");
    if (!d.upper) {
      // rigid: inertial whatever the k* sensitivity says; near the threshold, uncertain against
      // what the k* sensitivity alone would say
      const Coarse alt = zr > 0 ? Coarse::elastic_inertial : Coarse::quasistatic;
      conclude(c, Coarse::inertial, alt, d.z, confidence_from_z(d.z, d.dof), split, t,
               words + "; " + soft_words);
      return c;
    }
    if (zr > 0 && split.side == Regime::inertial_noncollisional) {
      // soft, rate dependent, enduring contacts: elastic-inertial or inertial non-collisional
      // cannot be told apart without t* neighbours
      c.regime = Regime::uncertain;
      c.candidates = {Regime::elastic_inertial, Regime::inertial_noncollisional};
      c.best = c.candidates[0];
      c.confidence = reported_confidence(std::min(confidence_from_z(zr, dof_r), 0.5));
      c.reason = words + "; " + soft_words + "; " + split.words +
                 ": elastic-inertial or inertial, add t* rows to separate them";
      return c;
    }
    // soft and binary collisions: inertial collisional (stress from impulses, not from springs)
    rate = Coarse::inertial;
    d_rate.z = d.z;
    rate_words = soft_words + " but binary collisions";
  }

  if (zr < t.uncertain_se && zr > -t.uncertain_se) {
    // flat or not is inside the band: the rate-dependent candidate is the one step 2 found
    const Coarse side = zr > 0 ? rate : Coarse::quasistatic;
    const Coarse across = zr > 0 ? Coarse::quasistatic : rate;
    conclude(c, side, across, std::abs(zr), confidence_from_z(std::abs(zr), dof_r), split, t,
             words + "; " + rate_words);
    return c;
  }
  if (zr <= 0) {
    conclude(c, Coarse::quasistatic, Coarse::elastic_inertial, -zr, confidence_from_z(-zr, dof_r),
             split, t, words);
    return c;
  }
  // rate dependent for sure; step 2 decides with its own distance
  const Coarse across = rate == Coarse::inertial ? Coarse::elastic_inertial : Coarse::inertial;
  conclude(c, rate, across, std::min(zr, d_rate.z),
           std::min(confidence_from_z(zr, dof_r), d_rate.confidence()), split, t,
           words + "; " + rate_words);
  return c;
}

Classification classify(const Neighbourhood& n, const Thresholds& t) {
  if (!n.center) throw std::invalid_argument("classify: no centre run");
  return n.center->params.mode == engine::Mode::stress ? classify_stress(n, t)
                                                       : classify_volume(n, t);
}

}  // namespace regimemap::regime
