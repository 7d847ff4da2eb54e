#include "server/requests.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdio>
#include <set>

#include "engine/param_table.hpp"
#include "engine/params.hpp"
#include "engine/run_cost.hpp"
#include "regime/flow_map.hpp"
#include "regime/regime_json.hpp"
#include "schema/canonical.hpp"

namespace regimemap::server {

using engine::ParamError;
using nlohmann::json;

json parse_request_json(const std::string& body) {
  if (body.empty())
    throw ApiError(400, "bad_json", "body", "the request body is empty; send a JSON object");
  json j;
  try {
    // every later step (validation paths, dump(), the destructor) costs at least the depth,
    // some of it per level: 100,000 levels crashed dump(), 64 KiB of them cost 10 s
    j = json::parse(body, [](int depth, json::parse_event_t ev, json&) {
      if (depth >= kMaxJsonDepth &&
          (ev == json::parse_event_t::object_start || ev == json::parse_event_t::array_start))
        throw ApiError(
            400, "bad_json", "body",
            "the request body nests deeper than " + std::to_string(kMaxJsonDepth) + " levels");
      return true;
    });
  } catch (const json::exception& e) {
    // e.g. "parse error at line 1, column 8: syntax error ... invalid literal"
    std::string what = e.what();
    const auto cut = what.find("] ");
    throw ApiError(400, "bad_json", "body",
                   "the request body is not valid JSON: " +
                       (cut == std::string::npos ? what : what.substr(cut + 2)));
  }
  if (!j.is_object()) throw ApiError(400, "bad_request", "body", "send a JSON object");
  return j;
}

schema::RunSpec run_spec(const engine::RunParams& p, const std::string& role,
                         const std::string& version) {
  // one estimator a thread: the collision integrals of a request's (eps, n) are computed once
  thread_local engine::RunCostEstimator estimate;
  const engine::RunCost c = estimate(p);
  return {schema::run_key(p, version),
          schema::canonical_params_string(p),
          p.kstar,
          role,
          c.steps,
          c.particle_steps,
          c.cpu_hours};
}

json request_cost(const std::vector<const schema::RunSpec*>& runs, double limit) {
  std::set<std::string> seen;
  double steps = 0, particle_steps = 0, cpu_hours = 0;
  const schema::RunSpec* dearest = nullptr;
  for (const schema::RunSpec* r : runs) {
    if (!seen.insert(r->key).second) continue;
    steps += r->steps;
    particle_steps += r->particle_steps;
    cpu_hours += r->cpu_hours;
    if (!dearest || !(r->cpu_hours <= dearest->cpu_hours)) dearest = r;
  }
  const double max_run = dearest ? dearest->cpu_hours : 0;
  if (dearest && (!(max_run <= limit) || !(dearest->steps <= engine::kMaxRunSteps))) {
    char b[700];
    std::snprintf(
        b, sizeof b,
        "the run at kstar = %.4g needs an estimated %.3g steps, %.3g particle-steps, %.3g "
        "CPU-hours (at %g ns per particle-step, up to its strain limit); this server runs at "
        "most %g CPU-hours per run (serve --max-run-cpu-hours) and no run more than %.0e steps. "
        "Ask for fewer particles or a lower max_strain, or, for stiff particles, the "
        "rate-independent limit: a smaller kstar where the flow is already quasistatic gives "
        "the same scaled stresses (docs/REGIMES.md, \"Stiff particles\")",
        dearest->kstar, dearest->steps, dearest->particle_steps, max_run,
        engine::kNsPerParticleStep, limit, engine::kMaxRunSteps);
    throw ApiError(422, "cost", "cost", b);
  }
  return {{"runs", seen.size()},
          {"steps", steps},
          {"particle_steps", particle_steps},
          {"cpu_hours", cpu_hours},
          {"max_run_cpu_hours", max_run},
          {"limit_run_cpu_hours", limit},
          {"ns_per_particle_step", engine::kNsPerParticleStep}};
}

namespace {

void check_numbers_in(const json& j, const std::string& where) {
  if (j.is_number_float() && !std::isfinite(j.get<double>()))
    throw ParamError(where, where + " must be a finite number");
  if (j.is_object())
    for (auto it = j.begin(); it != j.end(); ++it)
      check_numbers_in(it.value(), where.empty() ? it.key() : where + "." + it.key());
  if (j.is_array())
    for (std::size_t i = 0; i < j.size(); ++i)
      check_numbers_in(j[i], where + "[" + std::to_string(i) + "]");
}

std::string mode_of(const engine::RunParams& p) {
  return p.mode == engine::Mode::volume ? "volume" : "stress";
}

// A point whose runs are the given parameter sets (centre at index c).
schema::PointSpec point_of(const std::vector<engine::RunParams>& ps, std::size_t c,
                           const std::vector<std::string>& roles, const std::string& version) {
  schema::PointSpec s;
  for (std::size_t i = 0; i < ps.size(); ++i) s.runs.push_back(run_spec(ps[i], roles[i], version));
  s.key = schema::point_key(s.runs);
  s.mode = mode_of(ps[c]);
  s.params_json = schema::canonical_params_string(ps[c]);
  s.kstar = ps[c].kstar;
  return s;
}

// The request's "replicas" (removed from body): an integer in [1, kMaxReplicas], default
// kDefaultReplicas.
int take_replicas(json& body) {
  if (!body.is_object() || !body.contains("replicas")) return regime::kDefaultReplicas;
  const json v = body["replicas"];
  const std::string range = "[1, " + std::to_string(regime::kMaxReplicas) + "]";
  if (!v.is_number() || v.get<double>() != std::floor(v.get<double>()) || v.get<double>() < 1 ||
      v.get<double>() > regime::kMaxReplicas)
    throw ParamError("replicas", "replicas must be an integer in " + range + ", got " + v.dump());
  body.erase("replicas");
  return static_cast<int>(v.get<double>());
}

// The request's "refine" (removed from body): {"levels": 0..kMaxRefineLevels, "along":
// "both" | "kstar" | "axis"}; absent: no refinement.
std::pair<int, regime::RefineAlong> take_refine(json& body) {
  if (!body.contains("refine")) return {0, regime::RefineAlong::both};
  const json r = body["refine"];
  body.erase("refine");
  const std::string range = "[0, " + std::to_string(regime::kMaxRefineLevels) + "]";
  if (!r.is_object())
    throw ParamError("refine",
                     "refine must be an object {\"levels\": L, \"along\": "
                     "\"both\" | \"kstar\" | \"axis\"}, got " +
                         r.dump());
  for (auto it = r.begin(); it != r.end(); ++it)
    if (it.key() != "levels" && it.key() != "along")
      throw ParamError("refine." + it.key(), "unknown field 'refine." + it.key() + "'");
  if (!r.contains("levels")) throw ParamError("refine.levels", "refine.levels is required");
  const json& l = r["levels"];
  if (!l.is_number() || l.get<double>() != std::floor(l.get<double>()) || l.get<double>() < 0 ||
      l.get<double>() > regime::kMaxRefineLevels)
    throw ParamError("refine.levels",
                     "refine.levels must be an integer in " + range + ", got " + l.dump());
  regime::RefineAlong along = regime::RefineAlong::both;
  if (r.contains("along")) {
    const auto a = r["along"].is_string()
                       ? regime::refine_along_from_name(r["along"].get<std::string>())
                       : std::nullopt;
    if (!a)
      throw ParamError("refine.along",
                       "refine.along must be both, kstar or axis, got " + r["along"].dump());
    along = *a;
  }
  return {static_cast<int>(l.get<double>()), along};
}

// The most points a map can have after refinement: every grid edge filled to 2^levels - 1
// midpoints (those along nu cost three runs, along k* one).
long long refined_points_bound(int rows, int cols, int levels, regime::RefineAlong along) {
  const long long per_edge = (1LL << levels) - 1;
  long long edges = 0;
  if (along != regime::RefineAlong::axis) edges += static_cast<long long>(rows) * (cols - 1);
  if (along != regime::RefineAlong::kstar) edges += static_cast<long long>(rows - 1) * cols;
  return static_cast<long long>(rows) * cols + edges * per_edge;
}

// A run's parameters from the map request's own fields with the row value and k* set
// (params_from_json validates; a bad row value names axis[row]).
engine::RunParams params_at(const json& base, const std::string& axis, double value, double kstar,
                            const std::string& row_field) {
  json j = base;
  j[axis] = value;
  j["kstar"] = kstar;
  try {
    return schema::params_from_json(j);
  } catch (const ParamError& e) {
    if (e.field == axis) throw ParamError(row_field, row_field + ": " + e.what());
    if (e.field == "kstar") throw ParamError("kstar", std::string("kstar: ") + e.what());
    throw;
  }
}

}  // namespace

void check_request_numbers(const json& body) {
  check_numbers_in(body, "");
  if (!body.is_object()) return;
  for (const char* f : {"particles", "min_blocks", "threads"}) {
    if (!body.contains(f) || !body[f].is_number()) continue;
    const double v = body[f].get<double>();
    if (v < INT_MIN || v > INT_MAX)
      throw ParamError(f, std::string(f) + " is out of range, got " + body[f].dump());
  }
  if (body.contains("seed") && body["seed"].is_number_float()) {
    const double v = body["seed"].get<double>();
    if (v < 0 || v >= 9.2e18)
      throw ParamError("seed", "seed must be in [0, 2^63), got " + body["seed"].dump());
  }
}

schema::PointSpec point_from_request(const json& request, const std::string& version) {
  check_request_numbers(request);
  json body = request;
  const int replicas = take_replicas(body);
  const engine::RunParams p = schema::params_from_json(body);
  engine::RunParams lo = p, hi = p;
  lo.kstar = regime::snap(p.kstar / regime::kNeighbourRatio);
  hi.kstar = regime::snap(p.kstar * regime::kNeighbourRatio);
  engine::validate(lo);
  engine::validate(hi);
  // replica-major: replica 0 (the request's seed) first, then replica_seed(seed, r)
  std::vector<engine::RunParams> ps;
  std::vector<std::string> roles;
  for (int r = 0; r < replicas; ++r)
    for (const engine::RunParams& q : {lo, p, hi}) ps.push_back(regime::replica_params(q, r));
  for (int r = 0; r < replicas; ++r) roles.insert(roles.end(), {"lower", "center", "upper"});
  return point_of(ps, 1, roles, version);
}

RunsRequest runs_from_request(const json& body, const std::string& version) {
  if (!body.is_object()) throw ParamError("body", "body must be a JSON object");
  for (auto it = body.begin(); it != body.end(); ++it)
    if (it.key() != "runs" && it.key() != "priority")
      throw ParamError(it.key(), "unknown field '" + it.key() + "' (fields: runs, priority)");
  RunsRequest out;
  if (body.contains("priority")) {
    const json& p = body["priority"];
    static const std::pair<const char*, schema::Priority> names[] = {
        {"map", schema::Priority::map},
        {"calibration", schema::Priority::calibration},
        {"point", schema::Priority::point}};
    const auto* hit = std::find_if(std::begin(names), std::end(names), [&](const auto& n) {
      return p.is_string() && p.get<std::string>() == n.first;
    });
    if (hit == std::end(names))
      throw ParamError("priority", "priority must be map, calibration or point, got " + p.dump());
    out.priority = hit->second;
  }
  if (!body.contains("runs") || !body["runs"].is_array() || body["runs"].empty() ||
      body["runs"].size() > kMaxRunsPerRequest)
    throw ParamError("runs", "runs must be an array of 1 to " + std::to_string(kMaxRunsPerRequest) +
                                 " objects of run parameters");
  const json& runs = body["runs"];
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const std::string at = "runs[" + std::to_string(i) + "]";
    try {
      if (!runs[i].is_object()) throw ParamError("", "must be an object of run parameters");
      check_request_numbers(runs[i]);
      out.runs.push_back(run_spec(schema::params_from_json(runs[i]), "run", version));
    } catch (const ParamError& e) {
      throw ParamError(e.field.empty() ? at : at + "." + e.field, at + ": " + e.what());
    }
  }
  return out;
}

