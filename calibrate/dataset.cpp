#include "calibrate/dataset.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

namespace regimemap::calibrate {
namespace {

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r");
  if (a == std::string::npos) return "";
  const auto b = s.find_last_not_of(" \t\r");
  return s.substr(a, b - a + 1);
}

std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  bool quoted = false;
  for (char ch : line) {
    if (ch == '"') {
      quoted = !quoted;
    } else if (ch == ',' && !quoted) {
      out.push_back(trim(cur));
      cur.clear();
    } else {
      cur += ch;
    }
  }
  out.push_back(trim(cur));
  return out;
}

double number(int line, const std::string& field, const std::string& text) {
  std::size_t pos = 0;
  double v = NAN;
  try {
    v = std::stod(text, &pos);
  } catch (const std::exception&) {
    pos = 0;
  }
  if (text.empty() || pos != text.size() || !std::isfinite(v))
    throw DatasetError(line, field, field + " must be a number, got '" + text + "'");
  return v;
}

// Header keys: material.* in SI units, geometry.* free text.
const std::set<std::string> kMaterialKeys = {
    "name", "diameter_m",    "density_kg_m3", "exponent",       "k_n",           "mu",
    "eps",  "temperature_c", "preset",        "polydispersity", "liquid_content"};
const std::set<std::string> kColumns = {"mode",        "nu",          "tau0_pa",   "shear_rate_s",
                                        "tau_yy_pa",   "tau_yy_u_pa", "tau_xy_pa", "tau_xy_u_pa",
                                        "nu_measured", "nu_u",        "heldout",   "sigma_s_pa"};

// The shortest text that reads back as the same double (so a written data set is the data set).
std::string shortest(double v) {
  char b[32];
  const auto [end, ec] = std::to_chars(b, b + sizeof b, v);
  return ec == std::errc() ? std::string(b, end) : std::to_string(v);
}

// A preshear level is its applied normal stress and shear rate (the same to rounding).
bool same_level(const MeasuredRow& a, const MeasuredRow& b) {
  auto same = [](double x, double y) { return std::abs(x - y) <= 1e-9 * std::max(x, y); };
  return a.mode == engine::Mode::stress && b.mode == engine::Mode::stress &&
         same(a.tau0_pa, b.tau0_pa) && same(a.shear_rate, b.shear_rate);
}

}  // namespace

