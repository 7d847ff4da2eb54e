// JSON and CSV forms of classifications and flow maps (strings and JSON values; no files), and
// the run summary read back from its JSON (DESIGN section 9) so cached runs can be classified.
#pragma once
#include <nlohmann/json.hpp>
#include <string>

#include "engine/run.hpp"
#include "regime/classifier.hpp"
#include "regime/flow_map.hpp"
#include "regime/rheology.hpp"

namespace regimemap::regime {

// {"mode", "nu" | "tstar", "kstar", "regime", "family", "candidates", "confidence", "reason",
//  "evidence": {method, slope, slope_se, contact_time_ratio, coordination, ..., runs: [...],
//  notes: [...]}}. Numbers that are not finite become null.
nlohmann::json classification_to_json(const Classification& c);

nlohmann::json thresholds_to_json(const Thresholds& t);

// {"mode", "nu" | "tstar", "kstar": {min, max, count}, "ratio", "params": canonical base
//  parameters without the row/column ones, "thresholds"}
nlohmann::json map_spec_to_json(const MapSpec& s);

// {"spec", "values", "kstars", "points": [classification + row/column], "boundaries":
//  [{"regimes": [a, b], "polylines": [[[nu, kstar], ...], ...], "brackets": [[bracket | null,
//  ...], ...]}], "refined": [classification + along, level]}; a bracket is {"along", "lo",
//  "hi", "decades" (along k*)}: the two points either side of a polyline vertex that crosses a
//  grid edge (null for a cell centre)
nlohmann::json map_to_json(const FlowMap& m);

// One header line and one row per point: the row coordinate (nu or tstar), kstar, regime,
// candidates (a|b), confidence, slope, slope_se (stress mode adds nu and the sensitivities),
// the scaled stresses, contact_time_ratio, coordination, the run keys (lower, center, upper)
// and the reason.
std::string map_to_csv(const FlowMap& m);

// {"kind": "rheology", "spec": {tstar, axis, lo, hi, count, replicas, params}, "levels": [...],
//  "scatter_ratio": {mu, mu_p, nu}, "fits": {mu, mu_p, phi, phi_linear}, "published": [...],
//  "comparison": [{quantity, fit, fit_se, published, z, source, conditions}], "notes": [...]}
nlohmann::json rheology_to_json(const RheologyReport& r);

// The same as a Markdown report: levels table, fits with s.e. and chi2/dof, published values.
std::string rheology_to_markdown(const RheologyReport& r);

// A map point as the service stores it: its grid place, status, regime name, the evidence JSON
// of classification_to_json and the candidates of an uncertain point.
struct StoredMapPoint {
  int row = 0, col = 0;
  std::string status, regime;
  nlohmann::json evidence;
  nlohmann::json candidates = nlohmann::json::array();  // uncertain: the two, likelier first
};

// A refinement midpoint as the service stores it.
struct StoredRefinedPoint : StoredMapPoint {
  Along along = Along::kstar;
  double value = 0, kstar = 0;
  int level = 1;
};

// A stored map: its rows (in request order), columns, grid points, refined points and the
// refinement it asked for.
struct StoredMap {
  std::string mode;
  std::vector<double> axis_values, kstar_values;
  std::vector<StoredMapPoint> points;
  std::vector<StoredRefinedPoint> refined;
  int refine_levels = 0;
  RefineAlong refine_along = RefineAlong::both;
  double ratio = kNeighbourRatio;
};

// The map as find_boundaries and refinement_midpoints see it: rows sorted, points not done
// counted as failed (no crossings yet, and no midpoints next to them). Its spec carries the
// mode and the refinement only. No points when the stored points do not fill the grid.
FlowMap stored_flow_map(const StoredMap& m);

// The boundaries of a stored map, [{"regimes": [a, b], "polylines": [[[row value, k*], ...]],
// "brackets": [[{"along", "lo", "hi", "decades"} | null, ...]]}], placed by find_boundaries as
// for a computed map (points not done have no crossings yet); an empty array when the points
// do not fill the rows x columns grid.
nlohmann::json stored_boundary_lines(const StoredMap& m);

}  // namespace regimemap::regime