schema::MapSpec map_from_request(const json& request, const std::string& version,
                                 const MapLimits& limits) {
  if (!request.is_object()) throw ParamError("body", "request body must be a JSON object");
  check_request_numbers(request);
  json body = request;
  const int replicas = take_replicas(body);
  const auto [refine_levels, refine_along] = take_refine(body);
  std::string mode = "volume";
  if (body.contains("mode")) {
    if (!body["mode"].is_string())
      throw ParamError("mode", "mode must be a string, got " + body["mode"].dump());
    mode = body["mode"].get<std::string>();
  }
  engine::mode_named(mode);  // the table's names, or 400 naming mode
  const std::string axis = mode == "volume" ? "nu" : "tstar";
  const std::string other = mode == "volume" ? "tstar" : "nu";
  if (body.contains(other))
    throw ParamError(other, other + " is not used in " + mode + " mode; give " + axis + ": [...]");
  if (!body.contains(axis))
    throw ParamError(axis, axis + " is required in " + mode + " mode: an array of values");
  const json& av = body[axis];
  if (!av.is_array() || av.empty())
    throw ParamError(axis, axis + " must be a non-empty array of numbers, got " + av.dump());
  if (static_cast<int>(av.size()) > limits.max_rows)
    throw ParamError(axis, axis + " has " + std::to_string(av.size()) + " values; at most " +
                               std::to_string(limits.max_rows));
  for (std::size_t i = 0; i < av.size(); ++i)
    if (!av[i].is_number())
      throw ParamError(axis + "[" + std::to_string(i) + "]",
                       axis + "[" + std::to_string(i) + "] must be a number, got " + av[i].dump());

  if (!body.contains("kstar")) throw ParamError("kstar", "kstar is required: {min, max, count}");
  const json& ks = body["kstar"];
  if (!ks.is_object())
    throw ParamError("kstar", "kstar must be an object {min, max, count}, got " + ks.dump());
  for (auto it = ks.begin(); it != ks.end(); ++it)
    if (it.key() != "min" && it.key() != "max" && it.key() != "count")
      throw ParamError("kstar." + it.key(), "unknown field 'kstar." + it.key() + "'");
  for (const char* f : {"min", "max", "count"}) {
    if (!ks.contains(f))
      throw ParamError(std::string("kstar.") + f, std::string("kstar.") + f + " is required");
    if (!ks[f].is_number())
      throw ParamError(std::string("kstar.") + f,
                       std::string("kstar.") + f + " must be a number, got " + ks[f].dump());
  }
  const double kmin = ks["min"].get<double>(), kmax = ks["max"].get<double>();
  const double cnt = ks["count"].get<double>();
  if (!(kmin > 0)) throw ParamError("kstar.min", "kstar.min must be > 0, got " + ks["min"].dump());
  if (!(kmax > kmin))
    throw ParamError("kstar.max",
                     "kstar.max must be greater than kstar.min, got " + ks["max"].dump());
  if (cnt != std::floor(cnt) || cnt < 2 || cnt > limits.max_cols)
    throw ParamError("kstar.count", "kstar.count must be an integer in [2, " +
                                        std::to_string(limits.max_cols) + "], got " +
                                        ks["count"].dump());
  const int cols = static_cast<int>(cnt);
  const int rows = static_cast<int>(av.size());
  if (rows * cols > limits.max_points)
    throw ApiError(422, "map_too_large", "kstar.count",
                   "the map has " + std::to_string(rows * cols) + " points; at most " +
                       std::to_string(limits.max_points));

  if (refine_levels > 0 &&
      refined_points_bound(rows, cols, refine_levels, refine_along) > limits.max_points)
    throw ApiError(
        422, "map_too_large", "refine.levels",
        "refined to " + std::to_string(refine_levels) + " levels the map can reach " +
            std::to_string(refined_points_bound(rows, cols, refine_levels, refine_along)) +
            " points; at most " + std::to_string(limits.max_points));

  schema::MapSpec m;
  m.mode = mode;
  m.axis = axis;
  {  // the columns of the regime planner, so a map asked of the CLI shares these runs
    regime::MapSpec grid;
    grid.kstar_min = kmin;
    grid.kstar_max = kmax;
    grid.kstar_count = cols;
    m.kstar_values = regime::kstar_columns(grid);
  }
  for (const json& v : av) m.axis_values.push_back(v.get<double>());

  // every grid point's parameters, validated like a point request
  json base = body;
  base.erase(axis);
  base.erase("kstar");
  std::vector<std::vector<engine::RunParams>> grid(rows);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c)
      grid[r].push_back(params_at(base, axis, m.axis_values[r], m.kstar_values[c],
                                  axis + "[" + std::to_string(r) + "]"));
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      std::vector<engine::RunParams> ps;
      std::vector<std::string> roles;
      const std::size_t centre = c > 0 ? 1 : 0;  // replica 0's centre
      for (int rep = 0; rep < replicas; ++rep) {
        if (c > 0) {
          ps.push_back(regime::replica_params(grid[r][c - 1], rep));
          roles.push_back("lower");
        }
        ps.push_back(regime::replica_params(grid[r][c], rep));
        roles.push_back("center");
        if (c + 1 < cols) {
          ps.push_back(regime::replica_params(grid[r][c + 1], rep));
          roles.push_back("upper");
        }
      }
      m.points.push_back(point_of(ps, centre, roles, version));
    }
  }
  json accepted = body;
  accepted["mode"] = mode;
  accepted["replicas"] = replicas;
  if (refine_levels > 0)
    accepted["refine"] = {{"levels", refine_levels},
                          {"along", regime::refine_along_name(refine_along)}};
  m.request_json = accepted.dump();
  return m;
}

