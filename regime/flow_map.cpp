#include "regime/flow_map.hpp"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <sstream>
#include <stdexcept>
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

// A node of the boundary graph: an edge crossing or a cell centre.
struct Node {
  MapCoordinate at;
};

using Pair = std::pair<Regime, Regime>;

Pair ordered(Regime a, Regime b) {
  return a < b ? Pair{a, b} : Pair{b, a};
}

struct PairGraph {
  std::vector<Node> nodes;
  std::map<std::pair<int, long>, int> index;  // (kind, id) -> node; kind 0 h-edge, 1 v-edge, 2 cell
  std::vector<std::pair<int, int>> segments;
  int node(int kind, long id, MapCoordinate at) {
    auto [it, fresh] = index.emplace(std::make_pair(kind, id), static_cast<int>(nodes.size()));
    if (fresh) nodes.push_back({at});
    return it->second;
  }
};

std::vector<std::vector<MapCoordinate>> chain(const PairGraph& g) {
  const int n = static_cast<int>(g.nodes.size());
  std::vector<std::vector<std::pair<int, int>>> adj(n);  // (neighbour, segment)
  for (int s = 0; s < static_cast<int>(g.segments.size()); ++s) {
    adj[g.segments[s].first].push_back({g.segments[s].second, s});
    adj[g.segments[s].second].push_back({g.segments[s].first, s});
  }
  std::vector<char> used(g.segments.size(), 0);
  std::vector<std::vector<MapCoordinate>> lines;
  auto walk = [&](int start) {
    for (auto [next0, seg0] : adj[start]) {
      if (used[seg0]) continue;
      std::vector<MapCoordinate> line{g.nodes[start].at};
      int cur = start, seg = seg0, next = next0;
      for (;;) {
        used[seg] = 1;
        line.push_back(g.nodes[next].at);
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
    if (adj[v].empty()) lines.push_back({g.nodes[v].at});  // isolated crossings
  return lines;
}

}  // namespace

std::vector<Boundary> find_boundaries(const FlowMap& map) {
  const std::size_t rows = map.values.size(), cols = map.kstars.size();
  const Thresholds& t = map.spec.thresholds;
  const bool log_rows = map.spec.mode == Mode::stress;
  std::map<Pair, PairGraph> graphs;
  auto best = [&](std::size_t i, std::size_t j) { return map.at(i, j).classification.best; };
  auto physical = [&](std::size_t i, std::size_t j) { return is_physical(best(i, j)); };

  // crossings: along k* (kind 0, between (i,j) and (i,j+1)); along nu (kind 1, (i,j)-(i+1,j))
  auto h_id = [&](std::size_t i, std::size_t j) { return static_cast<long>(i * cols + j); };
  auto v_id = h_id;
  auto h_cross = [&](std::size_t i, std::size_t j) -> std::pair<bool, Pair> {
    if (j + 1 >= cols || !physical(i, j) || !physical(i, j + 1) || best(i, j) == best(i, j + 1))
      return {false, {}};
    return {true, ordered(best(i, j), best(i, j + 1))};
  };
  auto v_cross = [&](std::size_t i, std::size_t j) -> std::pair<bool, Pair> {
    if (i + 1 >= rows || !physical(i, j) || !physical(i + 1, j) || best(i, j) == best(i + 1, j))
      return {false, {}};
    return {true, ordered(best(i, j), best(i + 1, j))};
  };
  auto row_mid = [&](std::size_t i) {
    return log_rows ? std::sqrt(map.values[i] * map.values[i + 1])
                    : 0.5 * (map.values[i] + map.values[i + 1]);
  };
  auto h_node = [&](std::size_t i, std::size_t j, const Pair& p) {
    const Classification& a = map.at(i, j).classification;
    const Classification& b = map.at(i, j + 1).classification;
    const double f = boundary_fraction(a, b, t);
    const double lk = std::log(map.kstars[j]) + f * std::log(map.kstars[j + 1] / map.kstars[j]);
    return graphs[p].node(0, h_id(i, j), {map.values[i], std::exp(lk)});
  };
  auto v_node = [&](std::size_t i, std::size_t j, const Pair& p) {
    return graphs[p].node(1, v_id(i, j), {row_mid(i), map.kstars[j]});
  };
  for (std::size_t i = 0; i < rows; ++i)
    for (std::size_t j = 0; j < cols; ++j) {
      if (auto [ok, p] = h_cross(i, j); ok) h_node(i, j, p);
      if (auto [ok, p] = v_cross(i, j); ok) v_node(i, j, p);
    }

  // join crossings cell by cell
  for (std::size_t i = 0; i + 1 < rows; ++i)
    for (std::size_t j = 0; j + 1 < cols; ++j) {
      if (!physical(i, j) || !physical(i, j + 1) || !physical(i + 1, j) || !physical(i + 1, j + 1))
        continue;
      std::map<Pair, std::vector<int>> in_cell;
      if (auto [ok, p] = h_cross(i, j); ok) in_cell[p].push_back(h_node(i, j, p));
      if (auto [ok, p] = v_cross(i, j + 1); ok) in_cell[p].push_back(v_node(i, j + 1, p));
      if (auto [ok, p] = h_cross(i + 1, j); ok) in_cell[p].push_back(h_node(i + 1, j, p));
      if (auto [ok, p] = v_cross(i, j); ok) in_cell[p].push_back(v_node(i, j, p));
      for (auto& [p, nodes] : in_cell) {
        PairGraph& g = graphs[p];
        if (nodes.size() == 2) {
          g.segments.push_back({nodes[0], nodes[1]});
          continue;
        }
        const int c = g.node(2, static_cast<long>(i * cols + j),
                             {row_mid(i), std::sqrt(map.kstars[j] * map.kstars[j + 1])});
        for (int v : nodes) g.segments.push_back({v, c});
      }
    }

  std::vector<Boundary> out;
  for (auto& [p, g] : graphs) {
    Boundary b{p.first, p.second, chain(g)};
    out.push_back(std::move(b));
  }
  return out;
}

}  // namespace regimemap::regime
