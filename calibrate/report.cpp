// The readable side of a calibration: report.md with two SVG plots beside report.json.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "calibrate/calibration.hpp"

namespace regimemap::calibrate {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

std::string g(double v, int p = 3) {
  if (!std::isfinite(v)) return "–";
  char b[64];
  std::snprintf(b, sizeof b, "%.*g", p, v);
  return b;
}
std::string g(const json& v, int p = 3) {
  return v.is_number() ? g(v.get<double>(), p) : "–";
}

// Text for SVG: the labels carry names from the data file (covariates, the material), and the
// file is served from the API's origin, where markup in it would run as the page's script.
std::string xml_escape(const std::string& t) {
  std::string o;
  for (const char c : t) switch (c) {
      case '<':
        o += "&lt;";
        break;
      case '>':
        o += "&gt;";
        break;
      case '&':
        o += "&amp;";
        break;
      case '\'':
        o += "&apos;";
        break;
      case '"':
        o += "&quot;";
        break;
      default:
        o += c;
    }
  return o;
}

// An axis tick: where (in the axis' own coordinate: log10 of the value on a log axis) and its
// label as SVG text (10<tspan>n</tspan> for powers of ten).
struct Tick {
  double at;
  std::string label;
};

std::string power_of_ten(int e) {
  if (e == 0) return "1";
  if (e == 1) return "10";
  return "10<tspan dy='-6' font-size='9'>" + std::to_string(e) + "</tspan>";
}

std::vector<Tick> axis_ticks(double lo, double hi, bool log) {
  std::vector<Tick> t;
  if (!(hi > lo)) return t;
  if (log) {
    const int e0 = static_cast<int>(std::ceil(lo - 1e-9)),
              e1 = static_cast<int>(std::floor(hi + 1e-9));
    const bool fine = e1 - e0 < 1;  // fewer than two powers of ten in view
    for (int e = static_cast<int>(std::floor(lo)); e <= static_cast<int>(std::ceil(hi)); ++e)
      for (int m : {1, 2, 5}) {
        if (m != 1 && !fine) continue;
        const double at = e + std::log10(double(m));
        if (at < lo - 1e-9 || at > hi + 1e-9) continue;
        std::string label = m == 1 ? power_of_ten(e) : std::to_string(m);
        if (m != 1) {  // 20, 0.05 as decimals; further out m x 10^n
          if (e >= -3 && e <= 3)
            label = g(m * std::pow(10.0, e), 3);
          else
            label += "×" + power_of_ten(e);
        }
        t.push_back({at, label});
      }
    if (t.size() >= 2) return t;
    t.clear();  // under half a decade: plain values at linear steps of the value
    for (const Tick& v : axis_ticks(std::pow(10.0, lo), std::pow(10.0, hi), false))
      t.push_back({std::log10(std::stod(v.label)), v.label});
    return t;
  }
  const double raw = (hi - lo) / 5, mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double step = (raw / mag < 1.5 ? 1 : raw / mag < 3.5 ? 2 : raw / mag < 7.5 ? 5 : 10) * mag;
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step)
    t.push_back({v, g(std::abs(v) < 1e-9 * step ? 0.0 : v, 4)});
  return t;
}

// A small scatter plot: series of (x, y) points, optional log axes, optional y = x line.
struct Series {
  std::string label, colour;
  bool filled;
  std::vector<std::pair<double, double>> pts;
};

