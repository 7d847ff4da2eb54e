// The run summary as JSON (../shared/DESIGN.md section 9): field names are a contract.
#pragma once
#include <nlohmann/json.hpp>

#include "engine/run.hpp"

namespace regimemap::io {

nlohmann::json summary_to_json(const engine::RunSummary& s, const std::string& key);

}  // namespace regimemap::io