regime::StoredMap stored_map(const schema::MapRecord& m) {
  regime::StoredMap sm;
  sm.mode = m.mode;
  sm.axis_values = m.axis_values;
  sm.kstar_values = m.kstar_values;
  const json refine = m.request.is_object() ? m.request.value("refine", json::object()) : json();
  if (refine.is_object()) {
    sm.refine_levels = refine.value("levels", 0);
    sm.refine_along = regime::refine_along_from_name(refine.value("along", "both"))
                          .value_or(regime::RefineAlong::both);
  }
  sm.points.reserve(m.points.size());
  for (const auto& p : m.points)
    sm.points.push_back({p.row, p.col, p.status, p.regime, p.evidence, p.candidates});
  for (const auto& r : m.refined) {
    regime::StoredRefinedPoint q;
    static_cast<regime::StoredMapPoint&>(q) = {r.row,    r.col,      r.status,
                                               r.regime, r.evidence, r.candidates};
    q.along = r.along == "axis" ? regime::Along::axis : regime::Along::kstar;
    q.value = r.value;
    q.kstar = r.kstar;
    q.level = r.level;
    sm.refined.push_back(std::move(q));
  }
  return sm;
}

engine::RunParams map_run_settings(const schema::MapRecord& m) {
  // the request's run parameters only (a rheology sweep's request also has its kind and I range)
  json base = json::object();
  const std::set<std::string> fields = schema::run_param_fields();
  for (auto it = m.request.begin(); it != m.request.end(); ++it)
    if (fields.count(it.key()) && it.key() != "nu" && it.key() != "tstar" && it.key() != "kstar")
      base[it.key()] = it.value();
  return params_at(base, m.axis, m.axis_values.at(0), m.kstar_values.at(0), m.axis);
}

