// The diagnosis: the residual against each covariate by weighted least squares, and the
// strongest relation in words.
#include <cmath>

#include "calibrate/calibrator.hpp"

namespace regimemap::calibrate::internal {

// Weighted straight-line fit of residual against each covariate; the strongest relation.
json Calibrator::diagnose(const Evaluation& e, const std::vector<std::size_t>& rows,
                          const std::vector<RunSummary>& baseline) const {
  const std::vector<Quantity> q = quantities(rows);
  std::map<std::size_t, std::size_t> pos;
  for (std::size_t k = 0; k < rows.size(); ++k) pos[rows[k]] = k;
  // covariates per row, logged by the baseline runs or given in the data
  auto covariate = [&](std::size_t i, const std::string& c) -> double {
    const MeasuredRow& r = data_.rows[i];
    const RunSummary& s = baseline[pos[i]];
    const double g = r.shear_rate;
    if (c == "ln_contact_force") return std::log(s.contact_force_mean * force_unit_n(s, r));
    if (c == "ln_stress") return std::log(s.stress.yy * stress_unit_pa(s, r));
    if (c == "ln_shear_rate") return std::log(g);
    if (c == "nu") return r.mode == engine::Mode::volume ? r.nu : s.nu;
    if (c == "ln_inertial_number") return std::log(inertial_number(s, r));
    if (c == "ln_contact_time_ratio") return std::log(std::max(s.contact_time_ratio, 1e-3));
    if (c == "load_ratio") return load_ratio(r);
    if (c == "failure_point") return is_failure_point(r) ? 1.0 : 0.0;
    auto it = r.covariates.find(c);
    return it == r.covariates.end() ? NAN : it->second;
  };
  std::vector<std::string> covs = {"ln_contact_force",   "ln_stress",
                                   "ln_shear_rate",      "nu",
                                   "ln_inertial_number", "ln_contact_time_ratio"};
  // points of shear to failure: sigma_S/sigma_p (1 for steady flow) and which rows they are
  if (std::any_of(data_.rows.begin(), data_.rows.end(),
                  [](const MeasuredRow& r) { return is_failure_point(r); }))
    covs.insert(covs.end(), {"load_ratio", "failure_point"});
  for (const MeasuredRow& r : data_.rows)
    for (const auto& [k, _] : r.covariates)
      if (std::find(covs.begin(), covs.end(), k) == covs.end()) covs.push_back(k);
  json out = json::array(), offsets = json::array();
  json best;
  double best_t = 0;
  for (const std::string series : {"tau_yy", "tau_xy", "stress_ratio"}) {
    // residual series: per row; the ratio's residual is r_xy - r_yy
    std::vector<double> y, s, xrow;
    std::vector<std::size_t> rid;
    for (std::size_t i : rows) {
      double ry = NAN, rx = NAN, sy = NAN, sx = NAN;
      for (std::size_t k = 0; k < q.size(); ++k)
        if (q[k].row == i) {
          if (q[k].what == "tau_yy") ry = e.r[k], sy = e.sigma[k];
          if (q[k].what == "tau_xy") rx = e.r[k], sx = e.sigma[k];
        }
      double v = NAN, sv = NAN;
      if (series == "tau_yy") v = ry, sv = sy;
      if (series == "tau_xy") v = rx, sv = sx;
      if (series == "stress_ratio") v = rx - ry, sv = std::hypot(sx, sy);
      if (std::isnan(v)) continue;
      y.push_back(v);
      s.push_back(sv);
      rid.push_back(i);
    }
    if (y.size() < 3) continue;
    {  // the series' weighted mean: an offset no slope shows (mu refit leaves it in the ratio)
      double sw = 0, sy1 = 0, chi = 0;
      for (std::size_t k = 0; k < y.size(); ++k)
        sw += 1 / (s[k] * s[k]), sy1 += y[k] / (s[k] * s[k]);
      const double mean = sy1 / sw;
      for (std::size_t k = 0; k < y.size(); ++k) chi += std::pow((y[k] - mean) / s[k], 2);
      const double se = std::sqrt(std::max(1.0, chi / (y.size() - 1.0)) / sw);
      offsets.push_back({{"residual", series}, {"mean", mean}, {"se", se}, {"t", mean / se}});
    }
    for (const std::string& c : covs) {
      std::vector<double> x;
      bool ok = true;
      for (std::size_t i : rid) {
        x.push_back(covariate(i, c));
        ok = ok && std::isfinite(x.back());
      }
      if (!ok) continue;
      // weighted least squares y = a + b x
      double sw = 0, sx1 = 0, sy1 = 0;
      for (std::size_t k = 0; k < y.size(); ++k) {
        const double w = 1 / (s[k] * s[k]);
        sw += w, sx1 += w * x[k], sy1 += w * y[k];
      }
      const double xm = sx1 / sw, ym = sy1 / sw;
      double sxx = 0, sxy = 0, syy = 0;
      for (std::size_t k = 0; k < y.size(); ++k) {
        const double w = 1 / (s[k] * s[k]);
        sxx += w * (x[k] - xm) * (x[k] - xm);
        sxy += w * (x[k] - xm) * (y[k] - ym);
        syy += w * (y[k] - ym) * (y[k] - ym);
      }
      if (!(sxx > 0) || !(syy > 0)) continue;
      const double b = sxy / sxx, r2 = sxy * sxy / (sxx * syy);
      const double chi = std::max(0.0, syy - b * sxy);
      const double dof = static_cast<double>(y.size()) - 2.0;
      const double se_b = std::sqrt(std::max(1.0, chi / std::max(1.0, dof)) / sxx);
      const double t = b / se_b;
      json rel = {{"residual", series}, {"covariate", c}, {"slope", b},      {"slope_se", se_b},
                  {"r2", r2},           {"t", t},         {"rows", y.size()}};
      out.push_back(rel);
      if (std::abs(t) > best_t) best_t = std::abs(t), best = rel;
    }
  }
  json d = {{"relations", out}, {"offsets", offsets}};
  const bool strong = best_t >= 3.0 && best.value("r2", 0.0) >= 0.5;
  d["pattern"] = strong ? best : json(nullptr);
  d["summary"] = strong ? pattern_text(best)
                        : "no relation between the residual and a covariate "
                          "stands above the noise (|t| < 3 or R^2 < 0.5)";
  return d;
}

std::string Calibrator::pattern_text(const json& rel) {
  const std::string res = rel["residual"], cov = rel["covariate"];
  const double b = rel["slope"];
  std::string s = "ln(sim/measured) of " + res + " " + (b < 0 ? "falls" : "rises") + " with " +
                  cov + " (slope " + fmt(b) + " +- " + fmt(rel["slope_se"].get<double>(), 2) +
                  ", R^2 " + fmt(rel["r2"].get<double>(), 2) + ")";
  if (cov == "ln_contact_force" || cov == "ln_stress") {
    if (b > 0)
      s += ": the model is too stiff or frictional at high load and too weak at low load, as "
           "friction that falls with contact load (or adhesion at low load) would produce";
    else
      s += ": the model is too weak at high load and too strong at low load";
  } else if (cov == "ln_shear_rate" || cov == "ln_inertial_number") {
    s += ": a rate-dependent mismatch (restitution, stiffness or the regime)";
  } else if (cov != "nu") {
    s += ": related to a covariate of the measurement, not to a contact property the "
         "candidates vary";
  }
  return s;
}

}  // namespace regimemap::calibrate::internal
