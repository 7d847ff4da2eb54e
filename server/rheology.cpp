#include "server/rheology.hpp"

#include <cmath>

#include "engine/params.hpp"
#include "io/summary_json.hpp"
#include "regime/regime_json.hpp"
#include "regime/rheology.hpp"
#include "schema/canonical.hpp"
#include "server/requests.hpp"

namespace regimemap::server {

using engine::ParamError;
using nlohmann::json;

namespace {

// {min, max, count} of a sweep field; count 1 needs min = max
void take_range(const json& r, const std::string& field, regime::RheologySpec& spec,
                const MapLimits& limits) {
  if (!r.is_object())
    throw ParamError(field, field + " must be an object {min, max, count}, got " + r.dump());
  for (auto it = r.begin(); it != r.end(); ++it)
    if (it.key() != "min" && it.key() != "max" && it.key() != "count")
      throw ParamError(field + "." + it.key(), "unknown field '" + field + "." + it.key() + "'");
  for (const char* f : {"min", "max", "count"})
    if (!r.contains(f) || !r[f].is_number())
      throw ParamError(field + "." + f, field + "." + f + " is required, a number");
  spec.lo = r["min"].get<double>();
  spec.hi = r["max"].get<double>();
  const double c = r["count"].get<double>();
  if (!(spec.lo > 0))
    throw ParamError(field + ".min", field + ".min must be > 0, got " + r["min"].dump());
  if (!(spec.hi >= spec.lo))
    throw ParamError(field + ".max",
                     field + ".max must be >= " + field + ".min, got " + r["max"].dump());
  if (c != std::floor(c) || c < 1 || c > limits.max_cols)
    throw ParamError(field + ".count", field + ".count must be an integer in [1, " +
                                           std::to_string(limits.max_cols) + "], got " +
                                           r["count"].dump());
  spec.count = static_cast<int>(c);
  if ((spec.count == 1) != (spec.lo == spec.hi))
    throw ParamError(field + ".count", field + ".count must be 1 exactly when min = max");
  if (field == "inertial" && spec.hi > 10)
    throw ParamError("inertial.max", "inertial.max must be <= 10, got " + r["max"].dump());
}

// what a stored rheology or stress map was asked for, from its accepted request
regime::RheologySpec spec_of(const schema::MapRecord& m, double tstar,
                             const engine::RunParams& base) {
  regime::RheologySpec s;
  s.tstar = tstar;
  s.base = base;
  s.replicas = m.request.value("replicas", regime::kDefaultReplicas);
  const json& rq = m.request;
  const bool by_i = rq.contains("inertial") && rq["inertial"].is_object();
  s.by_inertial_number = by_i;
  const json& r = by_i ? rq["inertial"] : rq.value("kstar", json::object());
  if (r.is_object()) {
    s.lo = r.value("min", 0.0);
    s.hi = r.value("max", 0.0);
    s.count = r.value("count", 0);
  }
  return s;
}

}  // namespace

schema::MapSpec rheology_from_request(const json& request, const std::string& version,
                                      const MapLimits& limits) {
  if (!request.is_object()) throw ParamError("body", "request body must be a JSON object");
  check_request_numbers(request);
  json body = request;
  regime::RheologySpec spec;
  if (body.contains("replicas")) {
    const json& v = body["replicas"];
    if (!v.is_number() || v.get<double>() != std::floor(v.get<double>()) || v.get<double>() < 1 ||
        v.get<double>() > regime::kMaxReplicas)
      throw ParamError("replicas", "replicas must be an integer in [1, " +
                                       std::to_string(regime::kMaxReplicas) + "], got " + v.dump());
    spec.replicas = static_cast<int>(v.get<double>());
    body.erase("replicas");
  }
  if (body.contains("mode") && body["mode"] != "stress")
    throw ParamError("mode", "rheology runs in stress mode only; mode must be \"stress\"");
  if (body.contains("nu")) throw ParamError("nu", "nu is not used: rheology holds tstar fixed");
  if (!body.contains("tstar") || !body["tstar"].is_number())
    throw ParamError("tstar", "tstar is required, a number in (0, 0.05]");
  spec.tstar = body["tstar"].get<double>();
  const bool by_i = body.contains("inertial"), by_k = body.contains("kstar");
  if (by_i == by_k)
    throw ParamError("inertial",
                     "give one sweep: inertial {min, max, count} or kstar {min, max, count}");
  spec.by_inertial_number = by_i;
  take_range(by_i ? body["inertial"] : body["kstar"], by_i ? "inertial" : "kstar", spec, limits);
  // every other field is a run parameter, validated as a point's
  json run = body;
  run.erase("inertial");
  run["mode"] = "stress";
  run["kstar"] = 1e5;  // a placeholder: the sweep sets each column's
  spec.base = schema::params_from_json(run);
  const regime::MapPlan plan = regime::plan_rheology(spec);  // names tstar, inertial, kstar
  for (const engine::RunParams& p : plan.runs) {
    try {
      engine::validate(p);
    } catch (const ParamError& e) {
      throw ParamError(by_i ? "inertial" : "kstar",
                       std::string(by_i ? "inertial" : "kstar") + ": a column's run: " + e.what());
    }
  }
  // the map: one row (t*), the plan's columns; each point is its column's replicas with the
  // neighbouring columns as its k* neighbours (as in a map, so points are classified; a
  // single level has none and no extra runs)
  schema::MapSpec m;
  m.mode = "stress";
  m.axis = "tstar";
  m.axis_values = {spec.tstar};
  m.kstar_values = plan.kstars;
  const int cols = static_cast<int>(plan.kstars.size());
  for (int c = 0; c < cols; ++c) {
    schema::PointSpec pt;
    for (int r = 0; r < plan.replicas; ++r)
      for (int d : {-1, 0, 1}) {
        if (c + d < 0 || c + d >= cols) continue;
        const engine::RunParams& p = plan.runs[plan.run_index(0, c + d, r)];
        pt.runs.push_back(run_spec(p, d < 0 ? "lower" : d > 0 ? "upper" : "center", version));
      }
    pt.key = schema::point_key(pt.runs);
    pt.mode = "stress";
    pt.params_json = schema::canonical_params_string(plan.runs[plan.run_index(0, c, 0)]);
    pt.kstar = plan.kstars[c];
    m.points.push_back(std::move(pt));
  }
  json accepted = request;
  accepted["mode"] = "stress";
  accepted["replicas"] = spec.replicas;
  accepted["kind"] = "rheology";
  m.request_json = accepted.dump();
  return m;
}

std::optional<json> stored_rheology(schema::Store& store, long long map_id) {
  const std::optional<schema::MapRecord> m = store.map(map_id);
  if (!m) return std::nullopt;
  if (m->mode != "stress")
    throw ApiError(422, "not_stress_mode", "id",
                   "map " + std::to_string(map_id) +
                       " is a volume-mode map: the rheology needs controlled stress");
  const std::size_t cols = m->kstar_values.size();
  json rows = json::array();
  for (std::size_t row = 0; row < m->axis_values.size(); ++row) {
    std::vector<std::vector<engine::RunSummary>> runs(cols);
    std::vector<regime::RheologyGroup> groups(cols);
    engine::RunParams base;
    bool have_base = false;
    for (std::size_t c = 0; c < cols; ++c) {
      const schema::MapPointState& ps = m->points[row * cols + c];
      const std::optional<schema::PointRecord> pt = store.point(ps.point_id);
      if (!pt) continue;
      if (!have_base) {
        base = schema::params_from_json(pt->params);
        have_base = true;
      }
      for (const schema::RunState& rs : pt->runs) {
        if (rs.role != "center") continue;
        engine::RunSummary s;
        if (rs.status == "done") {
          const std::optional<schema::RunRecord> rr = store.run(rs.key);
          if (rr && rr->summary.is_object()) s = io::summary_from_json(rr->summary);
        } else {
          s.status = rs.status == "failed" ? "failed" : "pending";
        }
        runs[c].push_back(std::move(s));
      }
      groups[c].kstar = m->kstar_values[c];
    }
    for (std::size_t c = 0; c < cols; ++c)
      for (const engine::RunSummary& s : runs[c]) groups[c].runs.push_back(&s);
    regime::ScatterRatios sr;
    std::vector<regime::RheologyLevel> levels = regime::rheology_levels(groups, &sr);
    const regime::RheologySpec spec = spec_of(*m, m->axis_values[row], base);
    const regime::RheologyReport rep = regime::fit_rheology_levels(spec, std::move(levels), sr);
    json r = regime::rheology_to_json(rep);
    r["tstar"] = m->axis_values[row];
    rows.push_back(std::move(r));
  }
  json j = {{"id", m->id},
            {"status", m->status},
            {"runs_total", m->runs_total},
            {"runs_done", m->runs_done},
            {"runs_failed", m->runs_failed},
            {"map", "/api/v1/maps/" + std::to_string(m->id)},
            {"kind", m->request.value("kind", "map")},
            {"rows", rows}};
  if (rows.size() == 1) j["report"] = rows[0];
  return j;
}

}  // namespace regimemap::server