std::string scatter_svg(const std::string& title, const std::string& xlabel,
                        const std::string& ylabel, const std::vector<Series>& series, bool logx,
                        bool logy, bool diagonal, bool zero_line) {
  const double W = 640, H = 440, L = 70, R = 34, T = 40, B = 60;  // R: room for the last label
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  auto tx = [&](double v) { return logx ? std::log10(v) : v; };
  auto ty = [&](double v) { return logy ? std::log10(v) : v; };
  for (const Series& s : series)
    for (auto [x, y] : s.pts) {
      if ((logx && x <= 0) || (logy && y <= 0) || !std::isfinite(x) || !std::isfinite(y)) continue;
      x0 = std::min(x0, tx(x)), x1 = std::max(x1, tx(x));
      y0 = std::min(y0, ty(y)), y1 = std::max(y1, ty(y));
    }
  if (!std::isfinite(x0)) x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  if (diagonal) x0 = y0 = std::min(x0, y0), x1 = y1 = std::max(x1, y1);
  if (zero_line) y0 = std::min(y0, 0.0), y1 = std::max(y1, 0.0);
  const double px = 0.06 * (x1 - x0 + 1e-12), py = 0.06 * (y1 - y0 + 1e-12);
  x0 -= px, x1 += px, y0 -= py, y1 += py;
  auto X = [&](double v) { return L + (tx(v) - x0) / (x1 - x0) * (W - L - R); };
  auto Y = [&](double v) { return H - B - (ty(v) - y0) / (y1 - y0) * (H - T - B); };
  std::ostringstream o;
  o << "<svg xmlns='http://www.w3.org/2000/svg' width='" << W << "' height='" << H
    << "' viewBox='0 0 " << W << " " << H << "' font-family='sans-serif' font-size='12'>\n";
  o << "<rect width='100%' height='100%' fill='white'/>\n";
  o << "<text x='" << W / 2 << "' y='22' text-anchor='middle' font-size='14'>" << xml_escape(title)
    << "</text>\n";
  o << "<rect x='" << L << "' y='" << T << "' width='" << W - L - R << "' height='" << H - T - B
    << "' fill='none' stroke='#444'/>\n";
  // ticks at round values: on a log axis the powers of ten, with 2 and 5 x 10^n where fewer than
  // two decades are in view; on a linear one steps of 1, 2 or 5 x 10^n. Labels inside the frame.
  for (const Tick& t : axis_ticks(x0, x1, logx)) {
    const double sx = L + (t.at - x0) / (x1 - x0) * (W - L - R);
    o << "<line x1='" << sx << "' y1='" << H - B << "' x2='" << sx << "' y2='" << H - B + 5
      << "' stroke='#444'/><text x='" << sx << "' y='" << H - B + 18 << "' text-anchor='middle'>"
      << t.label << "</text>\n";
  }
  for (const Tick& t : axis_ticks(y0, y1, logy)) {
    const double sy = H - B - (t.at - y0) / (y1 - y0) * (H - T - B);
    o << "<line x1='" << L - 5 << "' y1='" << sy << "' x2='" << L << "' y2='" << sy
      << "' stroke='#444'/><text x='" << L - 8 << "' y='" << sy + 4 << "' text-anchor='end'>"
      << t.label << "</text>\n";
  }
  o << "<text x='" << (L + W - R) / 2 << "' y='" << H - 18 << "' text-anchor='middle'>"
    << xml_escape(xlabel) << "</text>\n";
  o << "<text transform='translate(16," << (T + H - B) / 2 << ") rotate(-90)' text-anchor='middle'>"
    << xml_escape(ylabel) << "</text>\n";
  if (diagonal)
    o << "<line x1='" << L << "' y1='" << H - B << "' x2='" << W - R << "' y2='" << T
      << "' stroke='#999' stroke-dasharray='4 3'/>\n";
  if (zero_line && 0 >= y0 && 0 <= y1) {
    const double sy = H - B - (0 - y0) / (y1 - y0) * (H - T - B);
    o << "<line x1='" << L << "' y1='" << sy << "' x2='" << W - R << "' y2='" << sy
      << "' stroke='#999' stroke-dasharray='4 3'/>\n";
  }
  int li = 0;
  for (const Series& s : series) {
    for (auto [x, y] : s.pts) {
      if ((logx && x <= 0) || (logy && y <= 0) || !std::isfinite(x) || !std::isfinite(y)) continue;
      o << "<circle cx='" << X(x) << "' cy='" << Y(y) << "' r='4.5' stroke='" << s.colour
        << "' stroke-width='1.6' fill='" << (s.filled ? s.colour : "none") << "'/>\n";
    }
    const double ly = T + 14 + 16 * li++;
    o << "<circle cx='" << L + 14 << "' cy='" << ly << "' r='4.5' stroke='" << s.colour
      << "' stroke-width='1.6' fill='" << (s.filled ? s.colour : "none") << "'/><text x='" << L + 24
      << "' y='" << ly + 4 << "'>" << xml_escape(s.label) << "</text>\n";
  }
  o << "</svg>\n";
  return o.str();
}

}  // namespace

