// Point and map requests (JSON) turned into the runs they need. Pure functions: no I/O.
#pragma once
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "engine/params.hpp"
#include "regime/regime_json.hpp"
#include "server/store/store.hpp"

namespace regimemap::server {

// A client error: HTTP status, short code, the offending field and what is wrong.
struct ApiError : std::runtime_error {
  int status;
  std::string code, field;
  ApiError(int s, std::string c, std::string f, const std::string& detail)
      : std::runtime_error(detail), status(s), code(std::move(c)), field(std::move(f)) {}
};

struct MapLimits {
  int max_rows = 50, max_cols = 50, max_points = 2500;
};

// A request body as JSON: a JSON object, nested at most kMaxJsonDepth levels (refused while
// parsing, before anything walks the value). Throws ApiError (400, field "body").
constexpr int kMaxJsonDepth = 32;  // the deepest request the API defines has 4 levels
nlohmann::json parse_request_json(const std::string& body);

// Rejects what params_from_json should never see: non-finite numbers anywhere, and integer
// fields whose value does not fit an int (they would wrap). Throws engine::ParamError.
void check_request_numbers(const nlohmann::json& body);

// A run of a request: its key, canonical parameters, role and estimated cost.
schema::RunSpec run_spec(const engine::RunParams& p, const std::string& role,
                         const std::string& version);

// The estimated cost of a request's runs (each key once; engine/run_cost.hpp): JSON {runs,
// steps, particle_steps, cpu_hours, max_run_cpu_hours, limit_run_cpu_hours,
// ns_per_particle_step}, for its 202. Throws ApiError 422 naming "cost" when one run's estimate
// exceeds limit_run_cpu_hours, or its step count what any run may need, with the estimate, the
// limit and the way out.
nlohmann::json request_cost(const std::vector<const schema::RunSpec*>& runs,
                            double limit_run_cpu_hours);

// POST /api/v1/points: runs at k*/r, k*, k* r, each at "replicas" seeds (default
// regime::kDefaultReplicas; replica 0 at the request's seed, replica r at
// regime::replica_seed(seed, r)), all with their own run keys, so replicas are shared with maps
// and other points. Throws engine::ParamError naming the field.
schema::PointSpec point_from_request(const nlohmann::json& body, const std::string& engine_version);

// POST /api/v1/runs: {"runs": [run parameters, ...], "priority": "map" | "calibration" |
// "point"} (default calibration), at most kMaxRunsPerRequest runs; each element is a run's
// parameters as a point request gives them (no replicas: the client chooses every seed). A bad
// element names its field as runs[i].field. Throws engine::ParamError.
constexpr std::size_t kMaxRunsPerRequest = 100;
struct RunsRequest {
  std::vector<schema::RunSpec> runs;
  schema::Priority priority = schema::Priority::calibration;
};
RunsRequest runs_from_request(const nlohmann::json& body, const std::string& engine_version);

// POST /api/v1/maps: {mode, nu: [...] | tstar: [...], kstar: {min, max, count}, mu, eps, ...,
// refine: {levels, along}}; along k* each point uses its grid neighbours (one-sided at the
// ends), each at "replicas" seeds as a point. A refined map must stay within max_points even if
// every grid edge were refined to its last level (422 naming refine.levels). Throws
// engine::ParamError naming the field (nu[2], kstar.count, ...) or ApiError 422 for a grid over the
// limits.
schema::MapSpec map_from_request(const nlohmann::json& body, const std::string& engine_version,
                                 const MapLimits& limits = {});

// The map as the regime library reads a stored one (grid, refined points, the refinement its
// request asked for).
regime::StoredMap stored_map(const schema::MapRecord& m);

// The run settings every run of a stored map shares (its request with the defaults applied), at
// its first grid point; its replica count and refinement levels are in m.request.
engine::RunParams map_run_settings(const schema::MapRecord& m);

// The midpoints a refined map needs next (regime::refinement_midpoints on the stored map) as
// points to add: their runs are the request's own parameters at the midpoint's coordinates, so
// they share run keys with the grid, with other maps and with `regimemap map --refine`.
// The schema::Store::Options::refine of the server.
std::vector<schema::RefinedPointSpec> refinement_points(const schema::MapRecord& m,
                                                        const std::string& engine_version);

}  // namespace regimemap::server
