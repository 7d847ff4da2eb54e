// Request parsing and response building shared by the API's handler files (server/api_*.cpp):
// JSON and text responses, body and field checks, ids, keys and tokens, paths and queries.
#pragma once
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "server/api.hpp"

namespace regimemap::server {

inline constexpr const char* kApi = "/api/v1/";

bool is_hex(const std::string& s, std::size_t n);

// JSON responses (no-store; invalid UTF-8 replaced, never a throw).
StringResponse json_response(unsigned version, bool keep_alive, int status,
                             const nlohmann::json& j);
StringResponse json_ok(const Request& req, int status, const nlohmann::json& j);
StringResponse cached_json(const Request& req, const std::string& body);  // 200, body as given
StringResponse text_response(const Request& req, int status, const std::string& type,
                             std::string body);
std::string dump(const nlohmann::json& j);

// The body as a JSON object: Content-Type application/json (ApiError 415 naming content-type),
// then JSON (ApiError 400 naming "body").
nlohmann::json parse_body(const Request& req);
// The Host header names this server: an IP literal (no name to rebind), localhost (RFC 6761),
// or one of allowed ("*": any name). DNS rebinding makes a page's own name resolve here.
bool host_allowed(const std::string& host, const std::vector<std::string>& allowed);
// An Origin header (scheme://host[:port]) of the page that the Host header names.
bool same_origin(const std::string& origin, const std::string& host);
// A string field of at most max_len bytes (ApiError 400 naming it).
std::string string_field(const nlohmann::json& j, const char* f, std::size_t max_len = 256,
                         bool required = true);
void check_key(const std::string& key, const char* field = "key");
void check_token(const std::string& token, const char* field = "token");
long long parse_id(const std::string& s);
// A positive integer query parameter in [lo, hi], or fallback when absent.
long query_count(const std::map<std::string, std::string>& q, const char* name, long fallback,
                 long lo, long hi);

const char* content_type_for(const std::filesystem::path& p);
// %XX decoding for static paths; nullopt for malformed escapes or NUL.
std::optional<std::string> percent_decode(const std::string& s);
// "/a/b" -> {"a", "b"}
std::vector<std::string> split_path(const std::string& path);
std::map<std::string, std::string> parse_query(const std::string& q);
// POST ...?estimate=1: validate and estimate the cost (engine/run_cost.hpp), queue nothing
bool estimate_only(const Request& req);

}  // namespace regimemap::server