void write_report(const json& rep, const std::string& dir) {
  fs::create_directories(dir);
  {
    std::ofstream f(dir + "/report.json");
    f << rep.dump(2) << "\n";
  }
  // Okabe-Ito colours: blue before, vermillion after
  const std::string before = "#0072B2", after = "#D55E00";
  std::vector<Series> mv = {{"before (declared), fitted rows", before, false, {}},
                            {"after, fitted rows", after, true, {}},
                            {"before, held-out rows", "#56B4E9", false, {}},
                            {"after, held-out rows", "#E69F00", true, {}}};
  const json diag = rep["diagnosis_before"];
  const std::string cov = diag["pattern"].is_object()
                              ? diag["pattern"]["covariate"].get<std::string>()
                              : "ln_contact_force";
  std::vector<Series> rv = {{"before (declared)", before, false, {}}, {"after", after, true, {}}};
  auto cov_value = [&](const json& row) -> double {
    if (cov == "ln_contact_force") return row.value("contact_force_mean_n", NAN);
    if (cov == "ln_shear_rate") return row.value("shear_rate_s", NAN);
    if (cov == "ln_inertial_number") return row.value("inertial_number", NAN);
    if (cov == "ln_contact_time_ratio") return row.value("contact_time_ratio", NAN);
    if (cov == "ln_stress") return row.value("measured", NAN);
    if (row.contains(cov) && row[cov].is_number()) return row[cov].get<double>();
    return NAN;
  };
  const bool cov_log = cov.rfind("ln_", 0) == 0;
  for (const json& r : rep["rows"]) {
    const bool h = r.value("heldout", false);
    const double m = r["measured"].get<double>();
    mv[h ? 2 : 0].pts.push_back({m, r["simulated_before"].get<double>()});
    if (r.contains("simulated_after"))
      mv[h ? 3 : 1].pts.push_back({m, r["simulated_after"].get<double>()});
    if (r["quantity"] == "nu") continue;
    const double x = cov_value(r);
    rv[0].pts.push_back({x, r["residual_before"].get<double>()});
    if (r.contains("residual_after")) rv[1].pts.push_back({x, r["residual_after"].get<double>()});
  }
  {
    std::ofstream f(dir + "/measured_vs_simulated.svg");
    f << scatter_svg("Measured vs simulated stress", "measured [Pa]", "simulated [Pa]", mv, true,
                     true, true, false);
  }
  {
    std::ofstream f(dir + "/residual_vs_covariate.svg");
    const std::string xl = cov_log ? cov.substr(3) + " (log axis)" : cov;
    f << scatter_svg("Residual ln(sim/measured) against " + cov.substr(cov_log ? 3 : 0), xl,
                     "ln(simulated / measured)", rv, cov_log, false, false, true);
  }
  std::ostringstream md;
  const json& eff = rep["effect"];
  md << "# Calibration report: " << rep["material"]["name"].get<std::string>() << "\n\n";
  md << "**Effect adopted:** " << (eff.is_null() ? "none" : eff.get<std::string>()) << "\n\n";
  md << "| | fitted rows | held-out rows |\n|---|---|---|\n";
  md << "| RMS log error before (declared properties) | " << g(rep["rms_log_error_before"]) << " | "
     << g(rep["heldout_rms_log_error_before"]) << " |\n";
  md << "| RMS log error after | " << g(rep["rms_log_error_after"]) << " | "
     << g(rep["heldout_rms_log_error_after"]) << " |\n\n";
  md << "chi²/dof before " << g(rep["chi2_per_dof_before"]) << ", after "
     << g(rep["chi2_per_dof_after"]) << ". "
     << rep["unexplained_residual"]["summary"].get<std::string>() << ".\n\n";
  md << "## Parameters\n\n| parameter | value | s.e. | meaning |\n|---|---|---|---|\n";
  for (auto& [k, v] : rep["parameters"].items()) {
    const std::string unit = v.contains("unit") ? v["unit"].get<std::string>() : "";
    md << "| " << k << " | " << g(v["value"], 4) << (unit.empty() ? "" : " ") << unit << " | "
       << g(v.value("se", json(nullptr)), 2) << " | " << v.value("meaning", "") << " |\n";
  }
  md << "\nDeclared μ = " << g(rep["base_fit"]["declared_mu"])
     << "; the base fit (μ alone) gives μ = " << g(rep["base_fit"]["parameters"]["mu"]["value"])
     << " ± " << g(rep["base_fit"]["parameters"]["mu"]["se"], 2) << ".";
  if (!rep["base_fit"].value("converged", true))
    md << " It did not converge (" << rep["base_fit"].value("stop", "") << ")"
       << (rep["base_fit"].contains("note") ? ": " + rep["base_fit"]["note"].get<std::string>()
                                            : std::string())
       << ".";
  md << "\n\n";
  md << "## Diagnosis of the residual (declared properties)\n\n"
     << diag["summary"].get<std::string>()
     << ".\n\nAfter: " << rep["diagnosis_after"]["summary"].get<std::string>() << ".\n\n";
  md << "![residual against covariate](residual_vs_covariate.svg)\n\n";
  md << "## Candidates\n\n| candidate | parameters | QAICc | ΔQAICc | BIC | RMS fit | RMS held-out "
        "| "
        "supported |\n|---|---|---|---|---|---|---|---|\n";
  md << "| base (μ) | μ = " << g(rep["base_fit"]["parameters"]["mu"]["value"]) << " | "
     << g(rep["base_fit"]["aicc"]) << " | 0 | " << g(rep["base_fit"]["bic"]) << " | "
     << g(rep["base_fit"]["rms_log_error"]) << " | " << g(rep["base_fit"]["heldout_rms_log_error"])
     << " | |\n";
  for (const json& c : rep["candidates"]) {
    std::string ps;
    for (auto& [k, v] : c["parameters"].items())
      if (v.contains("se"))
        ps += (ps.empty() ? "" : ", ") + k + " = " + g(v["value"]) + " ± " + g(v["se"], 2);
    md << "| " << c["name"].get<std::string>() << " | " << ps << " | " << g(c["aicc"]) << " | "
       << g(c["delta_aicc"]) << " | " << g(c["bic"]) << " | " << g(c["rms_log_error"]) << " | "
       << g(c["heldout_rms_log_error"]) << " | " << (c["supported"].get<bool>() ? "yes" : "no")
       << " |\n";
  }
  md << "\nWhat decided each candidate:\n\n";
  for (const json& c : rep["candidates"]) {
    md << "- " << c["name"].get<std::string>() << ": " << c.value("decided_by", "");
    if (c.contains("z_second_packing"))
      md << " (at the second packing, which the fit never saw: Δχ² "
         << g(c.value("delta_chi2_second_packing", json(nullptr)), 3) << ", z "
         << g(c["z_second_packing"], 3) << "; s.e. from the " << c.value("se_from", "") << "; fit "
         << (c.value("converged", false) ? "converged" : "not converged") << ": "
         << c.value("stop", "") << ")";
    md << "\n";
  }
  if (rep.contains("screening")) {
    md << "\n## Screening\n\nThe candidates were fitted in the order the base fit's residual "
          "points to (the strongest |t| of a relation of its signature), while the budget "
          "lasted; where the base fit's χ² is consistent with the errors, only those whose "
          "pattern reaches |t| "
       << g(rep["settings"].value("screen_min_t", json(nullptr)))
       << " for one relation, raised for the number of relations its strongest |t| is taken "
          "from (Šidák; the threshold column).\n\n| order | candidate | residual pattern | |t| "
          "| threshold | fitted | reason |\n"
          "|---|---|---|---|---|---|---|\n";
    for (const json& sc : rep["screening"])
      md << "| " << sc["order"] << " | " << sc["name"].get<std::string>() << " | "
         << (sc["pattern"].is_string() ? sc["pattern"].get<std::string>() : std::string("none"))
         << " | " << g(sc["pattern_t"], 2) << " | " << g(sc.value("min_t", json(nullptr)), 3)
         << " | " << (sc["fitted"].get<bool>() ? "yes" : "no") << " | "
         << sc["reason"].get<std::string>() << " |\n";
  }
  md << "\nAn effect is adopted when its QAICc beats the base fit's by at least "
     << g(rep["settings"]["adopt_min_ic_gain"]) << ", its held-out error is at most "
     << g(rep["settings"]["adopt_max_heldout_ratio"])
     << " of the base fit's (a rule that abstains where the two differ by less than the "
        "held-out rows can resolve) and at most "
     << g(rep["settings"]["adopt_max_heldout_noise"])
     << " times the held-out noise, and its parameter is not on a bound and lies at least "
     << g(rep["settings"]["adopt_min_parameter_z"])
     << " standard errors from its \"off\" value (overdispersion ĉ = " << g(rep["overdispersion"])
     << ").\n\n";
  if (rep.contains("choice_note"))
    md << "Choice: " << rep["choice_note"].get<std::string>() << ".\n\n";
  md << "![measured against simulated](measured_vs_simulated.svg)\n\n";
  if (rep.contains("power") && rep["power"].is_object()) {  // reports before issue 21 have none
    const json& pw = rep["power"];
    md << "## Power\n\nAt these errors (" << pw["confidence"].get<std::string>()
       << ") the fitted rows resolve a change of τ_xy of " << g(pw["uniform_tau_xy_change_pct"], 2)
       << "% if it were the same at every row (μ held). Per candidate, once μ is refit:\n\n"
       << "| candidate | smallest detectable change of its parameter | τ_xy change it makes (RMS) "
          "| sizes ruled out beyond |\n|---|---|---|---|\n";
    for (const json& c : pw["candidates"]) {
      md << "| " << c["name"].get<std::string>() << " | "
         << g(c.value("min_detectable_change", json(nullptr)), 2) << " | "
         << g(c.value("tau_xy_change_rms_pct_at_it", json(nullptr)), 2) << "% | ";
      if (c.contains("ruled_out_beyond") && c["ruled_out_beyond"].is_null())
        md << "nothing: its effect is within the runs' noise";
      else if (c.contains("ruled_out_beyond"))
        md << "[" << g(c["ruled_out_beyond"][0], 3) << ", " << g(c["ruled_out_beyond"][1], 3)
           << "] (off: " << g(c["off_value"], 3) << ")";
      else
        md << "(adopted)";
      md << " |\n";
    }
  }
  {
    const json& rp = rep["replicate"];
    md << "\n## Simulation error per row\n\nEach row's simulation error comes from its own "
          "packings (κ: variance between packings over a run's batch-means variance, shrunk "
          "towards the median κ "
       << g(rp.value("kappa_median", json(nullptr)), 3)
       << "). Rows with more packings: " << rp.value("rows_with_more_packings", 0)
       << "; rows raised in N: " << rp.value("rows_with_more_particles", 0) << ".\n\n"
       << "| line | N | packings | κ τ_xy | sim. error τ_xy | κ τ_yy or ν | sim. error | "
          "stated noise (largest) |\n|---|---|---|---|---|---|---|---|\n";
    for (const json& r : rp.value("rows", json::array())) {
      const json& x = r.value("tau_xy", json::object());
      const json& y = r.contains("tau_yy") ? r["tau_yy"] : r.value("nu", json::object());
      md << "| " << r["line"] << " | " << r["particles"] << " | " << r.value("packings", 0) << " | "
         << g(x.value("kappa", json(nullptr)), 3) << " | "
         << g(x.value("sim_rel_sd", json(nullptr)), 2) << " | "
         << g(y.value("kappa", json(nullptr)), 3) << " | "
         << g(y.value("sim_rel_sd", json(nullptr)), 2) << " | "
         << g(r.value("stated_noise", json(nullptr)), 2)
         << (r.value("set_aside", false) ? " (set aside)" : "") << " |\n";
    }
    for (const json& a : rp.value("rows_raised_after_it", json::array())) {
      md << "\nRaised after the error model: line(s) " << a.value("lines", json::array()).dump()
         << " (" << a.value("seen", std::string()) << ", " << a.value("model", std::string())
         << " at " << a.value("theta", json::array()).dump() << ")";
      if (a.contains("failure"))
        md << " not raised: " << a["failure"].get<std::string>() << ".\n";
      else
        md << " from N " << a.value("particles_before", json::array()).dump() << " to N "
           << a["particles"].dump() << ", " << a.value("runs", 0) << " runs.\n";
    }
    for (const json& a : rp.value("rows_set_aside", json::array()))
      md << "\nSet aside: line " << a["line"] << ", " << a["reason"].get<std::string>() << ".\n";
    for (const json& n : rp.value("notes", json::array()))
      md << "\n" << n.get<std::string>() << ".\n";
    md << "\n";
  }
  md << "## Rows\n\n| line | mode | quantity | γ [1/s] | measured | simulated before | simulated "
        "after "
        "| held out |\n|---|---|---|---|---|---|---|---|\n";
  for (const json& r : rep["rows"])
    md << "| " << r["line"] << " | " << r["mode"].get<std::string>() << " | "
       << r["quantity"].get<std::string>() << " | " << g(r["shear_rate_s"]) << " | "
       << g(r["measured"]) << " | " << g(r["simulated_before"]) << " | "
       << g(r.value("simulated_after", json(nullptr))) << " | "
       << (r["heldout"].get<bool>() ? "yes" : "") << " |\n";
  md << "\nCost: " << rep["runs"] << " runs of a budget of "
     << rep.value("run_budget", json(nullptr)) << " (" << rep["runs_executed"] << " executed, "
     << rep["runs_cached"] << " from the cache; by phase "
     << rep.value("runs_by_phase", json::object()).dump() << "; LM steps "
     << rep.value("lm_steps", json(nullptr)).dump() << "), " << g(rep["wall_seconds"])
     << " s wall; N = " << rep["settings"]["particles"] << ", seed " << rep["settings"]["seed"]
     << ", engine " << rep["settings"]["engine_version"].get<std::string>() << ".\n";
  if (rep.contains("budget") && rep["budget"].contains("plan_note")) {
    const json& b = rep["budget"];
    md << "\n## Budget\n\nPlanned before the first run: " << b["plan_note"].get<std::string>()
       << ".\n\n| phase | runs |\n|---|---|\n";
    const json used = b.value("used", json::object());  // items() of a temporary dangles
    for (auto& [phase, runs] : used.items()) md << "| " << phase << " | " << runs << " |\n";
    md << "| total | " << b.value("total", json(nullptr)) << " of " << b["limit"] << " |\n";
  }
  std::ofstream f(dir + "/report.md");
  f << md.str();
}

}  // namespace regimemap::calibrate
