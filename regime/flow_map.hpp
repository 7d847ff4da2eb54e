// A flow map: a grid of points (nu or t* rows x log-spaced k* columns) at fixed mu, eps and
// contact law, classified from the grid's own runs, with the boundaries between regimes.
// Pure computation: plan_map says which runs a map needs, assemble_map turns their summaries
// into the map.
//
// Along k* each point uses its grid neighbours (the end columns a one-sided slope), so a row of
// m points costs m runs per replica (R replicas: R seeds, replica_seed); a single-column map (m =
// 1) adds runs at k*/r and k* r (snapped). In stress mode the neighbouring rows (t*) also give each
// point its implied slope (see classifier.hpp).
//
// Boundaries. Where two neighbouring points along k* differ, the boundary is placed where the
// quantity that separates their regimes reaches its threshold, interpolating linearly in ln k*
// between the two points (the slope for quasistatic | elastic-inertial | inertial, with the
// midpoint of the two slope thresholds between quasistatic and inertial; ln t_c/T_bc for the
// inertial split; in stress mode without slopes, |d nu/d ln k*| for quasistatic); when the
// values do not bracket the threshold it is the midpoint in ln k*. Along nu the boundary is the
// midpoint (geometric midpoint of t* in stress mode). Crossings are joined cell by cell
// (marching squares): two crossings of one pair in a grid cell make a segment; one, three or four
// meet at the cell's centre (a triple point or a saddle). Cells with a failed corner join
// nothing, and failed points have no crossings. Uncertain points count as their more likely
// candidate.
//
// Refinement (issue 20). A map may ask for L levels of refinement: where two neighbouring
// points disagree (different regimes, or one of them uncertain), the midpoint is added (in
// ln k* along a row; in nu, or ln t* in stress mode, along a column) and classified, and again
// between the new point and each neighbour, up to L levels: a grid spacing of s ends with a
// bracket of s / 2^L. A midpoint along k* uses the bracket's two points as its neighbours (so it
// costs one run per replica); a midpoint along nu uses the grid's k* columns at its own nu (three
// runs per replica, two at an end column). Boundaries then cross each grid edge between the last
// two points that disagree on it, and every crossing carries that bracket.
#pragma once
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "engine/params.hpp"
#include "engine/run.hpp"
#include "regime/classifier.hpp"

