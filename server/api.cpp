#include "server/api.hpp"

#include <openssl/crypto.h>

#include <algorithm>
#include <atomic>
#include <boost/asio/this_coro.hpp>
#include <boost/beast/core/string.hpp>
#include <boost/beast/http/rfc7230.hpp>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numeric>
#include <sstream>

#include "engine/params.hpp"
#include "io/checkpoint.hpp"
#include "io/run_file.hpp"
#include "io/summary_json.hpp"
#include "regime/flow_map.hpp"
#include "regime/regime_json.hpp"
#include "schema/canonical.hpp"
#include "schema/store.hpp"
#include "server/classify_point.hpp"
#include "server/rheology.hpp"

namespace regimemap::embedded {
std::vector<std::pair<std::string, std::string>> openapi_files();
}

namespace regimemap::server {

namespace fs = std::filesystem;
using nlohmann::json;
using schema::Store;

namespace {

constexpr const char* kApi = "/api/v1/";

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
  return parse_request_json(req.body());
}

std::string string_field(const json& j, const char* f, std::size_t max_len = 256,
                         bool required = true) {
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

void check_key(const std::string& key, const char* field = "key") {
  if (!valid_run_key(key))
    throw ApiError(400, "invalid_parameter", field,
                   std::string(field) + " must be a run key: 64 lowercase hex digits");
}
void check_token(const std::string& token, const char* field = "token") {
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

json progress_json(const json& p) {
  return p.is_null() ? json(nullptr) : p;
}

// A stored confidence as reported (3 significant figures, never 1: points classified before
// the rule was introduced are stored unrounded).
json confidence_json(const std::optional<double>& c) {
  return c ? json(regime::reported_confidence(*c)) : json(nullptr);
}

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
  if (!p.error.empty()) j["reason"] = p.error;
  return j;
}

// Regime boundaries as polylines of [row value, k*], placed by the regime library exactly as
// `regimemap map` places them (regime::stored_boundary_lines), so the page draws lines.
json boundary_lines(const schema::MapRecord& m) {
  return regime::stored_boundary_lines(stored_map(m));
}

// A map point's state, regime and evidence as the API shows it (grid and refined points).
json map_point_json(const schema::MapPointState& p) {
  json jp = {{"id", p.point_id},
             {"status", p.status},
             {"regime", p.status == "done" && !p.regime.empty() ? json(p.regime) : json(nullptr)},
             {"confidence", confidence_json(p.confidence)},
             {"runs_done", p.runs_done},
             {"runs_total", p.runs_total}};
  jp["candidates"] = p.candidates;
  if (!p.reason.empty()) jp["reason"] = p.reason;
  jp["evidence"] = p.evidence;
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
  return {
      {"id", m.id},
      {"status", m.status},
      {"mode", m.mode},
      {"axis", m.axis},
      {"rows", m.axis_values},
      {"kstar", m.kstar_values},
      {"request", m.request},
      {"progress",
       {{"runs_total", m.runs_total}, {"runs_done", m.runs_done}, {"runs_failed", m.runs_failed}}},
      {"refine", m.request.value("refine", json{{"levels", 0}, {"along", "both"}})},
      {"points", pts},
      {"refined", refined},
      {"boundaries", bounds},
      {"boundary_lines", boundary_lines(m)}};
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
  return {{"id", m.id},
          {"status", m.status},
          {"mode", m.mode},
          {"axis", m.axis},
          {"rows", m.axis_values},
          {"kstar", m.kstar_values},
          {"request", m.request},
          {"progress",
           {{"runs_total", m.runs_total},
            {"runs_done", m.runs_done},
            {"runs_failed", m.runs_failed},
            {"points_total", m.points.size() + m.refined.size()},
            {"points_done", done},
            {"points_finished", finished}}}};
}

// A positive integer query parameter in [lo, hi], or fallback when absent.
long query_count(const std::map<std::string, std::string>& q, const char* name, long fallback,
                 long lo, long hi) {
  auto it = q.find(name);
  if (it == q.end()) return fallback;
  const std::string& v = it->second;
  const std::string range = "[" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  if (v.empty() || v.size() > 9 || v.find_first_not_of("0123456789") != std::string::npos)
    throw ApiError(400, "invalid_parameter", name,
                   std::string(name) + " must be an integer in " + range + ", got '" + v + "'");
  const long n = std::stol(v);
  if (n < lo || n > hi)
    throw ApiError(400, "invalid_parameter", name,
                   std::string(name) + " must be an integer in " + range + ", got " + v);
  return n;
}

std::string csv_number(const json& j) {
  if (!j.is_number()) return "";
  std::ostringstream o;
  o.precision(12);
  o << j.get<double>();
  return o.str();
}

std::string map_csv(const schema::MapRecord& m) {
  std::ostringstream o;
  o.precision(12);
  o << "row,col," << m.axis
    << ",kstar,point_id,status,regime,confidence,slope,slope_se,contact_time_ratio\n";
  for (const auto& p : m.points) {
    const json& e = p.evidence;
    auto ev = [&](const char* f) { return e.is_object() && e.contains(f) ? csv_number(e[f]) : ""; };
    o << p.row << ',' << p.col << ',' << m.axis_values.at(p.row) << ',' << m.kstar_values.at(p.col)
      << ',' << p.point_id << ',' << p.status << ',' << (p.status == "done" ? p.regime : "") << ','
      << (p.confidence ? csv_number(confidence_json(p.confidence)) : "") << ',' << ev("slope")
      << ',' << ev("slope_se") << ',' << ev("contact_time_ratio") << '\n';
  }
  // refined points: no grid place (row and col empty)
  for (const auto& p : m.refined) {
    const json& e = p.evidence;
    auto ev = [&](const char* f) { return e.is_object() && e.contains(f) ? csv_number(e[f]) : ""; };
    o << ",," << p.value << ',' << p.kstar << ',' << p.point_id << ',' << p.status << ','
      << (p.status == "done" ? p.regime : "") << ','
      << (p.confidence ? csv_number(confidence_json(p.confidence)) : "") << ',' << ev("slope")
      << ',' << ev("slope_se") << ',' << ev("contact_time_ratio") << '\n';
  }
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

struct ApiRoute {
  std::vector<std::string> segs;  // after /api/v1/
};

}  // namespace

bool valid_run_key(const std::string& s) {
  return is_hex(s, 64);
}

std::optional<std::string> ResponseCache::get(const std::string& key) const {
  std::shared_lock<std::shared_mutex> l(mu_);
  auto it = map_.find(key);
  if (it == map_.end()) return std::nullopt;
  return it->second;
}

void ResponseCache::put(const std::string& key, std::string body) {
  std::unique_lock<std::shared_mutex> l(mu_);
  if (map_.size() >= max_) map_.clear();
  map_[key] = std::move(body);
}

Api::Api(ApiConfig c, DbThread& db, Metrics& m, std::function<int()> workers_alive,
         DbThread* db_read)
    : cfg_(std::move(c)),
      db_(db),
      db_read_(db_read ? *db_read : db),
      metrics_(m),
      workers_alive_(std::move(workers_alive)),
      started_(std::chrono::steady_clock::now()) {
  if (!cfg_.calibrations_dir.empty())
    calibrations_ = std::make_unique<Calibrations>(cfg_.calibrations_dir, "/proc/self/exe",
                                                   cfg_.max_calibrations);
}

void Api::reap_children() {
  if (calibrations_) calibrations_->reap();
}

StringResponse Api::error(unsigned version, bool keep_alive, int status, const std::string& code,
                          const std::string& field, const std::string& detail) {
  json j = {
      {"error", code}, {"field", field.empty() ? json(nullptr) : json(field)}, {"detail", detail}};
  StringResponse r = json_response(version, keep_alive, status, j);
  if (status == 401) r.set(http::field::www_authenticate, "Bearer");
  if (status == 429) r.set(http::field::retry_after, "30");
  return r;
}

bool Api::needs_auth(http::verb method, const std::string& path) const {
  if (cfg_.token.empty()) return false;
  if (path.rfind(std::string(kApi) + "worker/", 0) == 0) return true;
  return method != http::verb::get && method != http::verb::head;
}

std::optional<StringResponse> Api::precheck(const http::request_header<>& h) const {
  // A transfer coding other than chunked last leaves the body's end undefined (RFC 9112 6.3):
  // Beast reads no body, and the bytes that follow would be taken as a second request, which a
  // proxy in front would not have seen (request smuggling). Refuse and close.
  if (const auto te = h.find(http::field::transfer_encoding); te != h.end()) {
    std::string last;
    for (const auto& coding : http::token_list{te->value()}) last = std::string(coding);
    if (!boost::beast::iequals(last, "chunked"))
      return error(h.version(), false, 400, "bad_request", "Transfer-Encoding",
                   "the only transfer coding accepted is chunked (last); send Content-Length or "
                   "Transfer-Encoding: chunked");
  }
  const std::string target(h.target());
  const std::string path = target.substr(0, target.find('?'));
  if (needs_auth(h.method(), path)) {
    const std::string auth(h[http::field::authorization]);
    const std::string want = "Bearer " + cfg_.token;
    const bool ok =
        auth.size() == want.size() && CRYPTO_memcmp(auth.data(), want.data(), want.size()) == 0;
    if (!ok)
      return error(h.version(), false, 401, "unauthorized", "Authorization",
                   auth.empty() ? "this endpoint needs Authorization: Bearer <token>"
                                : "the bearer token is not valid");
  }
  const auto len = h.find(http::field::content_length);
  if (len != h.end()) {
    const std::string v(len->value());
    const std::size_t limit = body_limit(h);
    if (v.size() > 18 || std::stoull("0" + v) > limit)
      return error(h.version(), false, 413, "body_too_large", "body",
                   "the request body exceeds " + std::to_string(limit) + " bytes");
  }
  return std::nullopt;
}

std::size_t Api::body_limit(const http::request_header<>& h) const {
  const std::string target(h.target());
  if (h.method() == http::verb::put && target.rfind(std::string(kApi) + "worker/runs/", 0) == 0)
    return cfg_.upload_limit;
  if (target.rfind(std::string(kApi) + "calibrations", 0) == 0)  // the data set travels inline
    return std::max<std::size_t>(cfg_.body_limit, 4 * 1024 * 1024);
  return cfg_.body_limit;
}

// The latest checkpoint of a run not yet done (a worker that leases the run resumes from it).
fs::path Api::checkpoint_file(const std::string& key) const {
  return cfg_.results_dir / ".checkpoints" / (key + ".h5");
}

fs::path Api::staging(const std::string& key, const std::string& token,
                      const std::string& kind) const {
  return cfg_.results_dir / ".staging" / (key + "-" + token + "." + kind);
}

// Note on coroutines: GCC 12 destroys non-trivial temporaries of a co_await expression twice
// (a lambda with captured strings passed to DbThread::run, a std::string made for a const&
// parameter). Every awaitable with such arguments is therefore built in its own statement
// ("auto task = db_.run(...); co_await std::move(task);").

boost::asio::awaitable<Reply> Api::handle(Request req) {
  const unsigned v = req.version();
  const bool ka = req.keep_alive();
  // errors are built outside the catch blocks: no co_await inside a handler
  int status = 0;
  std::string code, field, detail;
  try {
    co_return co_await route(req);
  } catch (const ApiError& e) {
    status = e.status;
    code = e.code;
    field = e.field;
    detail = e.what();
  } catch (const engine::ParamError& e) {
    status = 400;
    code = "invalid_parameter";
    field = e.field;
    detail = e.what();
  } catch (const schema::QueueFull& e) {
    status = 429;
    code = "queue_full";
    detail = e.what();
  } catch (const json::exception& e) {
    status = 400;
    code = "bad_request";
    field = "body";
    detail = e.what();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "regimemap serve: internal error on %s: %s\n",
                 std::string(req.target()).c_str(), e.what());
    status = 500;
    code = "internal";
    detail = e.what();
  }
  co_return error(v, ka, status, code, field, detail);
}

boost::asio::awaitable<Reply> Api::route(Request& req) {
  const std::string target(req.target());
  const std::size_t qpos = target.find('?');
  const std::string path = target.substr(0, qpos);
  const auto query = qpos == std::string::npos ? std::map<std::string, std::string>{}
                                               : parse_query(target.substr(qpos + 1));
  const http::verb m = req.method();
  auto allow = [&](std::initializer_list<http::verb> ok, const char* allowed) {
    for (http::verb x : ok)
      if (x == m) return;
    throw ApiError(405, "method_not_allowed", "method",
                   std::string(req.method_string()) + " is not allowed here; allowed: " + allowed);
  };
  if (path.empty() || path[0] != '/')
    throw ApiError(400, "bad_request", "path", "the request target must be an absolute path");

  if (path == "/metrics") {
    allow({http::verb::get}, "GET");
    co_return co_await metrics(req);
  }
  if (path.rfind(kApi, 0) == 0) {
    const std::vector<std::string> s = split_path(path.substr(std::string(kApi).size() - 1));
    const std::size_t n = s.size();
    const std::string head = n ? s[0] : "";
    if (n == 1 && head == "health") {
      allow({http::verb::get}, "GET");
      co_return co_await health(req);
    }
    if (n == 1 && head == "openapi.json") {
      allow({http::verb::get}, "GET");
      static const std::string doc = [] {
        for (auto& [name, text] : embedded::openapi_files())
          if (name == "openapi.json") return text;
        return std::string("{}");
      }();
      co_return text_response(req, 200, "application/json", doc);
    }
    if (head == "points" && n == 1) {
      allow({http::verb::post}, "POST");
      co_return co_await post_point(req);
    }
    if (head == "points" && n == 2) {
      allow({http::verb::get}, "GET");
      co_return co_await get_point(req, s[1]);
    }
    if (head == "maps" && n == 1) {
      allow({http::verb::get, http::verb::post}, "GET, POST");
      if (m == http::verb::get) co_return co_await list_maps(req, query);
      co_return co_await post_map(req);
    }
    if (head == "maps" && n == 2) {
      allow({http::verb::get, http::verb::delete_}, "GET, DELETE");
      if (m == http::verb::delete_) co_return co_await delete_map(req, s[1]);
      auto f = query.find("format");
      const std::string format = f == query.end() ? "json" : f->second;
      co_return co_await get_map(req, s[1], format);
    }
    if (head == "rheology" && n == 1) {
      allow({http::verb::post}, "POST");
      co_return co_await post_rheology(req);
    }
    if ((head == "rheology" && n == 2) || (head == "maps" && n == 3 && s[2] == "rheology")) {
      allow({http::verb::get}, "GET");
      co_return co_await get_rheology(req, s[1]);
    }
    if (head == "runs" && n == 2) {
      allow({http::verb::get}, "GET");
      co_return co_await get_run(req, s[1]);
    }
    if (head == "runs" && n == 3 && s[2] == "timeseries") {
      allow({http::verb::get}, "GET");
      co_return co_await get_run_timeseries(req, s[1], query);
    }
    if (head == "runs" && n == 3 && (s[2] == "h5" || s[2] == "xdmf")) {
      allow({http::verb::get}, "GET");
      co_return co_await get_run_file(req, s[1], s[2]);
    }
    if (head == "calibrations") {
      allow({n == 1 ? http::verb::post : http::verb::get}, n == 1 ? "POST" : "GET");
      co_return calibration(req, s);
    }
    if (head == "worker" && n == 2) {
      allow({http::verb::post}, "POST");
      if (s[1] == "lease") co_return co_await worker_lease(req);
      if (s[1] == "heartbeat") co_return co_await worker_heartbeat(req);
      if (s[1] == "complete") co_return co_await worker_complete(req);
      if (s[1] == "fail") co_return co_await worker_fail(req);
      if (s[1] == "release") co_return co_await worker_release(req);
    }
    if (head == "worker" && n == 4 && s[1] == "runs" && s[3] == "checkpoint") {
      allow({http::verb::get}, "GET, PUT");  // PUTs stream to a file before this
      co_return co_await worker_get_checkpoint(req, s[2]);
    }
    if (head == "worker" && n == 4 && s[1] == "runs" && (s[3] == "h5" || s[3] == "xdmf"))
      allow({http::verb::put}, "PUT");  // PUTs stream to a file before this (begin_upload)
    throw ApiError(404, "not_found", "path", "no such endpoint: " + path);
  }
  allow({http::verb::get}, "GET");
  co_return static_file(req, path);
}

// ---- calibrations (a process each; see server/calibrations.hpp) ---------------------------

Reply Api::calibration(Request& req, const std::vector<std::string>& s) {
  if (!calibrations_)
    throw ApiError(404, "not_found", "path", "calibrations are not enabled on this server");
  if (s.size() == 1) return json_ok(req, 202, calibrations_->start(parse_body(req)));
  auto st = calibrations_->status(s[1]);
  if (!st) throw ApiError(404, "not_found", "id", "no calibration " + s[1]);
  if (s.size() == 2) return json_ok(req, 200, *st);
  // the readable report and its plots
  static const std::map<std::string, std::string> files = {
      {"report.md", "text/markdown; charset=utf-8"},
      {"report.json", "application/json"},
      {"measured_vs_simulated.svg", "image/svg+xml"},
      {"residual_vs_covariate.svg", "image/svg+xml"}};
  auto f = files.find(s.size() == 3 ? s[2] : "");
  if (f == files.end() || (*st)["status"] != "done")
    throw ApiError(404, "not_found", "path", "no such file of calibration " + s[1]);
  std::ifstream in(cfg_.calibrations_dir / s[1] / f->first);
  std::stringstream ss;
  ss << in.rdbuf();
  return text_response(req, 200, f->second, ss.str());
}

// ---- points and maps ---------------------------------------------------------------------

boost::asio::awaitable<Reply> Api::post_point(Request& req) {
  const json body = parse_body(req);
  schema::PointSpec spec = point_from_request(body, cfg_.engine_version);
  if (auto hit = cache_.get("pk:" + spec.key)) {  // classified before: no database at all
    ++metrics_.point_cache_hits;
    metrics_.run_cache_hits += static_cast<long>(spec.runs.size());
    co_return cached_json(req, *hit);
  }
  struct Out {
    schema::PointRecord point;
    bool fast = false;
    schema::SubmitResult sub;
  };
  auto task1 = db_.run([spec = std::move(spec)](Store& s) {
    Out o;
    if (auto p = s.classified_point(spec.key)) {  // read-only cache path
      o.point = std::move(*p);
      o.fast = true;
      return o;
    }
    o.sub = s.submit_point(spec, schema::Priority::point);
    o.point = o.sub.point;
    return o;
  });
  Out out = co_await std::move(task1);
  if (out.fast) {
    metrics_.run_cache_hits += static_cast<long>(out.point.runs.size());
  } else {
    metrics_.runs_enqueued += out.sub.runs_created;
    metrics_.runs_joined += out.sub.runs_joined;
    metrics_.run_cache_hits += out.sub.runs_cached;
  }
  json j = point_json(out.point);
  if (out.point.classified) {
    j["cached"] = true;
    cache_.put("pk:" + out.point.key, dump(j));
  }
  const bool terminal = out.point.status == "done" || out.point.status == "failed";
  if (terminal) {
    if (out.fast || out.sub.runs_created + out.sub.runs_joined == 0) ++metrics_.point_cache_hits;
    j["cached"] = out.fast || (out.sub.runs_created == 0 && out.sub.runs_joined == 0);
    co_return json_ok(req, 200, j);
  }
  StringResponse r = json_ok(req, 202, j);
  r.set(http::field::location, std::string(kApi) + "points/" + std::to_string(out.point.id));
  co_return r;
}

boost::asio::awaitable<Reply> Api::get_point(Request& req, const std::string& ids) {
  const long long id = parse_id(ids);
  if (auto hit = cache_.get("pid:" + ids)) co_return cached_json(req, *hit);
  auto task2 = db_.run([id](Store& s) { return s.point(id); });
  auto p = co_await std::move(task2);
  if (!p) throw ApiError(404, "not_found", "id", "no point with id " + ids);
  const json j = point_json(*p);
  if (p->classified) cache_.put("pid:" + ids, dump(j));
  co_return json_ok(req, 200, j);
}

boost::asio::awaitable<Reply> Api::post_map(Request& req) {
  const json body = parse_body(req);
  schema::MapSpec spec = map_from_request(body, cfg_.engine_version, cfg_.map_limits);
  const std::size_t npoints = spec.points.size();
  auto task3 = db_.run([spec = std::move(spec)](Store& s) {
    const long long id = s.create_map(spec);
    return s.map(id);
  });
  auto m = co_await std::move(task3);
  json j = {{"id", m->id},
            {"status", m->status},
            {"points", npoints},
            {"runs", m->runs_total},
            {"runs_done", m->runs_done}};
  StringResponse r = json_ok(req, 202, j);
  r.set(http::field::location, std::string(kApi) + "maps/" + std::to_string(m->id));
  co_return r;
}

boost::asio::awaitable<Reply> Api::post_rheology(Request& req) {
  const json body = parse_body(req);
  schema::MapSpec spec = rheology_from_request(body, cfg_.engine_version, cfg_.map_limits);
  const std::size_t levels = spec.points.size();
  auto task = db_.run([spec = std::move(spec)](Store& s) {
    const long long id = s.create_map(spec);
    return s.map(id);
  });
  auto m = co_await std::move(task);
  const std::string id = std::to_string(m->id);
  json j = {{"id", m->id},
            {"status", m->status},
            {"levels", levels},
            {"runs", m->runs_total},
            {"runs_done", m->runs_done},
            {"map", std::string(kApi) + "maps/" + id},
            {"rheology", std::string(kApi) + "rheology/" + id}};
  StringResponse r = json_ok(req, 202, j);
  r.set(http::field::location, std::string(kApi) + "rheology/" + id);
  co_return r;
}

boost::asio::awaitable<Reply> Api::get_rheology(Request& req, const std::string& ids) {
  const long long id = parse_id(ids);
  // on the read connection: the fit reads every centre run's summary
  auto task = db_read_.run([id](Store& s) { return stored_rheology(s, id); });
  auto j = co_await std::move(task);
  if (!j) throw ApiError(404, "not_found", "id", "no map with id " + ids);
  co_return json_ok(req, 200, *j);
}

boost::asio::awaitable<Reply> Api::get_map(Request& req, const std::string& ids,
                                           const std::string& format) {
  const long long id = parse_id(ids);
  if (format != "json" && format != "csv")
    throw ApiError(400, "invalid_parameter", "format", "format must be json or csv");
  auto task4 = db_read_.run([id](Store& s) { return s.map(id); });  // the read connection
  auto m = co_await std::move(task4);
  if (!m) throw ApiError(404, "not_found", "id", "no map with id " + ids);
  if (format == "csv") co_return text_response(req, 200, "text/csv; charset=utf-8", map_csv(*m));
  co_return json_ok(req, 200, map_json(*m));
}

boost::asio::awaitable<Reply> Api::list_maps(Request& req,
                                             const std::map<std::string, std::string>& q) {
  const long limit = query_count(q, "limit", 50, 1, 500);
  const long long before = q.count("before") ? query_count(q, "before", 0, 1, 999999999) : 0;
  // on the read connection: a page of big maps takes a while, and the leases, heartbeats and
  // completions on the writer's thread must not wait for it
  auto task = db_read_.run([limit, before](Store& s) { return s.list_maps(before, limit); });
  auto [total, maps] = co_await std::move(task);
  json list = json::array();
  for (const auto& m : maps) list.push_back(map_list_entry(m));
  json page = {{"maps", std::move(list)}, {"total", total}};
  page["next_before"] = static_cast<long>(maps.size()) == limit && !maps.empty()
                            ? json(maps.back().id)
                            : json(nullptr);
  co_return json_ok(req, 200, page);
}

boost::asio::awaitable<Reply> Api::delete_map(Request& req, const std::string& ids) {
  const long long id = parse_id(ids);
  auto task5 = db_.run([id](Store& s) { return s.cancel_map(id); });
  auto c = co_await std::move(task5);
  if (!c.found) throw ApiError(404, "not_found", "id", "no map with id " + ids);
  co_return json_ok(req, 200,
                    {{"id", id},
                     {"status", "cancelled"},
                     {"already_cancelled", c.already},
                     {"runs_cancelled", c.runs_cancelled}});
}

// ---- runs ----------------------------------------------------------------------------------

boost::asio::awaitable<Reply> Api::get_run(Request& req, const std::string& key) {
  check_key(key);
  if (auto hit = cache_.get("run:" + key)) co_return cached_json(req, *hit);
  auto task6 = db_.run([key](Store& s) {
    auto r = s.run(key);
    std::optional<json> cp;
    if (r && r->status != "done") cp = s.last_checkpoint(key);
    return std::make_pair(std::move(r), std::move(cp));
  });
  auto [r, cp] = co_await std::move(task6);
  if (!r) throw ApiError(404, "not_found", "key", "no run with key " + key);
  json j = run_json(*r);
  if (cp) j["checkpoint"] = *cp;  // a lease of the run resumes from here
  if (r->status == "done") cache_.put("run:" + key, dump(j));
  co_return json_ok(req, 200, j);
}

boost::asio::awaitable<Reply> Api::get_run_file(Request& req, const std::string& key,
                                                const std::string& kind) {
  check_key(key);
  auto task7 = db_.run([key](Store& s) { return s.run(key); });
  auto r = co_await std::move(task7);
  if (!r) throw ApiError(404, "not_found", "key", "no run with key " + key);
  if (r->status != "done" || r->h5_path.empty())
    throw ApiError(404, "not_found", "key", "run " + key + " is " + r->status + "; no file yet");
  const fs::path p = cfg_.results_dir / (kind == "h5" ? r->h5_path : r->h5_path + ".xdmf");
  http::file_body::value_type file;
  boost::beast::error_code ec;
  file.open(p.c_str(), boost::beast::file_mode::scan, ec);
  if (ec)
    throw ApiError(404, "not_found", "key", "the " + kind + " file of run " + key + " is missing");
  FileResponse res{http::status::ok, req.version()};
  res.set(http::field::content_type, kind == "h5" ? "application/x-hdf5" : "application/xml");
  res.set(http::field::content_disposition,
          "attachment; filename=\"" + key + (kind == "h5" ? ".h5" : ".h5.xdmf") + "\"");
  res.keep_alive(req.keep_alive());
  res.body() = std::move(file);
  res.prepare_payload();
  co_return res;
}

// The stress time series of a done run, read from its HDF5 file, with the steady-state window
// the summary's means come from ([transient_strain, strain]). Long series are thinned to at
// most max_points rows by keeping every stride-th row (and the last), never averaged.
boost::asio::awaitable<Reply> Api::get_run_timeseries(Request& req, const std::string& key,
                                                      const std::map<std::string, std::string>& q) {
  check_key(key);
  const long max_points = query_count(q, "max_points", 2000, 10, 1000000);
  auto task = db_.run([key](Store& s) { return s.run(key); });
  auto r = co_await std::move(task);
  if (!r) throw ApiError(404, "not_found", "key", "no run with key " + key);
  if (r->status != "done" || r->h5_path.empty())
    throw ApiError(404, "not_found", "key",
                   "run " + key + " is " + r->status + "; its time series exists once it is done");
  io::RunFileContents f;
  try {
    f = io::read_run_file((cfg_.results_dir / r->h5_path).string());
  } catch (const std::exception& e) {
    // the reader's message names the file's absolute path: the log gets it, the client not
    std::fprintf(stderr, "regimemap serve: run %s: %s\n", key.c_str(), e.what());
    throw ApiError(404, "not_found", "key",
                   "the HDF5 file of run " + key + " cannot be read (the server log says why)");
  }
  const std::vector<double>& strain = f.series["strain"];
  const std::size_t n = strain.size();
  const std::size_t stride = n > static_cast<std::size_t>(max_points)
                                 ? (n + static_cast<std::size_t>(max_points) - 2) /
                                       static_cast<std::size_t>(max_points - 1)
                                 : 1;
  std::vector<std::size_t> rows;
  for (std::size_t i = 0; i < n; i += stride) rows.push_back(i);
  if (n && rows.back() != n - 1) rows.push_back(n - 1);
  auto pick = [&](const std::vector<double>& v) {
    json a = json::array();
    for (std::size_t i : rows)
      a.push_back(i < v.size() && std::isfinite(v[i]) ? json(v[i]) : json(nullptr));
    return a;
  };
  json series = json::object();
  for (const char* name : {"stress_yy", "stress_xy", "stress_xx", "stress_zz", "nu", "coordination",
                           "contact_time_ratio"})
    if (f.series.count(name)) series[name] = pick(f.series[name]);
  const json& sm = r->summary;
  const double end = n ? strain.back() : 0.0;
  const double start =
      sm.contains("transient_strain") && sm["transient_strain"].is_number()
          ? sm["transient_strain"].get<double>()
          : (f.steady_start_row < static_cast<int>(n) ? strain[f.steady_start_row] : end);
  json steady = {
      {"start_strain", start},
      {"end_strain", sm.contains("strain") && sm["strain"].is_number() ? sm["strain"] : json(end)},
      {"start_row", f.steady_start_row}};
  for (const char* c : {"yy", "xy"}) {
    if (sm.contains("stress") && sm["stress"].contains(c))
      steady["mean"][std::string("stress_") + c] = sm["stress"][c];
    if (sm.contains("stress_se") && sm["stress_se"].contains(c))
      steady["se"][std::string("stress_") + c] = sm["stress_se"][c];
  }
  const json j = {{"key", key},
                  {"source", "h5"},
                  {"rows", n},
                  {"stride", stride},
                  {"strain", pick(strain)},
                  {"series", std::move(series)},
                  {"steady", std::move(steady)}};
  // not kept in cache_: a series is ~100x a summary, and reading it back costs milliseconds
  co_return json_ok(req, 200, j);
}

// ---- worker endpoints ----------------------------------------------------------------------

boost::asio::awaitable<Reply> Api::worker_lease(Request& req) {
  const json body = parse_body(req);
  const std::string worker = string_field(body, "worker", 200);
  if (worker.empty() || worker.find_first_of("\r\n\t") != std::string::npos)
    throw ApiError(400, "invalid_parameter", "worker", "worker must be a non-empty printable id");
  const std::string ev = string_field(body, "engine_version", 200, false);
  if (!ev.empty() && ev != cfg_.engine_version)
    throw ApiError(409, "engine_version_mismatch", "engine_version",
                   "this server queues runs for engine " + cfg_.engine_version + ", not " + ev);
  const double secs = cfg_.lease_seconds;
  const std::string version = cfg_.engine_version;
  auto task8 =
      db_.run([worker, secs, version](Store& s) { return s.lease(worker, secs, version); });
  auto l = co_await std::move(task8);
  if (!l) {
    StringResponse r{http::status::no_content, req.version()};
    r.keep_alive(req.keep_alive());
    r.prepare_payload();
    co_return r;
  }
  ++metrics_.leases;
  std::error_code ec;
  const bool resumable = fs::exists(checkpoint_file(l->key), ec);
  co_return json_ok(
      req, 200,
      {{"key", l->key},
       {"checkpoint",
        resumable ? json(std::string(kApi) + "worker/runs/" + l->key + "/checkpoint") : json()},
       {"token", l->token},
       {"params", json::parse(l->params_json)},
       {"engine_version", l->engine_version},
       {"attempt", l->attempt},
       {"lease_seconds", secs},
       {"heartbeat_seconds", std::min(5.0, secs / 3)}});
}

boost::asio::awaitable<Reply> Api::worker_heartbeat(Request& req) {
  const json body = parse_body(req);
  const std::string key = string_field(body, "key", 64), token = string_field(body, "token", 32);
  check_key(key);
  check_token(token);
  json progress = body.contains("progress") ? body["progress"] : json(nullptr);
  if (!progress.is_null() && !progress.is_object())
    throw ApiError(400, "invalid_parameter", "progress", "progress must be an object");
  const double secs = cfg_.lease_seconds;
  auto task9 = db_.run(
      [key, token, progress, secs](Store& s) { return s.heartbeat(key, token, progress, secs); });
  auto o = co_await std::move(task9);
  if (o == schema::Outcome::not_found) throw ApiError(404, "not_found", "key", "no such run");
  if (o == schema::Outcome::stale)
    throw ApiError(409, "lease_lost", "token", "the lease on this run is gone; stop the run");
  co_return json_ok(req, 200, {{"ok", true}, {"lease_seconds", secs}});
}

boost::asio::awaitable<std::optional<std::variant<Upload, StringResponse>>> Api::begin_upload(
    const http::request_header<>& h) {
  using Result = std::optional<std::variant<Upload, StringResponse>>;
  const std::string target(h.target());
  const std::string prefix = std::string(kApi) + "worker/runs/";
  if (h.method() != http::verb::put || target.rfind(prefix, 0) != 0) co_return Result{};
  const unsigned v = h.version();
  int status = 0;
  std::string code, field, detail;
  Upload u;
  try {
    const std::string path = target.substr(0, target.find('?'));
    const std::vector<std::string> s = split_path(path.substr(std::string(kApi).size() - 1));
    if (s.size() != 4 || (s[3] != "h5" && s[3] != "xdmf" && s[3] != "checkpoint"))
      throw ApiError(404, "not_found", "path",
                     "uploads go to " + prefix + "{key}/h5, /xdmf or /checkpoint");
    u.key = s[2];
    u.kind = s[3];
    check_key(u.key);
    u.token = std::string(h["X-Lease-Token"]);
    check_token(u.token, "X-Lease-Token");
  } catch (const ApiError& e) {
    status = e.status;
    code = e.code;
    field = e.field;
    detail = e.what();
  }
  if (status) co_return Result{error(v, false, status, code, field, detail)};
  auto task = db_.run([k = u.key, t = u.token](Store& st) { return st.lease_valid(k, t); });
  const bool valid = co_await std::move(task);
  if (!valid)
    co_return Result{
        error(v, false, 409, "lease_lost", "X-Lease-Token", "the lease on this run is gone")};
  static std::atomic<unsigned long> serial{0};
  fs::create_directories(cfg_.results_dir / ".staging");
  u.part = staging(u.key, u.token, u.kind).string() + "." + std::to_string(++serial) + ".part";
  co_return Result{std::move(u)};
}

boost::asio::awaitable<Reply> Api::finish_upload(const Upload& u, unsigned version,
                                                 bool keep_alive) {
  std::error_code ec;
  const auto bytes = fs::file_size(u.part, ec);
  char magic[8] = {};
  {
    std::ifstream f(u.part, std::ios::binary);
    f.read(magic, sizeof magic);
  }
  if (u.kind != "xdmf" && (ec || std::string(magic, 8) != std::string("\x89HDF\r\n\x1a\n", 8))) {
    fs::remove(u.part, ec);
    co_return error(version, keep_alive, 400, "invalid_parameter", "body",
                    "the body is not an HDF5 file");
  }
  auto task = db_.run([k = u.key, t = u.token](Store& st) { return st.lease_valid(k, t); });
  const bool valid = co_await std::move(task);
  if (!valid) {
    fs::remove(u.part, ec);
    co_return error(version, keep_alive, 409, "lease_lost", "X-Lease-Token",
                    "the lease on this run is gone");
  }
  if (u.kind == "checkpoint") co_return co_await store_checkpoint(u, version, keep_alive, bytes);
  fs::rename(u.part, staging(u.key, u.token, u.kind), ec);
  if (ec) {
    fs::remove(u.part, ec);
    co_return error(version, keep_alive, 500, "internal", "", "cannot stage the upload");
  }
  co_return json_response(version, keep_alive, 200, {{"stored", bytes}});
}

// A checkpoint upload, once its lease is checked: it must be a checkpoint of this run (its
// parameters reproduce the key, every array has its shape; the arrays are not read, so memory
// stays flat whatever the file claims) before it replaces the run's previous one.
boost::asio::awaitable<Reply> Api::store_checkpoint(const Upload& u, unsigned version,
                                                    bool keep_alive, std::uintmax_t bytes) {
  std::error_code ec;
  double strain = 0;
  std::string invalid;
  try {
    const io::CheckpointInfo cp = io::inspect_checkpoint(u.part.string());
    if (cp.key != u.key) invalid = "the checkpoint is of another run (or another engine version)";
    strain = cp.strain;
  } catch (const std::exception&) {
    invalid = "the body is not a readable checkpoint";
  }
  if (!invalid.empty()) {
    fs::remove(u.part, ec);
    co_return error(version, keep_alive, 422, "invalid_checkpoint", "body", invalid);
  }
  const nlohmann::json detail = {{"strain", strain}, {"bytes", bytes}};
  const fs::path dest = checkpoint_file(u.key);
  fs::create_directories(dest.parent_path(), ec);
  auto task = db_.run([k = u.key, t = u.token, detail, part = u.part, dest](Store& st) {
    // on the DB thread, where leases change: a lease lost meanwhile leaves the checkpoint in
    // place alone, and a checkpoint in place has its event
    if (!st.lease_valid(k, t)) return false;
    std::error_code e;
    fs::rename(part, dest, e);
    return !e && st.checkpoint(k, t, detail) == schema::Outcome::ok;
  });
  const bool stored = co_await std::move(task);
  fs::remove(u.part, ec);
  if (!stored)
    co_return error(version, keep_alive, 409, "lease_lost", "X-Lease-Token",
                    "the lease on this run is gone");
  co_return json_response(version, keep_alive, 200, {{"stored", bytes}, {"strain", strain}});
}

boost::asio::awaitable<Reply> Api::worker_get_checkpoint(Request& req, const std::string& key) {
  check_key(key);
  const std::string token(req["X-Lease-Token"]);
  check_token(token, "X-Lease-Token");
  auto task = db_.run([key, token](Store& st) { return st.lease_valid(key, token); });
  if (!co_await std::move(task))
    throw ApiError(409, "lease_lost", "X-Lease-Token", "the lease on this run is gone");
  http::file_body::value_type file;
  boost::beast::error_code ec;
  file.open(checkpoint_file(key).c_str(), boost::beast::file_mode::scan, ec);
  if (ec) throw ApiError(404, "not_found", "key", "run " + key + " has no checkpoint");
  FileResponse res{http::status::ok, req.version()};
  res.set(http::field::content_type, "application/x-hdf5");
  res.keep_alive(req.keep_alive());
  res.body() = std::move(file);
  res.prepare_payload();
  co_return res;
}

// Empty if the completion holds up: the summary is a run summary, its parameters reproduce
// the leased key (with this server's engine version), and the uploaded HDF5 file opens and
// carries the same summary. Otherwise what is wrong, in words.
std::string Api::invalid_result(const std::string& key, const json& summary,
                                const fs::path& h5) const {
  engine::RunSummary rs;
  try {
    rs = io::summary_from_json(summary);
  } catch (const std::exception& e) {
    return std::string("the summary is not a run summary: ") + e.what();
  }
  if (schema::run_key(rs.params, cfg_.engine_version) != key)
    return "the summary's parameters (and engine version " + rs.engine_version +
           ") do not reproduce the leased run's key";
  json in_file;
  try {
    in_file = json::parse(io::read_run_file(h5.string()).summary_json);
  } catch (const std::exception&) {
    return "the uploaded HDF5 file is not a readable run file";
  }
  for (const char* k : {"key", "status", "steps", "strain", "stress", "stress_se", "params"})
    if (in_file.value(k, json()) != summary.value(k, json()))
      return std::string("the run file's summary differs from the one sent (") + k + ")";
  return "";
}

boost::asio::awaitable<Reply> Api::worker_complete(Request& req) {
  const json body = parse_body(req);
  const std::string key = string_field(body, "key", 64), token = string_field(body, "token", 32);
  check_key(key);
  check_token(token);
  if (!body.contains("summary") || !body["summary"].is_object())
    throw ApiError(400, "invalid_parameter", "summary", "summary must be the run summary object");
  const json& summary = body["summary"];
  if (summary.value("key", std::string()) != key)
    throw ApiError(400, "invalid_parameter", "summary.key", "summary.key must equal key");
  const std::string st = summary.value("status", std::string());
  if (st != "converged" && st != "strain_limit")
    throw ApiError(400, "invalid_parameter", "summary.status",
                   "summary.status must be converged or strain_limit; report failures to "
                   "/api/v1/worker/fail");
  const fs::path h5 = staging(key, token, "h5"), xdmf = staging(key, token, "xdmf");
  const fs::path final_h5 = cfg_.results_dir / (key + ".h5");
  // The staged file exists only if this token's holder uploaded it (the upload checks the
  // lease). Before it becomes the run's result for good, the claim is checked; a result that
  // does not hold up is a failed attempt, and the run goes back to the queue.
  if (fs::exists(h5)) {
    const std::string invalid = invalid_result(key, summary, h5);
    if (!invalid.empty()) {
      auto task =
          db_.run([=](Store& s) { return s.fail(key, token, "invalid result: " + invalid); });
      co_await std::move(task);
      std::error_code ec;
      fs::remove(h5, ec);
      fs::remove(xdmf, ec);
      ++metrics_.failures;
      throw ApiError(422, "invalid_result", "summary", invalid);
    }
  }
  auto task11 = db_.run([=](Store& s) {
    if (s.lease_valid(key, token) && !fs::exists(h5))
      throw ApiError(409, "missing_upload", "h5",
                     "upload the HDF5 file (PUT /api/v1/worker/runs/{key}/h5) before completing");
    return s.complete(key, token, summary, key + ".h5", [&]() {
      fs::rename(h5, final_h5);
      if (fs::exists(xdmf)) fs::rename(xdmf, final_h5.string() + ".xdmf");
    });
  });
  auto o = co_await std::move(task11);
  std::error_code ec;
  fs::remove(h5, ec);
  fs::remove(xdmf, ec);
  switch (o) {
    case schema::Outcome::ok:
      ++metrics_.completions;
      fs::remove(checkpoint_file(key), ec);  // done for good: nothing resumes it
      co_return json_ok(req, 200, {{"status", "done"}, {"duplicate", false}});
    case schema::Outcome::duplicate:
      co_return json_ok(req, 200, {{"status", "done"}, {"duplicate", true}});
    case schema::Outcome::stale:
      ++metrics_.stale_results;
      throw ApiError(409, "lease_lost", "token",
                     "the lease on this run is gone; the result was discarded");
    case schema::Outcome::not_found:
      break;
  }
  throw ApiError(404, "not_found", "key", "no such run");
}

boost::asio::awaitable<Reply> Api::worker_fail(Request& req) {
  const json body = parse_body(req);
  const std::string key = string_field(body, "key", 64), token = string_field(body, "token", 32);
  check_key(key);
  check_token(token);
  std::string reason = string_field(body, "reason", 64 * 1024);
  if (reason.empty()) reason = "no reason given";
  if (reason.size() > 4000) reason = reason.substr(0, 4000) + "...";
  auto task12 = db_.run([=](Store& s) { return s.fail(key, token, reason); });
  auto r = co_await std::move(task12);
  if (r.outcome == schema::Outcome::not_found)
    throw ApiError(404, "not_found", "key", "no such run");
  if (r.outcome == schema::Outcome::stale) {
    ++metrics_.stale_results;
    throw ApiError(409, "lease_lost", "token", "the lease on this run is gone");
  }
  ++metrics_.failures;
  json j = {{"status", r.status}};
  if (r.status == "queued") j["retry_at"] = r.retry_at;
  co_return json_ok(req, 200, j);
}

boost::asio::awaitable<Reply> Api::worker_release(Request& req) {
  const json body = parse_body(req);
  const std::string key = string_field(body, "key", 64), token = string_field(body, "token", 32);
  check_key(key);
  check_token(token);
  auto task13 = db_.run([=](Store& s) { return s.release(key, token); });
  auto o = co_await std::move(task13);
  if (o == schema::Outcome::not_found) throw ApiError(404, "not_found", "key", "no such run");
  if (o == schema::Outcome::stale)
    throw ApiError(409, "lease_lost", "token", "the lease on this run is gone");
  co_return json_ok(req, 200, {{"status", "queued"}});
}

// ---- health, metrics, static files ---------------------------------------------------------

boost::asio::awaitable<Reply> Api::health(Request& req) {
  auto task14 =
      db_.run([](Store& s) { return std::make_pair(s.run_counts(), s.slurm_task_counts()); });
  auto [counts, slurm] = co_await std::move(task14);
  const double up =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
  co_return json_ok(req, 200,
                    {{"status", "ok"},
                     {"engine_version", cfg_.engine_version},
                     {"workers", workers_alive_ ? workers_alive_() : 0},
                     {"runs", counts},
                     {"slurm_tasks", slurm},
                     {"uptime_seconds", up}});
}

boost::asio::awaitable<Reply> Api::metrics(Request& req) {
  auto task15 = db_.run([](Store& s) {
    Metrics::Gauges x;
    x.runs_by_state = s.run_counts();
    x.lease_owners = s.active_lease_owners();
    x.slurm_tasks_by_state = s.slurm_task_counts();
    return x;
  });
  Metrics::Gauges g = co_await std::move(task15);
  g.workers = workers_alive_ ? workers_alive_() : 0;
  g.uptime_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
  co_return text_response(req, 200, "text/plain; version=0.0.4; charset=utf-8", metrics_.render(g));
}

Reply Api::static_file(Request& req, const std::string& raw) {
  auto not_found = [&]() -> Reply {
    return error(req.version(), req.keep_alive(), 404, "not_found", "path", "no such file: " + raw);
  };
  if (cfg_.web_dir.empty()) return not_found();
  auto decoded = percent_decode(raw);
  if (!decoded || decoded->find('\\') != std::string::npos)
    throw ApiError(400, "bad_request", "path", "malformed path");
  std::string rel = decoded->substr(1);
  for (const std::string& seg : split_path(*decoded))
    if (seg == ".." || seg == ".")
      throw ApiError(400, "bad_request", "path", "path segments . and .. are not allowed");
  if (rel.empty() || rel.back() == '/') rel += "index.html";
  std::error_code ec;
  const fs::path root = fs::weakly_canonical(cfg_.web_dir, ec);
  const fs::path p = fs::weakly_canonical(root / rel, ec);
  if (ec) return not_found();
  const std::string ps = p.string(), rs = root.string() + "/";
  if (ps.compare(0, rs.size(), rs) != 0 || !fs::is_regular_file(p, ec)) return not_found();
  http::file_body::value_type file;
  boost::beast::error_code bec;
  file.open(p.c_str(), boost::beast::file_mode::scan, bec);
  if (bec) return not_found();
  FileResponse res{http::status::ok, req.version()};
  res.set(http::field::content_type, content_type_for(p));
  res.keep_alive(req.keep_alive());
  res.body() = std::move(file);
  res.prepare_payload();
  return res;
}

}  // namespace regimemap::server