Dataset parse_dataset(const std::string& text) {
  Dataset d;
  std::istringstream in(text);
  std::string raw;
  int line = 0;
  std::vector<std::string> columns;
  bool have_material[4] = {false, false, false, false};  // d, rho, n, k_n
  bool have_mu = false, have_eps = false;
  while (std::getline(in, raw)) {
    ++line;
    const std::string s = trim(raw);
    if (s.empty() || s[0] == '#') continue;
    const std::vector<std::string> f = split_csv(s);
    if (columns.empty() && f[0].rfind("material.", 0) == 0) {
      const std::string key = f[0].substr(9);
      if (!kMaterialKeys.count(key))
        throw DatasetError(line, f[0],
                           "unknown material key '" + key +
                               "' (known: name, preset, diameter_m, density_kg_m3, exponent, k_n, "
                               "mu, eps, polydispersity, liquid_content, temperature_c)");
      if (f.size() < 2 || f[1].empty()) throw DatasetError(line, f[0], f[0] + " needs a value");
      d.header[f[0]] = f[1];
      engine::Material& m = d.material;
      if (key == "preset") {
        auto p = engine::material_preset(f[1]);
        if (!p)
          throw DatasetError(
              line, f[0],
              "unknown preset '" + f[1] + "' (known: " + engine::material_preset_names() + ")");
        const std::string name = m.name;
        m = *p;
        if (!name.empty()) m.name = name;
        have_material[0] = have_material[1] = have_material[2] = have_material[3] = true;
        have_mu = have_eps = true;
      } else if (key == "name") {
        m.name = f[1];
      } else if (key != "temperature_c") {
        const double v = number(line, f[0], f[1]);
        auto positive = [&](bool ok, const char* range) {
          if (!ok) throw DatasetError(line, f[0], f[0] + " must be " + range + ", got " + f[1]);
        };
        if (key == "diameter_m") positive(v > 0, "> 0 [m]"), m.diameter_m = v, have_material[0] = 1;
        if (key == "density_kg_m3")
          positive(v > 0, "> 0 [kg/m^3]"), m.density_kg_m3 = v, have_material[1] = 1;
        if (key == "exponent") positive(v > 0, "> 0"), m.exponent = v, have_material[2] = 1;
        if (key == "k_n") positive(v > 0, "> 0 [N/m^n]"), m.k_n = v, have_material[3] = 1;
        if (key == "mu") positive(v >= 0, ">= 0"), m.mu = v, have_mu = true;
        if (key == "eps") positive(v > 0 && v <= 1, "in (0, 1]"), m.eps = v, have_eps = true;
        if (key == "polydispersity")
          positive(v >= 0 && v < 0.5, "in [0, 0.5) (half-width of the diameter distribution / d)"),
              m.polydispersity = v;
        if (key == "liquid_content")
          positive(v >= 0 && v <= kMaxLiquidContent,
                   ("in [0, " + shortest(kMaxLiquidContent) + "] (liquid volume / solid volume)")
                       .c_str()),
              d.liquid_content = v;
      }
      continue;
    }
    if (columns.empty() && f[0].rfind("geometry.", 0) == 0) {
      d.geometry[f[0].substr(9)] = f.size() > 1 ? f[1] : "";
      d.header[f[0]] = f.size() > 1 ? f[1] : "";
      continue;
    }
    if (columns.empty()) {
      if (f[0] != "mode")
        throw DatasetError(line, f[0],
                           "expected a material.* or geometry.* header line or the column header "
                           "starting with 'mode', got '" +
                               f[0] + "'");
      columns = f;
      std::set<std::string> seen;
      for (const std::string& c : columns) {
        if (c.empty()) throw DatasetError(line, "", "empty column name in the header");
        if (!seen.insert(c).second) throw DatasetError(line, c, "column '" + c + "' repeated");
      }
      const std::size_t covariates = static_cast<std::size_t>(std::count_if(
          columns.begin(), columns.end(), [](const std::string& c) { return !kColumns.count(c); }));
      if (covariates > kMaxCovariates)
        throw DatasetError(line, "",
                           "the header has " + std::to_string(covariates) +
                               " covariate columns; at most " + std::to_string(kMaxCovariates));
      for (const char* need : {"shear_rate_s", "tau_xy_pa", "tau_xy_u_pa"})
        if (!seen.count(need))
          throw DatasetError(line, need, std::string("the column header needs '") + need + "'");
      const char* names[4] = {"material.diameter_m", "material.density_kg_m3", "material.exponent",
                              "material.k_n"};
      for (int k = 0; k < 4; ++k)
        if (!have_material[k])
          throw DatasetError(line, names[k], std::string(names[k]) + " is missing from the header");
      if (!have_mu)
        throw DatasetError(line, "material.mu", "material.mu is missing from the header");
      if (!have_eps)
        throw DatasetError(line, "material.eps", "material.eps is missing from the header");
      continue;
    }
    if (d.rows.size() >= kMaxRows)
      throw DatasetError(line, "rows",
                         "the data set has more than " + std::to_string(kMaxRows) + " rows");
    if (f.size() != columns.size())
      throw DatasetError(line, "",
                         "row has " + std::to_string(f.size()) + " fields, the header " +
                             std::to_string(columns.size()));
    MeasuredRow r;
    r.line = line;
    bool has_nu = false, has_tau0 = false, has_yy = false, has_sigma_s = false;
    for (std::size_t c = 0; c < columns.size(); ++c) {
      const std::string& col = columns[c];
      const std::string& v = f[c];
      if (col == "mode") {
        if (v == "volume")
          r.mode = engine::Mode::volume;
        else if (v == "stress")
          r.mode = engine::Mode::stress;
        else
          throw DatasetError(line, col, "mode must be volume or stress, got '" + v + "'");
        continue;
      }
      if (v.empty()) continue;  // optional field left blank
      const double x = number(line, col, v);
      if (col == "nu")
        r.nu = x, has_nu = true;
      else if (col == "tau0_pa")
        r.tau0_pa = x, has_tau0 = true;
      else if (col == "shear_rate_s")
        r.shear_rate = x;
      else if (col == "tau_yy_pa")
        r.tau_yy = x, has_yy = true;
      else if (col == "tau_yy_u_pa")
        r.tau_yy_u = x;
      else if (col == "tau_xy_pa")
        r.tau_xy = x;
      else if (col == "tau_xy_u_pa")
        r.tau_xy_u = x;
      else if (col == "nu_measured")
        r.nu_measured = x;
      else if (col == "nu_u")
        r.nu_u = x;
      else if (col == "sigma_s_pa")
        r.sigma_s_pa = x, has_sigma_s = true;
      else if (col == "heldout") {
        if (x != 0 && x != 1) throw DatasetError(line, col, "heldout must be 0 or 1, got " + v);
        r.heldout = static_cast<int>(x);
      } else {
        r.covariates[col] = x;
      }
    }
    auto bad = [&](const char* field, const std::string& msg) {
      throw DatasetError(line, field, std::string(field) + " " + msg);
    };
    if (!(r.shear_rate > 0)) bad("shear_rate_s", "must be > 0 [1/s]");
    if (r.mode == engine::Mode::volume) {
      if (!has_nu || !(r.nu > 0 && r.nu < 0.74)) bad("nu", "must be in (0, 0.74) in volume mode");
      if (!has_yy || !(r.tau_yy > 0)) bad("tau_yy_pa", "must be > 0 [Pa] in volume mode");
      if (!(r.tau_yy_u > 0)) bad("tau_yy_u_pa", "must be > 0 [Pa] (standard uncertainty)");
    } else {
      if (!has_tau0 || !(r.tau0_pa > 0)) bad("tau0_pa", "must be > 0 [Pa] in stress mode");
      if (r.nu_measured != 0 && !(r.nu_measured > 0 && r.nu_measured < 0.74))
        bad("nu_measured", "must be in (0, 0.74)");
      if (r.nu_measured > 0 && !(r.nu_u > 0)) bad("nu_u", "must be > 0 when nu_measured is given");
    }
    if (has_sigma_s) {  // a point of shear to failure: tau_y at sigma_S after the preshear
      if (r.mode != engine::Mode::stress)
        bad("sigma_s_pa",
            "needs mode stress (a point of shear to failure of the level "
            "presheared at tau0_pa)");
      if (!(r.sigma_s_pa > 0 && r.sigma_s_pa < r.tau0_pa))
        bad("sigma_s_pa", "must be in (0, tau0_pa = sigma_p) [Pa], got " + shortest(r.sigma_s_pa));
      if (has_yy)
        bad("tau_yy_pa",
            "must be blank on a point of shear to failure (its normal stress is "
            "the applied sigma_s_pa)");
      if (r.nu_measured > 0)
        bad("nu_measured",
            "must be blank on a point of shear to failure (the level's bulk "
            "density goes on its preshear row)");
    }
    if (!(r.tau_xy > 0)) bad("tau_xy_pa", "must be > 0 [Pa]");
    if (!(r.tau_xy_u > 0)) bad("tau_xy_u_pa", "must be > 0 [Pa] (standard uncertainty)");
    for (const auto& [k, _] : r.covariates)
      if (kColumns.count(k)) bad(k.c_str(), "is not a covariate");
    d.rows.push_back(r);
  }
  if (columns.empty()) throw DatasetError(0, "mode", "no column header (a line starting 'mode,')");
  if (d.rows.empty()) throw DatasetError(0, "rows", "the data set has no rows");
  for (std::size_t i = 0; i < d.rows.size(); ++i)
    if (d.rows[i].sigma_s_pa > 0 && preshear_row_of(d, i) == d.rows.size())
      throw DatasetError(d.rows[i].line, "tau0_pa",
                         "tau0_pa a point of shear to failure needs its level's preshear: a "
                         "stress row without sigma_s_pa at tau0_pa " +
                             shortest(d.rows[i].tau0_pa) + " and shear_rate_s " +
                             shortest(d.rows[i].shear_rate));
  if (d.material.name.empty()) d.material.name = "unnamed";
  return d;
}

