#include "calibrate/yield_locus.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <cstring>
#include <regex>
#include <sstream>

namespace regimemap::calibrate {

namespace {

constexpr double kDeg = 180.0 / M_PI;

// The quantities of a linear locus tau = c + t sigma and a preshear point
struct Derived {
  double sigma_c, sigma_1, phi_e;
};

Derived derive(double c, double t, double sigma_p, double tau_p) {
  const double phi = std::atan(t), s = std::sin(phi);
  Derived d;
  // the circle through the origin tangent to the locus: sigma_c = 2 c cos(phi) / (1 - sin(phi))
  d.sigma_c = 2.0 * c * std::cos(phi) / (1.0 - s);
  // the circle (centre m, radius R) tangent to the locus, R = (m + c / t) sin(phi), through the
  // preshear point: (sigma_p - m)^2 + tau_p^2 = R^2. Two circles pass; the locus ends at the
  // preshear point, so the one that touches it at sigma_t = m - R sin(phi) <= sigma_p (the
  // other touches beyond the end)
  const double a0 = c / t;  // the locus meets tau = 0 at -a0
  // (1 - s^2) m^2 - 2 (sigma_p + s^2 a0) m + sigma_p^2 + tau_p^2 - s^2 a0^2 = 0
  const double A = 1.0 - s * s, B = -2.0 * (sigma_p + s * s * a0),
               C = sigma_p * sigma_p + tau_p * tau_p - s * s * a0 * a0;
  const double disc = B * B - 4 * A * C;
  if (!(disc >= 0))
    throw std::invalid_argument(
        "the preshear point lies above the yield locus: no Mohr circle through it is tangent "
        "to the locus");
  double m = (-B + std::sqrt(disc)) / (2 * A);
  if (m - (m + a0) * s * s > sigma_p * (1 + 1e-12)) m = (-B - std::sqrt(disc)) / (2 * A);
  const double R = (m + a0) * s;
  d.sigma_1 = m + R;
  d.phi_e = std::asin(std::min(1.0, R / m));
  return d;
}

}  // namespace

YieldLocus evaluate_yield_locus(const YieldLocusPoints& p) {
  const std::size_t n = p.sigma_s.size();
  if (n < 2 || p.tau_y.size() != n)
    throw std::invalid_argument("a yield locus needs at least 2 points of shear to failure");
  if (!(p.sigma_p > 0 && p.tau_p > 0))
    throw std::invalid_argument("the preshear point needs sigma_p > 0 and tau_p > 0");
  for (double s : p.sigma_s)
    if (!(s >= 0 && s < p.sigma_p))
      throw std::invalid_argument("shear-to-failure normal stresses must lie in [0, sigma_p)");
  const bool weighted = !p.tau_y_se.empty();
  if (weighted) {
    if (p.tau_y_se.size() != n)
      throw std::invalid_argument("per-point errors: one per point of shear to failure");
    for (double e : p.tau_y_se)
      if (!(e > 0 && std::isfinite(e))) throw std::invalid_argument("per-point errors must be > 0");
  }
  // least squares tau = c + t sigma; its covariance from the residuals (n - 2 dof), or none;
  // with per-point errors, weighted by 1/se^2, the covariance (X' W X)^-1 times the reduced
  // chi^2 where that exceeds 1
  Eigen::MatrixXd X(n, 2);
  Eigen::VectorXd y(n), w = Eigen::VectorXd::Ones(n);
  for (std::size_t i = 0; i < n; ++i) X(i, 0) = 1, X(i, 1) = p.sigma_s[i], y[i] = p.tau_y[i];
  if (weighted)
    for (std::size_t i = 0; i < n; ++i) w[i] = 1.0 / (p.tau_y_se[i] * p.tau_y_se[i]);
  const Eigen::VectorXd sw = w.cwiseSqrt();
  const Eigen::Vector2d b = (sw.asDiagonal() * X).colPivHouseholderQr().solve(sw.cwiseProduct(y));
  const Eigen::VectorXd res = y - X * b;
  if (!(b[1] > 0)) throw std::invalid_argument("the yield locus does not rise with sigma_S");
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  const Eigen::Matrix2d xtwx = X.transpose() * w.asDiagonal() * X;
  if (weighted) {
    const double chi2 = res.cwiseProduct(res).dot(w);
    cov = xtwx.inverse() * (n > 2 ? std::max(1.0, chi2 / (n - 2.0)) : 1.0);
  } else if (n > 2) {
    cov = xtwx.inverse() * (res.squaredNorm() / (n - 2.0));
  }
  if (!(b[0] >= 0) && !(weighted && b[0] >= -3.0 * std::sqrt(cov(0, 0))))
    throw std::invalid_argument("the yield locus gives a negative cohesion");
  YieldLocus out;
  out.residual_rms_pa = std::sqrt(res.squaredNorm() / n);
  out.tau_c = b[0];
  out.tau_c_se = std::sqrt(cov(0, 0));
  out.phi_lin_deg = std::atan(b[1]) * kDeg;
  out.phi_lin_se_deg = std::sqrt(cov(1, 1)) / (1 + b[1] * b[1]) * kDeg;
  const Derived d = derive(b[0], b[1], p.sigma_p, p.tau_p);
  out.sigma_c = d.sigma_c;
  out.sigma_1 = d.sigma_1;
  out.phi_e_deg = d.phi_e * kDeg;
  out.ffc = d.sigma_c > 0 ? d.sigma_1 / d.sigma_c : INFINITY;
  // delta method through the fit's covariance and, where given, tau_p's variance (independent
  // of the points: another stage of the test)
  const double tp_var = p.tau_p_se ? *p.tau_p_se * *p.tau_p_se : 0.0;
  auto grad = [&](auto f) {
    const double hc = 1e-6 * std::max(1.0, std::abs(b[0])), ht = 1e-6 * std::max(1e-3, b[1]);
    Eigen::Vector2d g((f(derive(b[0] + hc, b[1], p.sigma_p, p.tau_p)) -
                       f(derive(b[0] - hc, b[1], p.sigma_p, p.tau_p))) /
                          (2 * hc),
                      (f(derive(b[0], b[1] + ht, p.sigma_p, p.tau_p)) -
                       f(derive(b[0], b[1] - ht, p.sigma_p, p.tau_p))) /
                          (2 * ht));
    double var = g.dot(cov * g);
    if (tp_var > 0) {
      const double hp = 1e-6 * p.tau_p;
      const double gp = (f(derive(b[0], b[1], p.sigma_p, p.tau_p + hp)) -
                         f(derive(b[0], b[1], p.sigma_p, p.tau_p - hp))) /
                        (2 * hp);
      var += gp * gp * tp_var;
    }
    return std::sqrt(std::max(0.0, var));
  };
  out.sigma_c_se = grad([](const Derived& x) { return x.sigma_c; });
  out.sigma_1_se = grad([](const Derived& x) { return x.sigma_1; });
  out.phi_e_se_deg = grad([](const Derived& x) { return x.phi_e; }) * kDeg;
  out.ffc_se = d.sigma_c > 0 ? grad([](const Derived& x) { return x.sigma_1 / x.sigma_c; }) : NAN;
  return out;
}

std::vector<YieldLocusPoints> read_tester_export(const std::string& text) {
  // "<label> <symbol>: <number> <unit>"; the label decides, the symbol is decoration
  static const std::regex line_re(
      R"(^\s*([A-Za-z][A-Za-z -]*[A-Za-z])\s*[^:]*:\s*(\S+)\s*(\S*)\s*$)");
  std::vector<YieldLocusPoints> levels;
  std::istringstream in(text);
  std::string raw;
  int ln = 0;
  bool pending_sigma_s = false;
  int pending_line = 0;
  auto number = [&](const std::string& v) {
    std::size_t used = 0;
    double x = NAN;
    try {
      x = std::stod(v, &used);
    } catch (const std::exception&) {
    }
    if (used != v.size() || !std::isfinite(x)) throw ExportError(ln, "not a number: '" + v + "'");
    return x;
  };
  auto pascal = [&](double x, const std::string& u) {
    if (u == "Pa") return x;
    if (u == "hPa") return 100 * x;
    if (u == "kPa") return 1e3 * x;
    if (u == "MPa") return 1e6 * x;
    throw ExportError(ln, "a stress needs the unit Pa, hPa, kPa or MPa, got '" + u + "'");
  };
  auto current = [&](const std::string& what) -> YieldLocusPoints& {
    if (levels.empty()) throw ExportError(ln, what + " before any 'Preshear normal stress'");
    return levels.back();
  };
  while (std::getline(in, raw)) {
    ++ln;
    if (!raw.empty() && raw.back() == '\r') raw.pop_back();
    std::smatch m;
    if (!std::regex_match(raw, m, line_re)) continue;
    std::string label = m[1];
    for (char& c : label) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    // a symbol written in ASCII ("sigma_p", "tau_y", "rho_b") ends the label as a word
    for (const char* sym : {" sigma", " tau", " rho"})
      if (label.size() > std::strlen(sym) &&
          label.compare(label.size() - std::strlen(sym), std::string::npos, sym) == 0)
        label.erase(label.size() - std::strlen(sym));
    const std::string value = m[2], unit = m[3];
    if (label == "preshear normal stress") {
      if (pending_sigma_s)
        throw ExportError(pending_line,
                          "a shear-to-failure normal stress without its yield "
                          "shear stress");
      if (!levels.empty() && levels.back().sigma_s.size() < 2)
        throw ExportError(levels.back().line,
                          "a preshear level with fewer than 2 points of "
                          "shear to failure");
      YieldLocusPoints p;
      p.line = ln;
      p.sigma_p = pascal(number(value), unit);
      if (!(p.sigma_p > 0)) throw ExportError(ln, "the preshear normal stress must be > 0");
      levels.push_back(p);
    } else if (label == "preshear stress" || label == "preshear shear stress") {
      YieldLocusPoints& p = current("a preshear stress");
      p.tau_p = pascal(number(value), unit);
      if (!(p.tau_p > 0)) throw ExportError(ln, "the preshear stress must be > 0");
    } else if (label == "shear-to-failure normal stress" ||
               label == "shear to failure normal stress") {
      YieldLocusPoints& p = current("a shear-to-failure normal stress");
      if (pending_sigma_s)
        throw ExportError(pending_line,
                          "a shear-to-failure normal stress without its yield "
                          "shear stress");
      const double s = pascal(number(value), unit);
      if (!(s >= 0 && s < p.sigma_p))
        throw ExportError(ln, "the shear-to-failure normal stress must lie in [0, σ_p = " +
                                  std::to_string(p.sigma_p) + " Pa)");
      p.sigma_s.push_back(s);
      pending_sigma_s = true;
      pending_line = ln;
    } else if (label == "yield shear stress") {
      YieldLocusPoints& p = current("a yield shear stress");
      if (!pending_sigma_s)
        throw ExportError(ln, "a yield shear stress without its shear-to-failure normal stress");
      const double t = pascal(number(value), unit);
      if (!(t > 0)) throw ExportError(ln, "the yield shear stress must be > 0");
      p.tau_y.push_back(t);
      pending_sigma_s = false;
    } else if (label == "cohesion") {
      current("a cohesion").tau_c_reported = pascal(number(value), unit);
    } else if (label == "bulk solid density" || label == "bulk density") {
      const double x = number(value);
      double rho = NAN;
      if (unit == "g/cm³" || unit == "g/cm3" || unit == "g/ml" || unit == "g/mL")
        rho = 1e3 * x;
      else if (unit == "kg/m³" || unit == "kg/m3")
        rho = x;
      else
        throw ExportError(ln, "a density needs the unit g/cm³ or kg/m³, got '" + unit + "'");
      if (!(rho > 0)) throw ExportError(ln, "the bulk density must be > 0");
      current("a bulk density").bulk_density = rho;
    }
  }
  if (pending_sigma_s)
    throw ExportError(pending_line,
                      "a shear-to-failure normal stress without its yield shear "
                      "stress");
  if (levels.empty())
    throw ExportError(ln, "no 'Preshear normal stress' line: not a yield-locus report");
  for (const YieldLocusPoints& p : levels) {
    if (p.sigma_s.size() < 2)
      throw ExportError(p.line, "a preshear level with fewer than 2 points of shear to failure");
    if (!(p.tau_p > 0)) throw ExportError(p.line, "a preshear level without its preshear stress");
  }
  return levels;
}

nlohmann::json yield_locus_json(const YieldLocusPoints& p, const YieldLocus& y,
                                const std::string& stress_unit) {
  // a stress key carries _pa only where the stresses are in Pa (a simulation's own units: none)
  const std::string pa = stress_unit == "Pa" ? "_pa" : "";
  const char* su = stress_unit.c_str();
  auto v = [](double x, double se, const char* unit) {
    nlohmann::json j = {{"value", x}, {"unit", unit}};
    j["se"] = std::isfinite(se) ? nlohmann::json(se) : nlohmann::json(nullptr);
    return j;
  };
  nlohmann::json j = {
      {"line", p.line},
      {"sigma_p" + pa, p.sigma_p},
      {"tau_p" + pa, p.tau_p},
      {"points", p.sigma_s.size()},
      {"tau_c", v(y.tau_c, y.tau_c_se, su)},
      {"phi_lin", v(y.phi_lin_deg, y.phi_lin_se_deg, "deg")},
      {"sigma_c", v(y.sigma_c, y.sigma_c_se, su)},
      {"sigma_1", v(y.sigma_1, y.sigma_1_se, su)},
      {"phi_e", v(y.phi_e_deg, y.phi_e_se_deg, "deg")},
      {"ffc", v(y.ffc, y.ffc_se, "1")},
      {"fit_residual_rms" + pa, y.residual_rms_pa},
      {"se_note",
       !p.tau_y_se.empty()
           ? "from the points' own errors (weighted fit, covariance scaled by the reduced chi^2 "
             "where above 1)" +
                 std::string(p.tau_p_se ? " and the preshear's error" : "")
       : p.sigma_s.size() > 2 ? "from the linear fit's residuals (n - 2 dof), the "
                                "preshear point taken as exact"
                              : "none: two points leave the fit no degree of freedom"}};
  if (p.bulk_density) j["bulk_density_kg_m3"] = *p.bulk_density;
  if (p.tau_c_reported) j["tau_c_reported_pa"] = *p.tau_c_reported;
  return j;
}

nlohmann::json yield_loci_json(const std::vector<YieldLocusPoints>& levels) {
  nlohmann::json out = nlohmann::json::array();
  for (const YieldLocusPoints& p : levels) {
    try {
      out.push_back(yield_locus_json(p, evaluate_yield_locus(p)));
    } catch (const std::invalid_argument& e) {
      throw ExportError(p.line, e.what());
    }
  }
  return out;
}

Dataset preshear_rows(const std::vector<YieldLocusPoints>& levels, const engine::Material& m,
                      double shear_rate, double rel_uncertainty) {
  if (!(shear_rate > 0)) throw std::invalid_argument("shear-rate must be > 0 [1/s]");
  if (!(rel_uncertainty > 0 && rel_uncertainty < 1))
    throw std::invalid_argument("rel-uncertainty must be in (0, 1): the tester's repeatability");
  engine::validate(m);
  Dataset d;
  d.material = m;
  d.geometry["source"] = "a powder shear tester's export: the preshear points of " +
                         std::to_string(levels.size()) + " levels";
  for (const YieldLocusPoints& p : levels) {
    MeasuredRow r;
    r.line = p.line;
    r.mode = engine::Mode::stress;
    r.tau0_pa = p.sigma_p;
    r.shear_rate = shear_rate;
    r.tau_yy = p.sigma_p;  // the control's
    r.tau_yy_u = rel_uncertainty * p.sigma_p;
    r.tau_xy = p.tau_p;
    r.tau_xy_u = rel_uncertainty * p.tau_p;
    if (p.bulk_density) {
      r.nu_measured = *p.bulk_density / m.density_kg_m3;
      if (!(r.nu_measured > 0 && r.nu_measured < 0.74))
        throw std::invalid_argument("line " + std::to_string(p.line) + ": bulk density " +
                                    std::to_string(*p.bulk_density) +
                                    " kg/m^3 over the particle "
                                    "density gives a solid fraction outside (0, 0.74)");
      r.nu_u = rel_uncertainty * r.nu_measured;
    }
    d.rows.push_back(r);
  }
  if (d.rows.empty()) throw std::invalid_argument("the export has no preshear levels");
  return d;
}

Dataset tester_rows(const std::vector<YieldLocusPoints>& levels, const engine::Material& m,
                    double shear_rate, double rel_uncertainty) {
  const Dataset pre = preshear_rows(levels, m, shear_rate, rel_uncertainty);
  Dataset d = pre;
  d.rows.clear();
  std::size_t points = 0;
  for (std::size_t k = 0; k < levels.size(); ++k) {
    const YieldLocusPoints& p = levels[k];
    d.rows.push_back(pre.rows[k]);
    for (std::size_t j = 0; j < p.sigma_s.size(); ++j) {
      if (!(p.sigma_s[j] > 0))
        throw std::invalid_argument(
            "line " + std::to_string(p.line) +
            ": a point of shear to failure at sigma_S = 0 (unconfined) cannot be simulated "
            "under controlled stress");
      MeasuredRow r;
      r.line = p.line;  // the export names a point by its level
      r.mode = engine::Mode::stress;
      r.tau0_pa = p.sigma_p;
      r.sigma_s_pa = p.sigma_s[j];
      r.shear_rate = shear_rate;
      r.tau_xy = p.tau_y[j];
      r.tau_xy_u = rel_uncertainty * p.tau_y[j];
      d.rows.push_back(r);
      ++points;
    }
  }
  d.geometry["source"] = "a powder shear tester's export: " + std::to_string(levels.size()) +
                         " preshear levels and " + std::to_string(points) +
                         " points of shear to failure";
  return d;
}

std::string tester_export_text(const Dataset& d) {
  std::ostringstream o;
  o.precision(17);  // the reader's values are the data set's, to the last digit
  o << "Yield locus function\n";
  o << "Material: " << d.material.name << "\n";
  std::size_t levels = 0;
  for (std::size_t i = 0; i < d.rows.size(); ++i) {
    const MeasuredRow& p = d.rows[i];
    if (p.mode != engine::Mode::stress || p.sigma_s_pa > 0) continue;
    std::vector<std::size_t> pts;
    for (std::size_t j = 0; j < d.rows.size(); ++j)
      if (d.rows[j].sigma_s_pa > 0 && preshear_row_of(d, j) == i) pts.push_back(j);
    if (pts.size() < 2) continue;
    ++levels;
    o << "\nYield locus " << levels << "\n";
    o << "Preshear normal stress σ_p: " << p.tau0_pa << " Pa\n";
    o << "Preshear stress τ_p: " << p.tau_xy << " Pa\n";
    if (p.nu_measured > 0)
      o << "Bulk solid density ρ_b: " << p.nu_measured * d.material.density_kg_m3 << " kg/m³\n";
    for (std::size_t j : pts) {
      o << "Shear-to-failure normal stress σ_S: " << d.rows[j].sigma_s_pa << " Pa\n";
      o << "Yield shear stress τ_y: " << d.rows[j].tau_xy << " Pa\n";
    }
  }
  if (levels == 0)
    throw std::invalid_argument("no preshear level with at least 2 points of shear to failure");
  return o.str();
}

}  // namespace regimemap::calibrate
