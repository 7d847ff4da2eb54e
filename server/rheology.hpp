// Controlled-stress rheology through the service (issue 19): POST /api/v1/rheology is a one-row
// stress-mode map planned by regime::plan_rheology (so its runs, and run keys, are the CLI's),
// queued like any map; GET /api/v1/maps/{id}/rheology (alias /api/v1/rheology/{id}) fits mu(I)
// and phi(I) per t* row of any stress-mode map from its points' centre runs.
#pragma once
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "server/requests.hpp"
#include "server/store/store.hpp"

namespace regimemap::server {

// {tstar, inertial: {min, max, count} | kstar: {min, max, count}, replicas, mu, eps, law, ...
//  any run parameter}. Throws engine::ParamError naming the field (tstar, inertial.min, ...).
schema::MapSpec rheology_from_request(const nlohmann::json& body, const std::string& engine_version,
                                      const MapLimits& limits = {});

// The rheology of a stored map (run on a Store's thread): nullopt when there is no such map;
// throws ApiError 422 for a volume-mode map.
std::optional<nlohmann::json> stored_rheology(schema::Store& store, long long map_id);

}  // namespace regimemap::server