std::vector<schema::RefinedPointSpec> refinement_points(const schema::MapRecord& m,
                                                        const std::string& version) {
  std::vector<schema::RefinedPointSpec> out;
  const json& req = m.request;
  const regime::StoredMap sm = stored_map(m);
  if (sm.refine_levels <= 0 || m.axis_values.empty() || m.kstar_values.empty()) return out;
  const regime::FlowMap fm = regime::stored_flow_map(sm);
  const std::vector<regime::Midpoint> mids = regime::refinement_midpoints(fm);
  if (mids.empty()) return out;
  // the runs' parameters as the grid's: the request's own fields at the midpoint's coordinates
  regime::MapSpec spec;
  spec.mode = m.mode == "stress" ? engine::Mode::stress : engine::Mode::volume;
  spec.base = map_run_settings(m);
  spec.replicas = req.value("replicas", regime::kDefaultReplicas);
  for (const regime::Midpoint& mp : mids) {
    const std::vector<regime::RoleRun> runs = regime::midpoint_runs(spec, mp);
    std::vector<engine::RunParams> ps;
    std::vector<std::string> roles;
    std::size_t centre = 0;
    for (std::size_t k = 0; k < runs.size(); ++k) {
      if (runs[k].replica == 0 && runs[k].role == "center") centre = k;
      ps.push_back(runs[k].params);
      roles.push_back(runs[k].role);
    }
    schema::RefinedPointSpec r;
    r.point = point_of(ps, centre, roles, version);
    r.along = regime::along_name(mp.along);
    r.value = mp.value;
    r.kstar = mp.kstar;
    r.level = mp.level;
    out.push_back(std::move(r));
  }
  return out;
}

}  // namespace regimemap::server