Dataset read_dataset(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw DatasetError(0, "file", "cannot read " + path);
  std::stringstream ss;
  ss << f.rdbuf();
  return parse_dataset(ss.str());
}

std::size_t preshear_row_of(const Dataset& d, std::size_t failure_row) {
  const MeasuredRow& f = d.rows.at(failure_row);
  for (std::size_t i = 0; i < d.rows.size(); ++i)
    if (d.rows[i].sigma_s_pa == 0 && same_level(d.rows[i], f)) return i;
  return d.rows.size();
}

std::string dataset_to_csv(const Dataset& d) {
  std::ostringstream o;
  auto num = [](double v) { return shortest(v); };
  const engine::Material& m = d.material;
  o << "# regimemap measured data (docs/CALIBRATION.md)\n";
  o << "material.name," << m.name << "\n";
  o << "material.diameter_m," << num(m.diameter_m) << "\n";
  o << "material.density_kg_m3," << num(m.density_kg_m3) << "\n";
  o << "material.exponent," << num(m.exponent) << "\n";
  o << "material.k_n," << num(m.k_n) << "\n";
  o << "material.mu," << num(m.mu) << "\n";
  o << "material.eps," << num(m.eps) << "\n";
  if (m.polydispersity > 0) o << "material.polydispersity," << num(m.polydispersity) << "\n";
  if (std::isfinite(d.liquid_content))
    o << "material.liquid_content," << num(d.liquid_content) << "\n";
  for (const auto& [k, v] : d.geometry) o << "geometry." << k << ",\"" << v << "\"\n";
  std::set<std::string> cov;
  bool failure_points = false;
  for (const MeasuredRow& r : d.rows) {
    for (const auto& [k, _] : r.covariates) cov.insert(k);
    failure_points = failure_points || r.sigma_s_pa > 0;
  }
  // sigma_s_pa only where the set has points of shear to failure (steady-flow sets unchanged)
  o << "mode,nu,tau0_pa," << (failure_points ? "sigma_s_pa," : "")
    << "shear_rate_s,tau_yy_pa,tau_yy_u_pa,tau_xy_pa,tau_xy_u_pa,nu_measured,nu_u,heldout";
  for (const std::string& k : cov) o << "," << k;
  o << "\n";
  for (const MeasuredRow& r : d.rows) {
    const bool vol = r.mode == engine::Mode::volume;
    o << (vol ? "volume" : "stress") << ",";
    if (vol) o << num(r.nu);
    o << ",";
    if (!vol) o << num(r.tau0_pa);
    if (failure_points) {
      o << ",";
      if (r.sigma_s_pa > 0) o << num(r.sigma_s_pa);
    }
    o << "," << num(r.shear_rate) << ",";
    if (vol || r.tau_yy > 0)
      o << num(r.tau_yy) << "," << num(r.tau_yy_u);
    else
      o << ",";
    o << "," << num(r.tau_xy) << "," << num(r.tau_xy_u) << ",";
    if (r.nu_measured > 0)
      o << num(r.nu_measured) << "," << num(r.nu_u);
    else
      o << ",";
    o << ",";
    if (r.heldout >= 0) o << r.heldout;
    for (const std::string& k : cov) {
      o << ",";
      auto it = r.covariates.find(k);
      if (it != r.covariates.end()) o << num(it->second);
    }
    o << "\n";
  }
  return o.str();
}

}  // namespace regimemap::calibrate
