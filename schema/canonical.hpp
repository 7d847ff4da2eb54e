// Canonical form of run parameters and the content key that names a run everywhere (cache,
// queue, files): SHA-256 of the canonical JSON plus the engine version.
#pragma once
#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "engine/param_spec.hpp"
#include "engine/params.hpp"

namespace regimemap::schema {

// Every parameter that changes results, with defaults filled in and names resolved; the
// thread count is left out (results are statistically equivalent across thread counts).
nlohmann::json canonical_params(const engine::RunParams& p);
// One parameter's value as JSON (a number, integer, unsigned seed or name).
nlohmann::json param_value_json(const engine::ParamValue& v);
std::string canonical_params_string(const engine::RunParams& p);  // compact, sorted keys
std::string run_key(const engine::RunParams& p, const std::string& engine_version);
std::string sha256_hex(const std::string& data);

// Parses a JSON object of run parameters (names as in canonical_params); unknown fields and
// out-of-range values throw engine::ParamError naming the field.
engine::RunParams params_from_json(const nlohmann::json& j);

// The names params_from_json accepts (every other name is refused, naming the field).
const std::set<std::string>& run_param_fields();

// The OpenAPI 3.0 schema object of run parameters (components.schemas.RunParameters), one
// property per row of the parameter table that requests accept.
nlohmann::json run_params_openapi();

}  // namespace regimemap::schema