namespace regimemap::regime {

inline constexpr int kDefaultReplicas = 2, kMaxReplicas = 8;
// levels of refinement a map may ask for: 4 halve a grid spacing to 1/16
inline constexpr int kMaxRefineLevels = 4;

// The direction a refinement midpoint was added in: along a row (k*) or a column (nu or t*).
enum class Along { kstar, axis };
const char* along_name(Along a);  // "kstar", "axis"

// Which grid edges a map refines.
enum class RefineAlong { both, kstar, axis };
const char* refine_along_name(RefineAlong a);  // "both", "kstar", "axis"
std::optional<RefineAlong> refine_along_from_name(const std::string& name);
// k* ratio between a point and its neighbours when it has no grid neighbours (an interactive
// point, a single-column map): sqrt 10, DESIGN section 1
inline constexpr double kNeighbourRatio = 3.1622776601683795;

// The seed of replica r of a run with base seed `seed`: seed + r * 0x9E3779B97F4A7C15 (the odd
// 64-bit golden-ratio constant, so successive replicas' seeds are far apart and never collide for
// r < 2^63) modulo 2^63 (the seed range the parameters accept). Replica 0 is the seed itself, so
// its runs (and run keys) are those of an unreplicated request.
std::uint64_t replica_seed(std::uint64_t seed, int r);

// p at replica r's seed.
engine::RunParams replica_params(engine::RunParams p, int r);

struct MapSpec {
  engine::Mode mode = engine::Mode::volume;
  std::vector<double> values;  // nu (volume) or t* (stress) rows; sorted and deduplicated
  double kstar_min = 1e3, kstar_max = 1e7;
  int kstar_count = 9;             // log-spaced columns; 1: kstar_min = kstar_max
  double ratio = kNeighbourRatio;  // neighbour factor of a single-column map
  engine::RunParams base;          // every other run parameter (mu, eps, law, N, seed, ...)
  Thresholds thresholds;
  // every run at this many seeds (independent packings): replica 0 at base.seed, replica r at
  // replica_seed(base.seed, r); 1..kMaxReplicas
  int replicas = kDefaultReplicas;
  int refine_levels = 0;  // 0..kMaxRefineLevels (see the header comment)
  RefineAlong refine_along = RefineAlong::both;
};

// Throws engine::ParamError naming the field ("nu", "tstar", "kstar", "ratio", or a run
// parameter) for a spec that cannot be planned.
void validate(const MapSpec& spec);

// The k* columns: kstar_count values log-spaced from kstar_min to kstar_max, each snapped.
std::vector<double> kstar_columns(const MapSpec& spec);

// A computed grid value (k* r, a log-spaced column) rounded to 12 significant digits, so that
// the same point reached by different arithmetic (1e3 * sqrt(10) from classify, the column of
// 1e3:1e4:3 from map) has the same run key and shares cached runs.
double snap(double v);

struct MapPlan {
  std::vector<double> values, kstars;  // rows (sorted) and grid columns
  bool extended = false;               // single column: extra runs at k*/r and k* r
  int replicas = 1;
  // replica-major, then row-major; a row is [k*/r], grid columns..., [k* r]. Replica 0 comes
  // first and is the unreplicated map's list.
  std::vector<engine::RunParams> runs;
  // the run of row i at column j (-1 and kstars.size() address the extra runs if extended)
  std::size_t run_index(std::size_t row, int column, int replica = 0) const;
  std::size_t runs_per_row() const { return kstars.size() + (extended ? 2 : 0); }
};

// Validates the spec and lists the runs it needs.
MapPlan plan_map(const MapSpec& spec);

struct MapPoint {
  std::size_t row = 0, column = 0;
  double value = 0, kstar = 0;  // nu or t*, k*
  Classification classification;
};

using MapCoordinate = std::array<double, 2>;  // {nu or t*, k*}

// Where a boundary crosses a grid edge, and its bracket: the two nearest points on the edge
// that disagree (grid points, or midpoints a refinement added).
struct Bracket {
  Along along = Along::kstar;
  MapCoordinate lo{}, hi{};
};

struct Boundary {
  Regime a, b;  // a < b in enum order
  std::vector<std::vector<MapCoordinate>> polylines;
  // per polyline vertex: the bracket of an edge crossing; nullopt for a cell centre (a junction)
  std::vector<std::vector<std::optional<Bracket>>> brackets;
};

// A point a refinement added; value and k* are its coordinates, level 1 for the first
// midpoint of a grid edge. While its runs are pending it counts as failed (no crossings) but
// still occupies its place, so the same midpoint is never added twice.
struct RefinedPoint {
  Along along = Along::kstar;
  double value = 0, kstar = 0;
  int level = 1;
  Classification classification;
};

// A midpoint to add: its coordinates, level, and the k* of the runs that are its neighbours
// along k* (the bracket's two points along k*; the grid columns either side along nu, 0 where
// there is none).
struct Midpoint {
  Along along = Along::kstar;
  double value = 0, kstar = 0;
  int level = 1;
  double kstar_lower = 0, kstar_upper = 0;
};

struct FlowMap {
  MapSpec spec;
  std::vector<double> values, kstars;
  std::vector<MapPoint> points;       // row-major: points[row * kstars.size() + column]
  std::vector<RefinedPoint> refined;  // in the order they were added
  std::vector<Boundary> boundaries;
  const MapPoint& at(std::size_t row, std::size_t column) const {
    return points[row * kstars.size() + column];
  }
};

// The map from the summaries of plan.runs (same order). Throws std::invalid_argument if the
// count does not match.
FlowMap assemble_map(const MapSpec& spec, const MapPlan& plan,
                     const std::vector<engine::RunSummary>& summaries);

// The midpoints a map's refinement adds next (map.spec.refine_levels and refine_along): one for
// every pair of neighbouring classified points on a grid edge that disagree (different best
// regimes, or one uncertain) and whose midpoint would be at most refine_levels deep. Pure:
// the map is not changed.
std::vector<Midpoint> refinement_midpoints(const FlowMap& map);

// The runs of a midpoint, replica-major (replica r of each role at replica_seed), with their
// roles: "lower", "center", "upper" along k* ("lower"/"upper" absent at an end column).
struct RoleRun {
  engine::RunParams params;
  std::string role;
  int replica = 0;
};
std::vector<RoleRun> midpoint_runs(const MapSpec& spec, const Midpoint& m);

// The midpoint classified from the summaries of midpoint_runs (same order).
Classification classify_midpoint(const MapSpec& spec, const std::vector<RoleRun>& runs,
                                 const std::vector<engine::RunSummary>& summaries);

// Refines an assembled map in place until no midpoint is left to add, running each level's
// midpoints with `run` (summaries in the order of the parameters given), then finds the
// boundaries again. Returns the number of midpoints added.
using RunMany =
    std::function<std::vector<engine::RunSummary>(const std::vector<engine::RunParams>&)>;
std::size_t refine_map(FlowMap& map, const RunMany& run);

// Boundaries between the points of a map (already classified), refined points included.
std::vector<Boundary> find_boundaries(const FlowMap& map);

// Fraction (0..1) of the way from a to b, in ln k*, where the boundary between their regimes lies.
double boundary_fraction(const Classification& a, const Classification& b, const Thresholds& t);

}  // namespace regimemap::regime
