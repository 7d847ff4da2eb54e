#include "regime/flow_map.hpp"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <sstream>
#include <stdexcept>
#include <tuple>
#include <utility>

namespace regimemap::regime {

using engine::Mode;
using engine::ParamError;
using engine::RunParams;

namespace {

std::string num(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

std::vector<double> sorted_values(const MapSpec& s) {
  std::vector<double> v = s.values;
  std::sort(v.begin(), v.end());
  v.erase(std::unique(v.begin(), v.end()), v.end());
  return v;
}

RunParams params_at(const MapSpec& s, double value, double kstar) {
  RunParams p = s.base;
  p.mode = s.mode;
  if (s.mode == Mode::volume)
    p.nu = value;
  else
    p.tstar = value;
  p.kstar = kstar;
  return p;
}

}  // namespace

const char* along_name(Along a) {
  return a == Along::kstar ? "kstar" : "axis";
}

const char* refine_along_name(RefineAlong a) {
  switch (a) {
    case RefineAlong::kstar:
      return "kstar";
    case RefineAlong::axis:
      return "axis";
    case RefineAlong::both:
      break;
  }
  return "both";
}

std::optional<RefineAlong> refine_along_from_name(const std::string& name) {
  for (RefineAlong a : {RefineAlong::both, RefineAlong::kstar, RefineAlong::axis})
    if (name == refine_along_name(a)) return a;
  return std::nullopt;
}

std::uint64_t replica_seed(std::uint64_t seed, int r) {
  constexpr std::uint64_t kStride = 0x9E3779B97F4A7C15ull, kMask = (1ull << 63) - 1;
  return (seed + static_cast<std::uint64_t>(r) * kStride) & kMask;
}

engine::RunParams replica_params(engine::RunParams p, int r) {
  if (r != 0) p.seed = replica_seed(p.seed, r);
  return p;
}

double snap(double v) {
  if (!std::isfinite(v) || v == 0) return v;
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.12g", v);
  return std::strtod(buf, nullptr);
}

std::vector<double> kstar_columns(const MapSpec& s) {
  std::vector<double> k;
  if (s.kstar_count == 1) return {s.kstar_min};
  const double a = std::log(s.kstar_min), b = std::log(s.kstar_max);
  for (int j = 0; j < s.kstar_count; ++j) {
    if (j == 0)
      k.push_back(s.kstar_min);
    else if (j == s.kstar_count - 1)
      k.push_back(s.kstar_max);
    else
      k.push_back(snap(std::exp(a + (b - a) * j / (s.kstar_count - 1))));
  }
  return k;
}

void validate(const MapSpec& s) {
  const char* vfield = s.mode == Mode::volume ? "nu" : "tstar";
  if (s.values.empty()) throw ParamError(vfield, std::string(vfield) + " needs at least one value");
  if (!(s.kstar_min > 0) || !std::isfinite(s.kstar_min) || !(s.kstar_max > 0) ||
      !std::isfinite(s.kstar_max))
    throw ParamError(
        "kstar", "kstar range must be positive, got " + num(s.kstar_min) + ":" + num(s.kstar_max));
  if (s.kstar_count < 1 || s.kstar_count > 1000)
    throw ParamError("kstar",
                     "kstar count must be in [1, 1000], got " + std::to_string(s.kstar_count));
  if (s.kstar_count == 1 && s.kstar_min != s.kstar_max)
    throw ParamError("kstar", "a single k* column needs min = max, got " + num(s.kstar_min) + ":" +
                                  num(s.kstar_max));
  if (s.kstar_count > 1 && !(s.kstar_max > s.kstar_min))
    throw ParamError("kstar",
                     "kstar max must exceed min, got " + num(s.kstar_min) + ":" + num(s.kstar_max));
  if (s.replicas < 1 || s.replicas > kMaxReplicas)
    throw ParamError("replicas", "replicas must be an integer in [1, " +
                                     std::to_string(kMaxReplicas) + "], got " +
                                     std::to_string(s.replicas));
  if (s.kstar_count == 1 && (!(s.ratio > 1) || !std::isfinite(s.ratio)))
    throw ParamError("ratio", "ratio must be > 1, got " + num(s.ratio));
  if (s.refine_levels < 0 || s.refine_levels > kMaxRefineLevels)
    throw ParamError("refine.levels", "refine.levels must be an integer in [0, " +
                                          std::to_string(kMaxRefineLevels) + "], got " +
                                          std::to_string(s.refine_levels));
  const Thresholds& t = s.thresholds;
  if (!(t.inertial_slope < t.quasistatic_slope))
    throw ParamError("inertial_slope", "inertial_slope must be below quasistatic_slope");
  if (!(t.collisional_contact_time_ratio > 0))
    throw ParamError("collisional_contact_time_ratio", "must be > 0");
  if (!(t.relative_band > 0)) throw ParamError("relative_band", "must be > 0");
  if (!(t.uncertain_se >= 0)) throw ParamError("uncertain_se", "must be >= 0");
  // every run of the map must be valid; the first bad value names its field
  for (double v : s.values)
    for (double k : {s.kstar_min, s.kstar_max}) engine::validate(params_at(s, v, k));
}

std::size_t MapPlan::run_index(std::size_t row, int column, int replica) const {
  const int m = static_cast<int>(kstars.size());
  const int lo = extended ? -1 : 0, hi = extended ? m : m - 1;
  if (row >= values.size() || column < lo || column > hi || replica < 0 || replica >= replicas)
    throw std::out_of_range("MapPlan::run_index");
  return (static_cast<std::size_t>(replica) * values.size() + row) * runs_per_row() +
         static_cast<std::size_t>(column - lo);
}

MapPlan plan_map(const MapSpec& spec) {
  validate(spec);
  MapPlan plan;
  plan.values = sorted_values(spec);
  plan.kstars = kstar_columns(spec);
  plan.extended = plan.kstars.size() == 1;
  plan.replicas = spec.replicas;
  for (int r = 0; r < plan.replicas; ++r)
    for (double v : plan.values) {
      auto add = [&](double k) { plan.runs.push_back(replica_params(params_at(spec, v, k), r)); };
      if (plan.extended) add(snap(plan.kstars[0] / spec.ratio));
      for (double k : plan.kstars) add(k);
      if (plan.extended) add(snap(plan.kstars[0] * spec.ratio));
    }
  return plan;
}

FlowMap assemble_map(const MapSpec& spec, const MapPlan& plan,
                     const std::vector<engine::RunSummary>& summaries) {
  if (summaries.size() != plan.runs.size())
    throw std::invalid_argument("assemble_map: " + std::to_string(summaries.size()) +
                                " summaries for " + std::to_string(plan.runs.size()) + " runs");
  FlowMap map;
  map.spec = spec;
  map.spec.values = plan.values;
  map.values = plan.values;
  map.kstars = plan.kstars;
  const int m = static_cast<int>(plan.kstars.size());
  const int lo = plan.extended ? -1 : 0, hi = plan.extended ? m : m - 1;
  auto run = [&](std::size_t row, int col, int r = 0) -> const engine::RunSummary* {
    if (col < lo || col > hi) return nullptr;
    return &summaries[plan.run_index(row, col, r)];
  };
  auto more = [](std::vector<const engine::RunSummary*>& v, const engine::RunSummary* s) {
    if (s) v.push_back(s);
  };
  for (std::size_t i = 0; i < plan.values.size(); ++i)
    for (int j = 0; j < m; ++j) {
      Neighbourhood n;
      n.lower = run(i, j - 1);
      n.center = run(i, j);
      n.upper = run(i, j + 1);
      for (int r = 1; r < plan.replicas; ++r) {
        more(n.more.lower, run(i, j - 1, r));
        more(n.more.center, run(i, j, r));
        more(n.more.upper, run(i, j + 1, r));
      }
      if (spec.mode == Mode::stress) {
        if (i > 0) n.tstar_lower = run(i - 1, j);
        if (i + 1 < plan.values.size()) n.tstar_upper = run(i + 1, j);
        for (int r = 1; r < plan.replicas; ++r) {
          if (i > 0) more(n.more.tstar_lower, run(i - 1, j, r));
          if (i + 1 < plan.values.size()) more(n.more.tstar_upper, run(i + 1, j, r));
        }
      }
      MapPoint p;
      p.row = i;
      p.column = static_cast<std::size_t>(j);
      p.value = plan.values[i];
      p.kstar = plan.kstars[j];
      p.classification = classify(n, spec.thresholds);
      map.points.push_back(std::move(p));
    }
  map.boundaries = find_boundaries(map);
  return map;
}

namespace {

enum class Separator { slope, contact_time_ratio, nu_sensitivity, none };

// What separates two regimes along k*, and the threshold value on it.
std::pair<Separator, double> separator(Regime a, Regime b, const Classification& ca,
                                       const Classification& cb, const Thresholds& t) {
  if (is_inertial(a) && is_inertial(b))
    return {Separator::contact_time_ratio, std::log(t.collisional_contact_time_ratio)};
  const bool q = a == Regime::elastic_quasistatic || b == Regime::elastic_quasistatic;
  const bool i = is_inertial(a) || is_inertial(b);
  const bool slopes = ca.evidence.has_slope && cb.evidence.has_slope;
  if (q && ca.mode == Mode::stress) return {Separator::nu_sensitivity, t.nu_sensitivity};
  if (!slopes) return {Separator::none, 0};
  if (q && i) return {Separator::slope, 0.5 * (t.quasistatic_slope + t.inertial_slope)};
  if (q) return {Separator::slope, t.quasistatic_slope};
  return {Separator::slope, t.inertial_slope};
}

double separator_value(Separator s, const Classification& c) {
  switch (s) {
    case Separator::slope:
      return c.evidence.slope;
    case Separator::contact_time_ratio:
      return c.evidence.contact_time_ratio > 0 ? std::log(c.evidence.contact_time_ratio) : NAN;
    case Separator::nu_sensitivity:
      return std::abs(c.evidence.nu_sensitivity);
    case Separator::none:
      break;
  }
  return NAN;
}

}  // namespace

double boundary_fraction(const Classification& a, const Classification& b, const Thresholds& t) {
  const auto [sep, thr] = separator(a.best, b.best, a, b, t);
  if (sep == Separator::none) return 0.5;
  const double va = separator_value(sep, a), vb = separator_value(sep, b);
  if (!std::isfinite(va) || !std::isfinite(vb) || va == vb) return 0.5;
  const double f = (thr - va) / (vb - va);
  if (!(f >= 0 && f <= 1)) return 0.5;  // values do not bracket the threshold
  return f;
}

namespace {

using Pair = std::pair<Regime, Regime>;

Pair ordered(Regime a, Regime b) {
  return a < b ? Pair{a, b} : Pair{b, a};
}

bool same_coordinate(double a, double b) {
  return std::abs(a - b) <= 1e-9 * std::max(std::abs(a), std::abs(b));
}

// A point on a grid edge: one of its two grid ends or a refinement midpoint between them.
struct EdgePoint {
  double coord;  // ln k* along k*; nu (or ln t*) along the axis
  MapCoordinate at;
  int level;
  const Classification* c;
};

// The points on every grid edge, in order along it. Edge (i, j) along k* joins grid points
// (i, j) and (i, j + 1); along the axis (i, j) and (i + 1, j).
class Edges {
 public:
  explicit Edges(const FlowMap& m) : m_(m), rows_(m.values.size()), cols_(m.kstars.size()) {
    log_axis_ = m.spec.mode == Mode::stress;
    for (const RefinedPoint& r : m.refined) {
      if (r.along == Along::kstar) {
        const auto row = find_equal(m.values, r.value);
        const auto col = interval(m.kstars, r.kstar);
        if (row && col) at_[{Along::kstar, *row * cols_ + *col}].push_back(&r);
      } else {
        const auto col = find_equal(m.kstars, r.kstar);
        const auto row = interval(m.values, r.value);
        if (row && col) at_[{Along::axis, *row * cols_ + *col}].push_back(&r);
      }
    }
  }
  bool log_axis() const { return log_axis_; }

