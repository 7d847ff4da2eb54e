// What a powder shear tester reports from one yield locus (Jenike; Schulze, ASTM D6773): the
// points of shear to failure (sigma_S, tau_y) after a preshear to steady flow at (sigma_p,
// tau_p) give the linearised yield locus tau = tau_c + tan(phi_lin) sigma, its cohesion tau_c,
// the unconfined yield strength sigma_c (the Mohr circle through the origin tangent to the
// locus), the major principal stress sigma_1 of steady flow (the Mohr circle through the
// preshear point tangent to the locus), the effective angle of internal friction phi_e (the
// line through the origin tangent to that circle) and the flow function ff_c = sigma_1 /
// sigma_c. And a reader for the text export of a tester's yield-locus report.
#pragma once
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "calibrate/dataset.hpp"

namespace regimemap::calibrate {

struct YieldLocusPoints {
  double sigma_p = 0, tau_p = 0;       // preshear [Pa]
  std::vector<double> sigma_s, tau_y;  // shear to failure [Pa], at least 2 points
  // Per-point standard errors [Pa] where known (simulated replicas; empty for a tester's
  // export): the fit is then weighted by 1/se^2 and its covariance rests on them (inflated by
  // the reduced chi^2 where the points scatter more than their errors say).
  std::vector<double> tau_y_se;
  std::optional<double> tau_p_se;  // the preshear's s.e. [Pa], propagated to sigma_1, phi_e, ff_c
  std::optional<double> bulk_density;    // rho_b [kg/m^3], where the tester measured it
  std::optional<double> tau_c_reported;  // the tester's own cohesion, for comparison
  int line = 0;                          // where its preshear line is in the file
};

struct YieldLocus {
  double tau_c = 0, tau_c_se = 0;  // cohesion [Pa]
  double phi_lin_deg = 0, phi_lin_se_deg = 0;
  double sigma_c = 0, sigma_c_se = 0;  // unconfined yield strength [Pa]
  double sigma_1 = 0, sigma_1_se = 0;  // major principal stress of steady flow [Pa]
  double phi_e_deg = 0, phi_e_se_deg = 0;
  double ffc = 0, ffc_se = 0;
  double residual_rms_pa = 0;  // of the linear fit
};

// Throws std::invalid_argument naming the problem (fewer than 2 points, a locus that does not
// rise, a preshear point below the locus, a negative cohesion; with per-point errors a negative
// cohesion within 3 s.e. of 0 stands: a dry sample's, consistent with none).
YieldLocus evaluate_yield_locus(const YieldLocusPoints& p);

struct ExportError : std::runtime_error {
  int line;
  ExportError(int l, const std::string& what)
      : std::runtime_error("line " + std::to_string(l) + ": " + what), line(l) {}
};

// The text export of a tester's yield-locus report, as written by e.g. Anton Paar's RheoCompass
// ("Yield locus function"): per preshear level the lines "Preshear normal stress σ_p: 2000 Pa",
// "Preshear stress τ_p: 700 Pa", then pairs "Shear-to-failure normal stress σ_S: 900 Pa" /
// "Yield shear stress τ_y: 610 Pa", optionally "Cohesion τ_c: …" and "Bulk solid density ρ_b:
// 1.40 g/cm³". Units Pa, kPa, hPa, MPa; g/cm³, kg/m³. Other lines are ignored; a recognised
// line with a bad value or unit, or out of order, is refused with its line number.
std::vector<YieldLocusPoints> read_tester_export(const std::string& text);

// The preshear points of a tester's levels as calibration rows (docs/CALIBRATION.md): each
// preshear is steady flow at controlled stress, tau0 = sigma_p, tau_xy = tau_p and, where the
// tester measured the bulk density, nu = rho_b / rho_s. A tester's export states no errors:
// rel_uncertainty (the instrument's repeatability, said by the user) gives each.
// Throws std::invalid_argument naming the field.
Dataset preshear_rows(const std::vector<YieldLocusPoints>& levels, const engine::Material& m,
                      double shear_rate, double rel_uncertainty);

// Every point of the export as calibration rows: each level's preshear row (preshear_rows)
// followed by its points of shear to failure, tau0 = sigma_p, sigma_s_pa = sigma_S, tau_xy =
// tau_y (u = rel_uncertainty tau_y), which the calibration compares with the shear-cell
// protocol (calibrate/yield_rows.hpp). A point at sigma_S = 0 (an unconfined test) cannot be
// simulated under controlled stress and is refused, naming its level's line.
Dataset tester_rows(const std::vector<YieldLocusPoints>& levels, const engine::Material& m,
                    double shear_rate, double rel_uncertainty);

// The converse of tester_rows: a data set's preshear rows with their points of shear to
// failure in the export's layout (read_tester_export reads it back), the material named in a
// line the reader skips ("Material: <name>", the preset to give --material). Rows of steady
// flow of no level are left out. Throws std::invalid_argument where no level has two points.
std::string tester_export_text(const Dataset& d);

// Stresses in stress_unit: "Pa" for a tester's, a simulation's own unit where it stands for no
// material (its keys then lose their _pa).
nlohmann::json yield_locus_json(const YieldLocusPoints& p, const YieldLocus& y,
                                const std::string& stress_unit = "Pa");
// Every level evaluated, each as yield_locus_json gives it: what `yieldlocus --export` prints
// and POST /api/v1/yieldloci answers. A level evaluate_yield_locus refuses is an ExportError
// at its preshear line.
nlohmann::json yield_loci_json(const std::vector<YieldLocusPoints>& levels);

}  // namespace regimemap::calibrate
