// The API's JSON and CSV views of stored records: what GET answers for points, maps, map lists
// and runs. Pure functions of the records (no I/O, no database); boundaries are placed by the
// regime library (regime::stored_boundary_lines), the views only render them.
#pragma once
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "server/store/store.hpp"

namespace regimemap::server {

nlohmann::json progress_json(const nlohmann::json& p);
// A stored confidence as reported (3 significant figures, never 1).
nlohmann::json confidence_json(const std::optional<double>& c);
nlohmann::json point_json(const schema::PointRecord& p);
nlohmann::json map_json(const schema::MapRecord& m);
nlohmann::json map_list_entry(const schema::MapRecord& m);  // without the points
// The run settings a map's runs share: particles, max_strain, target_se, mu, eps, law, exponent,
// seed (replica 0), replicas, refine_levels.
nlohmann::json map_settings_json(const schema::MapRecord& m);
// Runs a point's decisions rest on that stopped at the strain limit (its evidence's
// strain_limited_runs, or counted from its runs when stored before that field existed).
int strain_limited_runs(const nlohmann::json& evidence);
std::string map_csv(const schema::MapRecord& m);
nlohmann::json run_json(const schema::RunRecord& r);

}  // namespace regimemap::server
