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
#pragma once
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "engine/params.hpp"
#include "engine/run.hpp"
#include "regime/classifier.hpp"

namespace regimemap::regime {

inline constexpr int kDefaultReplicas = 2, kMaxReplicas = 8;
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

struct Boundary {
  Regime a, b;  // a < b in enum order
  std::vector<std::vector<MapCoordinate>> polylines;
};

struct FlowMap {
  MapSpec spec;
  std::vector<double> values, kstars;
  std::vector<MapPoint> points;  // row-major: points[row * kstars.size() + column]
  std::vector<Boundary> boundaries;
  const MapPoint& at(std::size_t row, std::size_t column) const {
    return points[row * kstars.size() + column];
  }
};

// The map from the summaries of plan.runs (same order). Throws std::invalid_argument if the
// count does not match.
FlowMap assemble_map(const MapSpec& spec, const MapPlan& plan,
                     const std::vector<engine::RunSummary>& summaries);

// Boundaries between the points of a map (already classified).
std::vector<Boundary> find_boundaries(const FlowMap& map);

// Fraction (0..1) of the way from a to b, in ln k*, where the boundary between their regimes lies.
double boundary_fraction(const Classification& a, const Classification& b, const Thresholds& t);

}  // namespace regimemap::regime
