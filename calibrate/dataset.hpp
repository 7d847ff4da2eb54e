// Measured data in: the CSV format of docs/CALIBRATION.md (a header block with the material in
// SI units and the geometry, then one row per measured condition). Pure parsing and checks;
// errors name the line and the field.
#pragma once
#include <cmath>
#include <cstddef>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "engine/params.hpp"
#include "engine/units.hpp"

namespace regimemap::calibrate {

struct DatasetError : std::runtime_error {
  int line;           // 1-based line of the file (0: the file as a whole)
  std::string field;  // column or header key
  DatasetError(int l, std::string f, const std::string& what)
      : std::runtime_error(l > 0 ? "line " + std::to_string(l) + ": " + what : what),
        line(l),
        field(std::move(f)) {}
};

struct MeasuredRow {
  int line = 0;
  engine::Mode mode = engine::Mode::volume;
  double nu = 0;       // volume mode: set solid fraction
  double tau0_pa = 0;  // stress mode: applied normal stress
  double shear_rate = 0;
  double tau_yy = 0, tau_yy_u = 0;  // measured [Pa] and standard uncertainty
  double tau_xy = 0, tau_xy_u = 0;
  double nu_measured = 0, nu_u = 0;  // stress mode: measured solid fraction (0: not given)
  // > 0: a point of shear to failure (column sigma_s_pa) of the yield locus preconsolidated at
  // tau0_pa = sigma_p: the sample, presheared at sigma_p, is sheared to failure under the lower
  // normal stress sigma_S and tau_xy is its peak tau_y. Its level's preshear is the stress row
  // without sigma_s_pa at the same tau0_pa and shear rate (its tau_xy tau_p, its nu_measured
  // rho_b / rho_s where given), which the data set must hold. 0: a row of steady flow.
  double sigma_s_pa = 0;
  std::map<std::string, double> covariates;  // optional numeric columns (temperature_c, order...)
  int heldout = -1;                          // -1 not said, 0 fit, 1 held out
};

struct Dataset {
  engine::Material material;
  // material.liquid_content: the liquid's volume per volume of solid, as a wet powder's
  // moisture is stated (NAN: not declared). 0 declares the material dry: no candidate that
  // needs a liquid is fitted; above 0 such a candidate is fitted first among those the
  // residual points to equally (selection.cpp), with its bridge volume from it (apply_liquid)
  double liquid_content = NAN;
  std::map<std::string, std::string> geometry;  // free-form description of the apparatus
  std::map<std::string, std::string> header;    // every header key as written
  std::vector<MeasuredRow> rows;
};
// past ~0.3 the pores fill (the capillary and slurry states): no pendular bridges
inline constexpr double kMaxLiquidContent = 0.3;

// At most kMaxCovariates covariate columns and kMaxRows rows (a covariate's value is kept per
// row: 1.5 million cells of a 3 MB text once took 220 MB).
inline constexpr std::size_t kMaxCovariates = 16, kMaxRows = 10000;
Dataset parse_dataset(const std::string& text);
Dataset read_dataset(const std::string& path);  // throws DatasetError (line 0) if unreadable
std::string dataset_to_csv(const Dataset& d);   // writes the same format back (lossless)
// The index of the preshear row of a point of shear to failure's level (rows.size() if none).
std::size_t preshear_row_of(const Dataset& d, std::size_t failure_row);

}  // namespace regimemap::calibrate