  // The edge's points in order (physical_only: failed and pending ones left out); empty when
  // the edge is outside the grid.
  std::vector<EdgePoint> points(Along along, std::size_t i, std::size_t j,
                                bool physical_only) const {
    std::vector<EdgePoint> out;
    const std::size_t i2 = along == Along::axis ? i + 1 : i, j2 = along == Along::kstar ? j + 1 : j;
    if (i2 >= rows_ || j2 >= cols_) return out;
    auto coord = [&](double value, double kstar) {
      if (along == Along::kstar) return std::log(kstar);
      return log_axis_ ? std::log(value) : value;
    };
    auto add = [&](double value, double kstar, int level, const Classification& c) {
      if (physical_only && !is_physical(c.best)) return;
      out.push_back({coord(value, kstar), {value, kstar}, level, &c});
    };
    const MapPoint& a = m_.at(i, j);
    const MapPoint& b = m_.at(i2, j2);
    add(m_.values[i], m_.kstars[j], 0, a.classification);
    if (auto it = at_.find({along, i * cols_ + j}); it != at_.end())
      for (const RefinedPoint* r : it->second) add(r->value, r->kstar, r->level, r->classification);
    add(m_.values[i2], m_.kstars[j2], 0, b.classification);
    std::stable_sort(out.begin(), out.end(),
                     [](const EdgePoint& x, const EdgePoint& y) { return x.coord < y.coord; });
    return out;
  }

