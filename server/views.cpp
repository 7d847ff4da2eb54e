// The API's JSON and CSV views of stored records (pure: no I/O, no database).
#include "server/views.hpp"

#include <map>
#include <sstream>

#include "regime/classifier.hpp"
#include "regime/flow_map.hpp"
#include "regime/regime_json.hpp"
#include "server/api_util.hpp"
#include "server/requests.hpp"

namespace regimemap::server {

using nlohmann::json;

json progress_json(const json& p) {
  return p.is_null() ? json(nullptr) : p;
}

// A stored confidence as reported (3 significant figures, never 1: points classified before
// the rule was introduced are stored unrounded).
json confidence_json(const std::optional<double>& c) {
  return c ? json(regime::reported_confidence(*c)) : json(nullptr);
}

int strain_limited_runs(const json& e) {
  if (!e.is_object() || !e.contains("runs")) return 0;
  if (e.contains("strain_limited_runs") && e["strain_limited_runs"].is_number_integer())
    return e["strain_limited_runs"].get<int>();
  int n = 0;  // stored before the count was part of the evidence
  for (const json& r : e["runs"])
    n += r.value("used", false) && r.value("status", "") == "strain_limit";
  return n;
}

namespace {

// A point's run quality from its evidence: "converged", "strain_limit" (some run its decisions
// rest on stopped at the strain limit short of its s.e. target), or "" when not classified.
std::string run_quality(const json& e) {
  if (!e.is_object() || !e.contains("runs")) return "";
  return strain_limited_runs(e) > 0 ? "strain_limit" : "converged";
}

}  // namespace

json point_json(const schema::PointRecord& p) {
  json runs = json::array();
  int replicas = 0;
  for (const auto& r : p.runs) {
    replicas += r.role == "center";
    json jr = {{"key", r.key},           {"role", r.role},
               {"kstar", r.kstar},       {"status", r.status},
               {"attempts", r.attempts}, {"progress", progress_json(r.progress)}};
    if (!r.error.empty()) jr["error"] = r.error;
    runs.push_back(jr);
  }
  json j = {{"id", p.id},       {"status", p.status}, {"mode", p.mode},
            {"kstar", p.kstar}, {"params", p.params}, {"runs", runs}};
  if (p.mode == "volume" && p.params.contains("nu")) j["nu"] = p.params["nu"];
  if (p.mode == "stress" && p.params.contains("tstar")) j["tstar"] = p.params["tstar"];
  j["regime"] = p.classified ? json(p.regime) : json(nullptr);
  j["confidence"] = confidence_json(p.confidence);
  j["replicas"] = replicas;
  j["candidates"] = p.candidates;
  if (!p.reason.empty()) j["reason"] = p.reason;
  j["evidence"] = p.evidence;
  if (p.classified) j["quality"] = run_quality(p.evidence);
  if (!p.error.empty()) j["reason"] = p.error;
  return j;
}

// Regime boundaries as polylines of [row value, k*], placed by the regime library exactly as
// `regimemap map` places them (regime::stored_boundary_lines), so the page draws lines.
// What a map and its list entry both begin with.
static json map_header(const schema::MapRecord& m) {
  return {{"id", m.id},          {"status", m.status},    {"mode", m.mode},
          {"axis", m.axis},      {"rows", m.axis_values}, {"kstar", m.kstar_values},
          {"request", m.request}};
}

static json boundary_lines(const schema::MapRecord& m) {
  return regime::stored_boundary_lines(stored_map(m));
}

// A map point's state, regime and evidence as the API shows it (grid and refined points).
static json map_point_json(const schema::MapPointState& p) {
  json jp = {{"id", p.point_id},
             {"status", p.status},
             {"regime", p.status == "done" && !p.regime.empty() ? json(p.regime) : json(nullptr)},
             {"confidence", confidence_json(p.confidence)},
             {"runs_done", p.runs_done},
             {"runs_total", p.runs_total}};
  jp["candidates"] = p.candidates;
  if (!p.reason.empty()) jp["reason"] = p.reason;
  jp["evidence"] = p.evidence;
  if (p.status == "done") jp["quality"] = run_quality(p.evidence);
  if (!p.error.empty()) jp["reason"] = p.error;
  return jp;
}

json map_json(const schema::MapRecord& m) {
  json pts = json::array();
  std::map<std::pair<int, int>, const schema::MapPointState*> at;
  for (const auto& p : m.points) {
    at[{p.row, p.col}] = &p;
    json jp = map_point_json(p);
    jp["row"] = p.row;
    jp["col"] = p.col;
    jp[m.axis] = m.axis_values.at(p.row);
    jp["kstar"] = m.kstar_values.at(p.col);
    pts.push_back(std::move(jp));
  }
  json refined = json::array();
  for (const auto& r : m.refined) {
    json jr = map_point_json(r);
    jr["along"] = r.along;
    jr["level"] = r.level;
    jr[m.axis] = r.value;
    jr["kstar"] = r.kstar;
    refined.push_back(std::move(jr));
  }
  // boundaries: between grid neighbours whose classifications differ
  json bounds = json::array();
  for (const auto& p : m.points) {
    if (p.regime.empty()) continue;
    for (auto [dr, dc] : {std::pair{0, 1}, std::pair{1, 0}}) {
      auto it = at.find({p.row + dr, p.col + dc});
      if (it == at.end() || it->second->regime.empty() || it->second->regime == p.regime) continue;
      bounds.push_back({{"between", {{p.row, p.col}, {p.row + dr, p.col + dc}}},
                        {"regimes", {p.regime, it->second->regime}}});
    }
  }
  json j = map_header(m);
  j["progress"] = {
      {"runs_total", m.runs_total}, {"runs_done", m.runs_done}, {"runs_failed", m.runs_failed}};
  j["refine"] = m.request.value("refine", json{{"levels", 0}, {"along", "both"}});
  j["points"] = std::move(pts);
  j["refined"] = std::move(refined);
  j["boundaries"] = std::move(bounds);
  j["boundary_lines"] = boundary_lines(m);
  j["settings"] = map_settings_json(m);
  return j;
}

// One entry of GET /api/v1/maps: the map without its points.
json map_list_entry(const schema::MapRecord& m) {
  int done = 0, finished = 0;
  auto count = [&](const schema::MapPointState& p) {
    done += p.status == "done";
    finished += p.status == "done" || p.status == "failed" || p.status == "cancelled";
  };
  for (const auto& p : m.points) count(p);
  for (const auto& p : m.refined) count(p);
  json j = map_header(m);
  j["progress"] = json({{"runs_total", m.runs_total},
                        {"runs_done", m.runs_done},
                        {"runs_failed", m.runs_failed},
                        {"points_total", m.points.size() + m.refined.size()},
                        {"points_done", done},
                        {"points_finished", finished}});
  return j;
}

// A positive integer query parameter in [lo, hi], or fallback when absent.

static std::string csv_number(const json& j) {
  if (!j.is_number()) return "";
  std::ostringstream o;
  o.precision(12);
  o << j.get<double>();
  return o.str();
}

// The settings every run of a map shares, as the JSON view and the CSV give them.
json map_settings_json(const schema::MapRecord& m) {
  const engine::RunParams p = map_run_settings(m);
  const json refine = m.request.value("refine", json{{"levels", 0}, {"along", "both"}});
  return {{"particles", p.particles},
          {"max_strain", p.max_strain},
          {"target_se", p.target_se},
          {"mu", p.mu},
          {"eps", p.eps},
          {"law", p.law},
          {"exponent", p.exponent},
          {"seed", p.seed},
          {"replicas", m.request.value("replicas", regime::kDefaultReplicas)},
          {"refine_levels", refine.value("levels", 0)}};
}

// One line per grid point, then the refined points (no row or col): the classification, its
// quality, the evidence (stresses scaled both ways, Z, I, nu, stress ratio) and the map's run
// settings, so that the file alone says how its numbers were made.
std::string map_csv(const schema::MapRecord& m) {
  std::ostringstream o;
  o.precision(12);
  const json set = map_settings_json(m);
  o << "row,col," << m.axis
    << ",kstar,point_id,status,regime,confidence,quality,strain_limited_runs,slope,slope_se,"
       "contact_time_ratio,coordination,inertial_number,nu_measured,stress_ratio,"
       "stress_elastic_scaled_yy,stress_elastic_scaled_xy,stress_inertial_scaled_yy,"
       "stress_inertial_scaled_xy,particles,max_strain,target_se,mu,eps,law,replicas,"
       "refine_levels\n";
  std::ostringstream tail;
  tail.precision(12);
  tail << ',' << set["particles"] << ',' << csv_number(set["max_strain"]) << ','
       << csv_number(set["target_se"]) << ',' << csv_number(set["mu"]) << ','
       << csv_number(set["eps"]) << ',' << set["law"].get<std::string>() << ',' << set["replicas"]
       << ',' << set["refine_levels"] << '\n';
  auto line = [&](const std::string& row, const std::string& col, double value, double kstar,
                  const auto& p) {
    const json& e = p.evidence;
    auto ev = [&](const char* f) { return e.is_object() && e.contains(f) ? csv_number(e[f]) : ""; };
    auto ev2 = [&](const char* f, const char* g) {
      return e.is_object() && e.contains(f) && e[f].is_object() && e[f].contains(g)
                 ? csv_number(e[f][g])
                 : "";
    };
    const bool done = p.status == "done";
    o << row << ',' << col << ',' << value << ',' << kstar << ',' << p.point_id << ',' << p.status
      << ',' << (done ? p.regime : "") << ','
      << (p.confidence ? csv_number(confidence_json(p.confidence)) : "") << ','
      << (done ? run_quality(e) : "") << ',' << (done ? std::to_string(strain_limited_runs(e)) : "")
      << ',' << ev("slope") << ',' << ev("slope_se") << ',' << ev("contact_time_ratio") << ','
      << ev("coordination") << ',' << ev("inertial_number") << ',' << ev("nu") << ','
      << ev("stress_ratio") << ',' << ev2("stress_elastic_scaled", "yy") << ','
      << ev2("stress_elastic_scaled", "xy") << ',' << ev2("stress_inertial_scaled", "yy") << ','
      << ev2("stress_inertial_scaled", "xy") << tail.str();
  };
  for (const auto& p : m.points)
    line(std::to_string(p.row), std::to_string(p.col), m.axis_values.at(p.row),
         m.kstar_values.at(p.col), p);
  // refined points: no grid place (row and col empty)
  for (const auto& p : m.refined) line("", "", p.value, p.kstar, p);
  return o.str();
}

json run_json(const schema::RunRecord& r) {
  json j = {{"key", r.key},
            {"status", r.status},
            {"attempts", r.attempts},
            {"max_attempts", r.max_attempts},
            {"priority", r.priority},
            {"engine_version", r.engine_version},
            {"params", json::parse(r.params_json)},
            {"progress", progress_json(r.progress)},
            {"summary", r.summary}};
  if (!r.error.empty()) j[r.status == "done" ? "last_error" : "error"] = r.error;
  if (!r.lease_owner.empty()) j["worker"] = r.lease_owner;  // the last one to lease it
  if (r.lease_owner.rfind("slurm:", 0) == 0) j["slurm_task"] = r.lease_owner.substr(6);
  if (r.status == "done") {
    j["files"] = {{"h5", std::string(kApi) + "runs/" + r.key + "/h5"},
                  {"xdmf", std::string(kApi) + "runs/" + r.key + "/xdmf"}};
  }
  return j;
}

}  // namespace regimemap::server
