// Request parsing and response building shared by the API's handler files.
#include "server/api_util.hpp"

#include <boost/asio/ip/address_v4.hpp>
#include <boost/beast/core/string.hpp>
#include <cctype>
#include <map>
#include <optional>

#include "server/requests.hpp"

namespace regimemap::server {

namespace fs = std::filesystem;
using nlohmann::json;

bool is_hex(const std::string& s, std::size_t n) {
  if (s.size() != n) return false;
  for (char c : s)
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  return true;
}

StringResponse json_response(unsigned version, bool keep_alive, int status, const json& j) {
  StringResponse res{static_cast<http::status>(status), version};
  res.set(http::field::content_type, "application/json");
  res.set(http::field::cache_control, "no-store");
  res.keep_alive(keep_alive);
  // invalid UTF-8 (echoed from a bad request) is replaced, never a throw
  res.body() = j.dump(-1, ' ', false, json::error_handler_t::replace);
  res.prepare_payload();
  return res;
}

StringResponse cached_json(const Request& req, const std::string& body) {
  StringResponse res{http::status::ok, req.version()};
  res.set(http::field::content_type, "application/json");
  res.set(http::field::cache_control, "no-store");
  res.keep_alive(req.keep_alive());
  res.body() = body;
  res.prepare_payload();
  return res;
}

std::string dump(const json& j) {
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}

StringResponse json_ok(const Request& req, int status, const json& j) {
  return json_response(req.version(), req.keep_alive(), status, j);
}

StringResponse text_response(const Request& req, int status, const std::string& type,
                             std::string body) {
  StringResponse res{static_cast<http::status>(status), req.version()};
  res.set(http::field::content_type, type);
  res.keep_alive(req.keep_alive());
  res.body() = std::move(body);
  res.prepare_payload();
  return res;
}

json parse_body(const Request& req) {
  // JSON only: a form or text/plain POST is what a page of another site can send without
  // asking (CSRF); application/json from a page of another origin needs a CORS preflight,
  // which this server never grants
  const std::string type(req[http::field::content_type]);
  const std::string media = type.substr(0, type.find(';'));
  std::string bare;
  for (char ch : media)
    if (ch != ' ' && ch != '\t')
      bare += static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  if (bare != "application/json")
    throw ApiError(415, "unsupported_media_type", "content-type",
                   "send the body as Content-Type: application/json" +
                       (type.empty() ? std::string() : " (not " + type.substr(0, 100) + ")"));
  return parse_request_json(req.body());
}

bool estimate_only(const Request& req) {
  const std::string target(req.target());
  const auto q = target.find('?');
  if (q == std::string::npos) return false;
  const auto params = parse_query(target.substr(q + 1));
  const auto it = params.find("estimate");
  return it != params.end() && (it->second == "1" || it->second == "true");
}

bool host_allowed(const std::string& host, const std::vector<std::string>& allowed) {
  if (host.empty()) return false;
  std::string name = host;
  if (name.front() == '[') return name.find(']') != std::string::npos;  // an IPv6 literal
  if (const auto colon = name.rfind(':'); colon != std::string::npos) {
    const std::string port = name.substr(colon + 1);
    if (port.empty() || port.find_first_not_of("0123456789") != std::string::npos) return false;
    name.resize(colon);
  }
  for (char& ch : name) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  if (!name.empty() && name.back() == '.') name.pop_back();
  boost::system::error_code ec;
  boost::asio::ip::make_address_v4(name, ec);
  if (!ec) return true;  // an address: no name to rebind
  if (name == "localhost" ||
      (name.size() > 10 && name.compare(name.size() - 10, 10, ".localhost") == 0))
    return true;  // RFC 6761: browsers resolve it to loopback themselves
  for (const std::string& a : allowed)
    if (a == "*" || boost::beast::iequals(a, name)) return true;
  return false;
}

bool same_origin(const std::string& origin, const std::string& host) {
  for (const char* scheme : {"http://", "https://"}) {
    const std::string s = scheme;
    if (origin.size() == s.size() + host.size() &&
        boost::beast::iequals(origin.substr(0, s.size()), s) &&
        boost::beast::iequals(origin.substr(s.size()), host))
      return true;
  }
  return false;
}

std::string string_field(const json& j, const char* f, std::size_t max_len, bool required) {
  if (!j.contains(f)) {
    if (!required) return "";
    throw ApiError(400, "missing_field", f, std::string(f) + " is required");
  }
  if (!j[f].is_string())
    throw ApiError(400, "invalid_parameter", f, std::string(f) + " must be a string");
  std::string s = j[f].get<std::string>();
  if (s.size() > max_len)
    throw ApiError(400, "invalid_parameter", f,
                   std::string(f) + " is longer than " + std::to_string(max_len) + " bytes");
  return s;
}

void check_key(const std::string& key, const char* field) {
  if (!valid_run_key(key))
    throw ApiError(400, "invalid_parameter", field,
                   std::string(field) + " must be a run key: 64 lowercase hex digits");
}
void check_token(const std::string& token, const char* field) {
  if (!is_hex(token, 32))
    throw ApiError(400, "invalid_parameter", field,
                   std::string(field) + " must be a lease token: 32 lowercase hex digits");
}

long long parse_id(const std::string& s) {
  if (s.empty() || s.size() > 15 || s.find_first_not_of("0123456789") != std::string::npos ||
      s[0] == '0')
    throw ApiError(400, "invalid_parameter", "id",
                   "id must be a positive integer, got '" + s + "'");
  return std::stoll(s);
}

long query_count(const std::map<std::string, std::string>& q, const char* name, long fallback,
                 long lo, long hi) {
  auto it = q.find(name);
  if (it == q.end()) return fallback;
  const std::string& v = it->second;
  // appended piece by piece: GCC 12 warns falsely (-Wrestrict, PR 105329) on "[" + to_string
  std::string range("[");
  range += std::to_string(lo);
  range += ", ";
  range += std::to_string(hi);
  range += "]";
  if (v.empty() || v.size() > 9 || v.find_first_not_of("0123456789") != std::string::npos)
    throw ApiError(400, "invalid_parameter", name,
                   std::string(name) + " must be an integer in " + range + ", got '" + v + "'");
  const long n = std::stol(v);
  if (n < lo || n > hi)
    throw ApiError(400, "invalid_parameter", name,
                   std::string(name) + " must be an integer in " + range + ", got " + v);
  return n;
}

const char* content_type_for(const fs::path& p) {
  const std::string e = p.extension().string();
  if (e == ".html" || e == ".htm") return "text/html; charset=utf-8";
  if (e == ".js" || e == ".mjs") return "text/javascript; charset=utf-8";
  if (e == ".css") return "text/css; charset=utf-8";
  if (e == ".json" || e == ".map") return "application/json";
  if (e == ".svg") return "image/svg+xml";
  if (e == ".png") return "image/png";
  if (e == ".ico") return "image/x-icon";
  if (e == ".wasm") return "application/wasm";
  if (e == ".txt" || e == ".csv") return "text/plain; charset=utf-8";
  return "application/octet-stream";
}

// %XX decoding for static paths; nullopt for malformed escapes or NUL.
std::optional<std::string> percent_decode(const std::string& s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] != '%') {
      out += s[i];
      continue;
    }
    if (i + 2 >= s.size()) return std::nullopt;
    auto hex = [](char c) -> int {
      if (c >= '0' && c <= '9') return c - '0';
      if (c >= 'a' && c <= 'f') return c - 'a' + 10;
      if (c >= 'A' && c <= 'F') return c - 'A' + 10;
      return -1;
    };
    const int a = hex(s[i + 1]), b = hex(s[i + 2]);
    if (a < 0 || b < 0) return std::nullopt;
    const char c = static_cast<char>(a * 16 + b);
    if (c == '\0') return std::nullopt;
    out += c;
    i += 2;
  }
  return out;
}

std::vector<std::string> split_path(const std::string& path) {
  std::vector<std::string> segs;
  std::size_t i = 1;
  while (i <= path.size()) {
    const std::size_t j = path.find('/', i);
    segs.push_back(path.substr(i, j == std::string::npos ? std::string::npos : j - i));
    if (j == std::string::npos) break;
    i = j + 1;
  }
  return segs;
}

std::map<std::string, std::string> parse_query(const std::string& q) {
  std::map<std::string, std::string> out;
  std::size_t i = 0;
  while (i < q.size()) {
    std::size_t j = q.find('&', i);
    if (j == std::string::npos) j = q.size();
    const std::string kv = q.substr(i, j - i);
    const std::size_t eq = kv.find('=');
    out[kv.substr(0, eq)] = eq == std::string::npos ? "" : kv.substr(eq + 1);
    i = j + 1;
  }
  return out;
}

}  // namespace regimemap::server