 private:
  static std::optional<std::size_t> find_equal(const std::vector<double>& v, double x) {
    for (std::size_t i = 0; i < v.size(); ++i)
      if (same_coordinate(v[i], x)) return i;
    return std::nullopt;
  }
  // i with v[i] < x < v[i + 1] (v sorted)
  static std::optional<std::size_t> interval(const std::vector<double>& v, double x) {
    const auto it = std::upper_bound(v.begin(), v.end(), x);
    if (it == v.begin() || it == v.end()) return std::nullopt;
    const auto i = static_cast<std::size_t>(it - v.begin()) - 1;
    if (same_coordinate(v[i], x) || same_coordinate(v[i + 1], x)) return std::nullopt;
    return i;
  }

  const FlowMap& m_;
  std::size_t rows_, cols_;
  bool log_axis_ = false;
  std::map<std::pair<Along, std::size_t>, std::vector<const RefinedPoint*>> at_;
};

bool disagree(const Classification& a, const Classification& b) {
  return a.best != b.best || a.regime == Regime::uncertain || b.regime == Regime::uncertain;
}

// Where between x and y the refinement puts a midpoint along k*: halfway in the grid's column
// coordinate u (column index, fractional between columns), computed as kstar_columns computes a
// column, so that the midpoints of a 9-column map are the columns of the 17- and 33-column maps
// over the same range and share their runs.
double kstar_midpoint(const std::vector<double>& kstars, double x, double y) {
  const double a = std::log(kstars.front()), b = std::log(kstars.back());
  const double n = static_cast<double>(kstars.size() - 1);
  constexpr double kQuantum = 1 << (kMaxRefineLevels + 2);  // u is a multiple of 1/2^levels
  auto u = [&](double k) { return std::round((std::log(k) - a) / (b - a) * n * kQuantum); };
  const double mid = (u(x) + u(y)) / 2 / kQuantum;
  return snap(std::exp(a + (b - a) * mid / n));
}

}  // namespace

std::vector<Midpoint> refinement_midpoints(const FlowMap& map) {
  std::vector<Midpoint> out;
  const int levels = map.spec.refine_levels;
  if (levels <= 0 || map.points.size() != map.values.size() * map.kstars.size()) return out;
  const Edges edges(map);
  const std::size_t rows = map.values.size(), cols = map.kstars.size();
  const bool kstar = map.spec.refine_along != RefineAlong::axis;
  const bool axis = map.spec.refine_along != RefineAlong::kstar;
  for (std::size_t i = 0; i < rows; ++i)
    for (std::size_t j = 0; j < cols; ++j)
      for (Along along : {Along::kstar, Along::axis}) {
        if ((along == Along::kstar && !kstar) || (along == Along::axis && !axis)) continue;
        const std::vector<EdgePoint> seq = edges.points(along, i, j, false);
        for (std::size_t n = 0; n + 1 < seq.size(); ++n) {
          const EdgePoint &p = seq[n], &q = seq[n + 1];
          if (!is_physical(p.c->best) || !is_physical(q.c->best) || !disagree(*p.c, *q.c)) continue;
          Midpoint m;
          m.along = along;
          m.level = std::max(p.level, q.level) + 1;
          if (m.level > levels) continue;
          if (along == Along::kstar) {
            m.value = map.values[i];
            m.kstar = kstar_midpoint(map.kstars, p.at[1], q.at[1]);
            m.kstar_lower = p.at[1];
            m.kstar_upper = q.at[1];
          } else {
            m.value = edges.log_axis() ? snap(std::sqrt(p.at[0] * q.at[0]))
                                       : snap(0.5 * (p.at[0] + q.at[0]));
            m.kstar = map.kstars[j];
            if (cols == 1) {
              m.kstar_lower = snap(m.kstar / map.spec.ratio);
              m.kstar_upper = snap(m.kstar * map.spec.ratio);
            } else {
              m.kstar_lower = j > 0 ? map.kstars[j - 1] : 0;
              m.kstar_upper = j + 1 < cols ? map.kstars[j + 1] : 0;
            }
          }
          out.push_back(m);
        }
      }
  return out;
}

std::vector<RoleRun> midpoint_runs(const MapSpec& spec, const Midpoint& m) {
  std::vector<RoleRun> out;
  for (int r = 0; r < spec.replicas; ++r) {
    auto add = [&](double k, const char* role) {
      if (k > 0) out.push_back({replica_params(params_at(spec, m.value, k), r), role, r});
    };
    add(m.kstar_lower, "lower");
    add(m.kstar, "center");
    add(m.kstar_upper, "upper");
  }
  return out;
}

Classification classify_midpoint(const MapSpec& spec, const std::vector<RoleRun>& runs,
                                 const std::vector<engine::RunSummary>& summaries) {
  if (summaries.size() != runs.size())
    throw std::invalid_argument("classify_midpoint: " + std::to_string(summaries.size()) +
                                " summaries for " + std::to_string(runs.size()) + " runs");
  Neighbourhood n;
  for (std::size_t k = 0; k < runs.size(); ++k) {
    const engine::RunSummary* s = &summaries[k];
    const std::string& role = runs[k].role;
    if (runs[k].replica == 0) {
      (role == "lower" ? n.lower : role == "upper" ? n.upper : n.center) = s;
    } else {
      (role == "lower"   ? n.more.lower
       : role == "upper" ? n.more.upper
                         : n.more.center)
          .push_back(s);
    }
  }
  return classify(n, spec.thresholds);
}

std::size_t refine_map(FlowMap& map, const RunMany& run) {
  std::size_t added = 0;
  for (int pass = 0; pass <= kMaxRefineLevels * 2; ++pass) {
    const std::vector<Midpoint> mids = refinement_midpoints(map);
    if (mids.empty()) break;
    std::vector<std::vector<RoleRun>> runs;
    std::vector<engine::RunParams> all;
    for (const Midpoint& m : mids) {
      runs.push_back(midpoint_runs(map.spec, m));
      for (const RoleRun& r : runs.back()) all.push_back(r.params);
    }
    const std::vector<engine::RunSummary> summaries = run(all);
    if (summaries.size() != all.size())
      throw std::invalid_argument("refine_map: " + std::to_string(summaries.size()) +
                                  " summaries for " + std::to_string(all.size()) + " runs");
    std::size_t at = 0;
    for (std::size_t k = 0; k < mids.size(); ++k) {
      const std::vector<engine::RunSummary> mine(summaries.begin() + at,
                                                 summaries.begin() + at + runs[k].size());
      at += runs[k].size();
      RefinedPoint r;
      r.along = mids[k].along;
      r.value = mids[k].value;
      r.kstar = mids[k].kstar;
      r.level = mids[k].level;
      r.classification = classify_midpoint(map.spec, runs[k], mine);
      map.refined.push_back(std::move(r));
      ++added;
    }
  }
  map.boundaries = find_boundaries(map);
  return added;
}

namespace {

// A node of the boundary graph: an edge crossing (with its bracket) or a cell centre.
struct Node {
  MapCoordinate at;
  std::optional<Bracket> bracket;
};

struct PairGraph {
  std::vector<Node> nodes;
  // (kind, id) -> node; kind 0 crossing along k*, 1 crossing along the axis, 2 cell centre
  std::map<std::pair<int, long>, int> index;
  std::vector<std::pair<int, int>> segments;
  int node(int kind, long id, const Node& n) {
    auto [it, fresh] = index.emplace(std::make_pair(kind, id), static_cast<int>(nodes.size()));
    if (fresh) nodes.push_back(n);
    return it->second;
  }
};

// The graph's segments joined into polylines of node indices.
std::vector<std::vector<int>> chain(const PairGraph& g) {
  const int n = static_cast<int>(g.nodes.size());
  std::vector<std::vector<std::pair<int, int>>> adj(n);  // (neighbour, segment)
  for (int s = 0; s < static_cast<int>(g.segments.size()); ++s) {
    adj[g.segments[s].first].push_back({g.segments[s].second, s});
    adj[g.segments[s].second].push_back({g.segments[s].first, s});
  }
  std::vector<char> used(g.segments.size(), 0);
  std::vector<std::vector<int>> lines;
  auto walk = [&](int start) {
    for (auto [next0, seg0] : adj[start]) {
      if (used[seg0]) continue;
      std::vector<int> line{start};
      int cur = start, seg = seg0, next = next0;
      for (;;) {
        used[seg] = 1;
        line.push_back(next);
        cur = next;
        if (adj[cur].size() != 2) break;
        bool moved = false;
        for (auto [nn, ss] : adj[cur])
          if (!used[ss]) {
            seg = ss;
            next = nn;
            moved = true;
            break;
          }
        if (!moved) break;
      }
      lines.push_back(std::move(line));
    }
  };
  for (int v = 0; v < n; ++v)
    if (adj[v].size() != 2) walk(v);    // ends and junctions first
  for (int v = 0; v < n; ++v) walk(v);  // closed loops
  for (int v = 0; v < n; ++v)
    if (adj[v].empty()) lines.push_back({v});  // isolated crossings
  return lines;
}

struct Crossing {
  Pair pair;
  Node node;
};

}  // namespace

std::vector<Boundary> find_boundaries(const FlowMap& map) {
  const std::size_t rows = map.values.size(), cols = map.kstars.size();
  if (map.points.size() != rows * cols) return {};
  const Thresholds& t = map.spec.thresholds;
  const Edges edges(map);
  std::map<Pair, PairGraph> graphs;
  auto physical = [&](std::size_t i, std::size_t j) {
    return is_physical(map.at(i, j).classification.best);
  };

  // The crossings of edge (i, j): between neighbouring physical points on it that differ. Along
  // k* the crossing is placed by boundary_fraction between them; along the axis at their
  // midpoint (geometric for t*).
  auto crossings = [&](Along along, std::size_t i, std::size_t j) {
    std::vector<Crossing> out;
    const std::size_t i2 = along == Along::axis ? i + 1 : i, j2 = along == Along::kstar ? j + 1 : j;
    if (i2 >= rows || j2 >= cols || !physical(i, j) || !physical(i2, j2)) return out;
    const std::vector<EdgePoint> seq = edges.points(along, i, j, true);
    for (std::size_t n = 0; n + 1 < seq.size(); ++n) {
      const EdgePoint &p = seq[n], &q = seq[n + 1];
      if (p.c->best == q.c->best) continue;
      MapCoordinate at;
      if (along == Along::kstar) {
        const double f = boundary_fraction(*p.c, *q.c, t);
        at = {p.at[0], std::exp(p.coord + f * (q.coord - p.coord))};
      } else {
        at = {edges.log_axis() ? std::sqrt(p.at[0] * q.at[0]) : 0.5 * (p.at[0] + q.at[0]), p.at[1]};
      }
      out.push_back({ordered(p.c->best, q.c->best), {at, Bracket{along, p.at, q.at}}});
    }
    return out;
  };
  // every edge's crossings as graph nodes, computed once: (pair, node) per edge; node ids are
  // edge index * 64 + crossing index on the edge (at most 2^kMaxRefineLevels points)
  std::vector<std::vector<std::pair<Pair, int>>> edge_nodes(2 * rows * cols);
  auto nodes_of = [&](Along along, std::size_t i, std::size_t j) -> auto& {
    return edge_nodes[(along == Along::kstar ? 0 : rows * cols) + i * cols + j];
  };
  for (std::size_t i = 0; i < rows; ++i)
    for (std::size_t j = 0; j < cols; ++j)
      for (Along along : {Along::kstar, Along::axis}) {
        const std::vector<Crossing> cs = crossings(along, i, j);
        for (std::size_t n = 0; n < cs.size(); ++n) {
          const long id = static_cast<long>((i * cols + j) * 64 + n);
          nodes_of(along, i, j)
              .push_back({cs[n].pair,
                          graphs[cs[n].pair].node(along == Along::kstar ? 0 : 1, id, cs[n].node)});
        }
      }

  // join crossings cell by cell (the cell's edges in ring order)
  for (std::size_t i = 0; i + 1 < rows; ++i)
    for (std::size_t j = 0; j + 1 < cols; ++j) {
      if (!physical(i, j) || !physical(i, j + 1) || !physical(i + 1, j) || !physical(i + 1, j + 1))
        continue;
      std::map<Pair, std::vector<int>> in_cell;
      for (auto [along, ei, ej] :
           {std::tuple{Along::kstar, i, j}, std::tuple{Along::axis, i, j + 1},
            std::tuple{Along::kstar, i + 1, j}, std::tuple{Along::axis, i, j}})
        for (auto [p, node] : nodes_of(along, ei, ej)) in_cell[p].push_back(node);
      for (auto& [p, nodes] : in_cell) {
        PairGraph& g = graphs[p];
        if (nodes.size() == 2) {
          g.segments.push_back({nodes[0], nodes[1]});
          continue;
        }
        const double mid = edges.log_axis() ? std::sqrt(map.values[i] * map.values[i + 1])
                                            : 0.5 * (map.values[i] + map.values[i + 1]);
        const int c = g.node(2, static_cast<long>(i * cols + j),
                             {{mid, std::sqrt(map.kstars[j] * map.kstars[j + 1])}, std::nullopt});
        for (int v : nodes) g.segments.push_back({v, c});
      }
    }

  std::vector<Boundary> out;
  for (auto& [p, g] : graphs) {
    Boundary b{p.first, p.second, {}, {}};
    for (const std::vector<int>& line : chain(g)) {
      std::vector<MapCoordinate> at;
      std::vector<std::optional<Bracket>> br;
      for (int v : line) {
        at.push_back(g.nodes[v].at);
        br.push_back(g.nodes[v].bracket);
      }
      b.polylines.push_back(std::move(at));
      b.brackets.push_back(std::move(br));
    }
    out.push_back(std::move(b));
  }
  return out;
}

}  // namespace regimemap::regime
