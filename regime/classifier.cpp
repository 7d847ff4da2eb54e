#include "regime/classifier.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

#include "schema/canonical.hpp"

namespace regimemap::regime {

using engine::RunSummary;

namespace {

std::string fmt(const char* f, double a) {
  char b[64];
  std::snprintf(b, sizeof b, f, a);
  return b;
}

// One measured value of a run on the fit's axes.
struct Measured {
  double x = 0, y = 0, sigma = 0;
};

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

struct Role {
  const char* name;
  const RunSummary* run;
};

// The fit through the usable runs of `roles` (the centre is roles[1]).
struct Fit {
  bool ok = false;
  std::string method = "none";
  Slope slope;
  std::string why_not;  // when !ok
};

void record_use(Evidence& ev, const char* role, const RunSummary& s, const std::string& reason) {
  for (RunUse& u : ev.runs)
    if (u.role == role) {
      u.used = u.used || reason.empty();
      if (u.used) u.reason.clear();
      return;
    }
  RunUse u;
  u.role = role;
  u.kstar = s.params.kstar;
  u.tstar = s.params.mode == engine::Mode::stress ? s.params.tstar : 0.0;
  u.key = schema::run_key(s.params, s.engine_version);
  u.status = s.status;
  u.reason = reason;
  u.used = reason.empty();
  ev.runs.push_back(u);
}

Fit fit_along(const Role (&roles)[3], Extract extract, const Thresholds& t, Evidence& ev,
              const char* what) {
  Fit f;
  std::vector<double> x, y, sg;
  bool have[3] = {false, false, false};
  std::string why[3];
  for (int i = 0; i < 3; ++i) {
    if (!roles[i].run) {
      why[i] = "no neighbour";
      continue;
    }
    Measured m;
    why[i] = extract(*roles[i].run, t, m);
    record_use(ev, roles[i].name, *roles[i].run, why[i]);
    if (!why[i].empty()) continue;
    have[i] = true;
    x.push_back(m.x);
    y.push_back(m.y);
    sg.push_back(m.sigma);
  }
  if (!have[1]) {
    f.why_not = "centre run unusable: " + why[1];
    return f;
  }
  for (int i : {0, 2})
    if (roles[i].run && !have[i])
      ev.notes.push_back(std::string(what) + ": " + roles[i].name + " run (k* " +
                         fmt("%g", roles[i].run->params.kstar) + ") not used: " + why[i]);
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
};

Decision decide(double value, double se, double threshold) {
  Decision d;
  d.upper = value > threshold;
  d.z = se > 0 ? std::abs(value - threshold) / se : std::numeric_limits<double>::infinity();
  return d;
}

// Relative-band decision for quantities without s.e. (t_c/T_bc, I).
Decision decide_ratio(double value, double threshold, double band) {
  Decision d;
  d.upper = value > threshold;
  d.z = std::abs(std::log(value / threshold)) / std::log1p(band);
  return d;
}

struct Split {
  Regime side = Regime::inertial_collisional, other = Regime::inertial_noncollisional;
  double z = 0;
  std::string words;
};

Split split_inertial(const RunSummary& c, const Thresholds& t, Evidence& ev) {
  Split s;
  const double r = c.contact_time_ratio, thr = t.collisional_contact_time_ratio;
  if (!(r > 0) || !std::isfinite(r)) {
    ev.notes.push_back("no contact ended in the averaging window: t_c/T_bc unknown");
    s.words = "t_c/T_bc unknown";
    return s;
  }
  const Decision d = decide_ratio(r, thr, t.relative_band);
  if (d.upper) std::swap(s.side, s.other);
  s.z = d.z;
  s.words = "t_c/T_bc " + fmt("%.3g", r) + (d.upper ? " > " : " <= ") + fmt("%g", thr) +
            (d.upper ? " (non-collisional)" : " (collisional)");
  return s;
}

void fill_centre(Classification& c, const RunSummary& s) {
  c.mode = s.params.mode;
  c.nu = s.params.mode == engine::Mode::volume ? s.params.nu : s.nu;
  c.tstar = s.params.mode == engine::Mode::stress ? s.params.tstar : 0.0;
  c.kstar = s.params.kstar;
  Evidence& e = c.evidence;
  e.contact_time_ratio = s.contact_time_ratio;
  e.coordination = s.coordination;
  e.inertial_number = s.inertial_number;
  e.stress_elastic_scaled_yy = s.stress_elastic_scaled_yy;
  e.stress_elastic_scaled_xy = s.stress_elastic_scaled_xy;
  e.stress_inertial_scaled_yy = s.stress_inertial_scaled_yy;
  e.stress_inertial_scaled_xy = s.stress_inertial_scaled_xy;
  e.nu = s.nu;
  e.stress_ratio = s.stress_ratio;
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
void conclude(Classification& c, Coarse coarse, Coarse across, double z, const Split& split,
              const Thresholds& t, std::string words) {
  const double conf = confidence_from_z(z);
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
  const double conf_split = confidence_from_z(split.z);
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

}  // namespace

double confidence_from_z(double z) {
  if (!(z >= 0)) return 0.0;
  if (std::isinf(z)) return 1.0;
  return std::erf(z / std::sqrt(2.0));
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

Classification classify_volume(const Neighbourhood& n, const Thresholds& t) {
  if (!n.center) throw std::invalid_argument("classify_volume: no centre run");
  const RunSummary& ctr = *n.center;
  Classification c;
  fill_centre(c, ctr);
  Evidence& ev = c.evidence;
  const Role roles[3] = {{"lower", n.lower}, {"center", n.center}, {"upper", n.upper}};
  const Fit f = fit_along(roles, extract_elastic, t, ev, "slope");
  if (!f.ok) return fail(c, f.why_not);
  ev.method = f.method;
  ev.has_slope = true;
  ev.slope = f.slope.value;
  ev.slope_se = f.slope.se;
  const double s = f.slope.value, se = f.slope.se;
  const Decision dq = decide(s, se, t.quasistatic_slope);
  const Decision di = decide(s, se, t.inertial_slope);
  const Coarse coarse = dq.upper   ? Coarse::quasistatic
                        : di.upper ? Coarse::elastic_inertial
                                   : Coarse::inertial;
  Coarse across;
  double z;
  if (coarse == Coarse::quasistatic) {
    across = Coarse::elastic_inertial;
    z = dq.z;
  } else if (coarse == Coarse::inertial) {
    across = Coarse::elastic_inertial;
    z = di.z;
  } else {
    across = dq.z < di.z ? Coarse::quasistatic : Coarse::inertial;
    z = std::min(dq.z, di.z);
  }
  const Split split = split_inertial(ctr, t, ev);
  std::string words = "slope " + fmt("%.3f", s) + " +- " + fmt("%.3f", se);
  if (coarse == Coarse::quasistatic)
    words += " > " + fmt("%g", t.quasistatic_slope) + " (quasistatic)";
  else if (coarse == Coarse::inertial)
    words += " <= " + fmt("%g", t.inertial_slope) + " (inertial)";
  else
    words += " in (" + fmt("%g", t.inertial_slope) + ", " + fmt("%g", t.quasistatic_slope) +
             "] (elastic-inertial)";
  conclude(c, coarse, across, z, split, t, words);
  return c;
}

Classification classify_stress(const Neighbourhood& n, const Thresholds& t) {
  if (!n.center) throw std::invalid_argument("classify_stress: no centre run");
  const RunSummary& ctr = *n.center;
  Classification c;
  fill_centre(c, ctr);
  Evidence& ev = c.evidence;
  const Role roles[3] = {{"lower", n.lower}, {"center", n.center}, {"upper", n.upper}};
  const Fit fnu = fit_along(roles, extract_nu, t, ev, "d nu/d ln k*");
  if (!fnu.ok) return fail(c, fnu.why_not);
  ev.method = fnu.method;
  ev.nu_sensitivity = fnu.slope.value;
  ev.nu_sensitivity_se = fnu.slope.se;
  const Fit fr = fit_along(roles, extract_ratio, t, ev, "d(tau_xy/tau_yy)/d ln k*");
  if (fr.ok) {
    ev.stress_ratio_sensitivity = fr.slope.value;
    ev.stress_ratio_sensitivity_se = fr.slope.se;
  } else {
    ev.notes.push_back("stress ratio not used: " + fr.why_not);
  }

  // 1. flat (quasistatic) or rate dependent: the larger excess over a threshold, in s.e.
  auto excess = [](const Slope& s, double thr) { return (std::abs(s.value) - thr) / s.se; };
  double zr = excess(fnu.slope, t.nu_sensitivity);
  std::string words =
      "d nu/d ln k* " + fmt("%.4f", fnu.slope.value) + " +- " + fmt("%.4f", fnu.slope.se);
  if (fr.ok) {
    zr = std::max(zr, excess(fr.slope, t.stress_ratio_sensitivity));
    words += ", d(tau_xy/tau_yy)/d ln k* " + fmt("%.4f", fr.slope.value) + " +- " +
             fmt("%.4f", fr.slope.se);
  }
  words += zr > 0 ? " (rate dependent)" : " (flat: quasistatic)";

  // 2. rate dependent: elastic-inertial or inertial, by the implied slope or by I
  Coarse rate = Coarse::elastic_inertial;
  double z_rate = std::numeric_limits<double>::infinity();
  std::string rate_words;
  const Role troles[3] = {
      {"tstar_lower", n.tstar_lower}, {"center", n.center}, {"tstar_upper", n.tstar_upper}};
  bool have_slope = false;
  if (n.tstar_lower || n.tstar_upper) {
    const Fit ft = fit_along(troles, extract_nu_tstar, t, ev, "d nu/d ln t*");
    if (ft.ok) {
      ev.method_tstar = ft.method;
      ev.nu_tstar_sensitivity = ft.slope.value;
      ev.nu_tstar_sensitivity_se = ft.slope.se;
      const double a = fnu.slope.value, b = ft.slope.value;
      if (b > 2 * ft.slope.se) {
        const double s = -a / b;
        const double se = std::hypot(fnu.slope.se / b, a * ft.slope.se / (b * b));
        ev.has_slope = true;
        ev.slope = s;
        ev.slope_se = se;
        const Decision di = decide(s, se, t.inertial_slope);
        rate = di.upper ? Coarse::elastic_inertial : Coarse::inertial;
        z_rate = di.z;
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
  if (!have_slope) {
    double inum = ctr.inertial_number;
    if (!(inum > 0) || !std::isfinite(inum))
      inum =
          ctr.stress_inertial_scaled_yy > 0 ? 1.0 / std::sqrt(ctr.stress_inertial_scaled_yy) : 0.0;
    if (inum > 0) {
      const Decision d = decide_ratio(inum, t.inertial_number, t.relative_band);
      rate = d.upper ? Coarse::inertial : Coarse::elastic_inertial;
      z_rate = d.z;
      rate_words =
          "I " + fmt("%.3g", inum) + (d.upper ? " > " : " <= ") + fmt("%g", t.inertial_number);
    } else {
      z_rate = 0;
      rate_words = "inertial number unknown";
    }
  }
  const Split split = split_inertial(ctr, t, ev);

  if (zr < t.uncertain_se && zr > -t.uncertain_se) {
    // flat or not is inside the band: the rate-dependent candidate is the one step 2 found
    const Coarse side = zr > 0 ? rate : Coarse::quasistatic;
    const Coarse across = zr > 0 ? Coarse::quasistatic : rate;
    conclude(c, side, across, std::abs(zr), split, t, words + "; " + rate_words);
    return c;
  }
  if (zr <= 0) {
    conclude(c, Coarse::quasistatic, Coarse::elastic_inertial, -zr, split, t, words);
    return c;
  }
  // rate dependent for sure; step 2 decides with its own distance
  const Coarse across = rate == Coarse::inertial ? Coarse::elastic_inertial : Coarse::inertial;
  conclude(c, rate, across, std::min(zr, z_rate), split, t, words + "; " + rate_words);
  return c;
}

Classification classify(const Neighbourhood& n, const Thresholds& t) {
  if (!n.center) throw std::invalid_argument("classify: no centre run");
  return n.center->params.mode == engine::Mode::stress ? classify_stress(n, t)
                                                       : classify_volume(n, t);
}

}  // namespace regimemap::regime
