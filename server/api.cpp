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

#include "calibrate/calibration.hpp"
#include "engine/params.hpp"
#include "io/checkpoint.hpp"
#include "io/run_file.hpp"
#include "io/summary_json.hpp"
#include "regime/flow_map.hpp"
#include "regime/regime_json.hpp"
#include "schema/canonical.hpp"
#include "server/api_util.hpp"
#include "server/classify_point.hpp"
#include "server/rheology.hpp"
#include "server/store/store.hpp"
#include "server/views.hpp"

namespace regimemap::embedded {
std::vector<std::pair<std::string, std::string>> openapi_files();
}

namespace regimemap::server {

namespace fs = std::filesystem;
using nlohmann::json;
using schema::Store;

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
         DbThread* db_read, DbThread* db_health)
    : cfg_(std::move(c)),
      db_(db),
      db_read_(db_read ? *db_read : db),
      db_health_(db_health ? *db_health : db),
      metrics_(m),
      workers_alive_(std::move(workers_alive)),
      started_(std::chrono::steady_clock::now()) {
  if (!cfg_.calibrations_dir.empty())
    calibrations_ = std::make_unique<Calibrations>(cfg_.calibrations_dir, "/proc/self/exe",
                                                   cfg_.max_calibrations);
  if (!cfg_.yieldloci_dir.empty())
    yield_loci_ =
        std::make_unique<YieldLoci>(cfg_.yieldloci_dir, "/proc/self/exe", cfg_.max_yieldloci,
                                    cfg_.max_run_cpu_hours, cfg_.engine_version);
}

void Api::reap_children() {
  if (calibrations_) calibrations_->reap();
  if (yield_loci_) yield_loci_->reap();
}

void Api::set_self_url(const std::string& url) {
  if (calibrations_) calibrations_->set_service(url, cfg_.token);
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
  // DNS rebinding: a page whose own name now resolves to this server would be same-origin
  // with it; the Host header says which name the browser used
  const std::string host(h[http::field::host]);
  if ((h.version() >= 11 || !host.empty()) && !host_allowed(host, cfg_.allowed_hosts))
    return error(h.version(), false, 403, "host_not_allowed", "Host",
                 host.empty() ? "the request has no Host header"
                              : "this server does not answer to the name '" + host.substr(0, 200) +
                                    "'; use its address, localhost, or start it with "
                                    "--allowed-host NAME");
  // CSRF: a write from a page of another origin (browsers name it; other clients send none)
  if (h.method() != http::verb::get && h.method() != http::verb::head) {
    const auto origin = h.find(http::field::origin);
    const std::string site(h["Sec-Fetch-Site"]);
    if ((origin != h.end() && !same_origin(std::string(origin->value()), host)) ||
        (origin == h.end() && (site == "cross-site" || site == "same-site")))
      return error(h.version(), false, 403, "cross_origin", "Origin",
                   "writes are taken from this server's own page or from clients that are not "
                   "browsers, not from a page of another origin");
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
  if (target.rfind(std::string(kApi) + "yieldloci", 0) == 0)  // so does a tester's export
    return std::max<std::size_t>(cfg_.body_limit, 1024 * 1024);
  return cfg_.body_limit;
}

// The latest checkpoint of a run not yet done (a worker that leases the run resumes from it).
fs::path Api::checkpoint_file(const std::string& key) const {
  return cfg_.results_dir / ".checkpoints" / (key + ".h5");
}

fs::path Api::lease_results_dir(const std::string& key, const std::string& token) const {
  return cfg_.results_dir / key / token;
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
    // nlohmann's words without its tag ("[json.exception.type_error.302] "): what was wrong
    status = 400;
    code = "bad_request";
    field = "body";
    std::string what = e.what();
    if (const auto tag = what.find("] ");
        what.rfind("[json.exception.", 0) == 0 && tag != std::string::npos)
      what = what.substr(tag + 2);
    detail = "a value in the request body has the wrong type or shape: " + what;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "regimemap serve: internal error on %s: %s\n",
                 std::string(req.target()).c_str(), e.what());
    status = 500;
    code = "internal";
    detail = e.what();
  }
  co_return error(v, ka, status, code, field, detail);
}

// The endpoints under /api/v1/, one row each: the path's segments ("{}" matches any one) and
// the handler of each method it takes. The 405 answer's list of allowed methods comes from the
// same row; `streamed` names a method whose request never reaches here (PUT uploads stream to a
// file first, server/http_server.cpp).
boost::asio::awaitable<Reply> Api::route(Request& req) {
  const std::string target(req.target());
  const std::size_t qpos = target.find('?');
  const std::string path = target.substr(0, qpos);
  const Query query = qpos == std::string::npos ? Query{} : parse_query(target.substr(qpos + 1));
  const http::verb m = req.method();
  auto refuse = [&](const std::string& allowed) {
    throw ApiError(405, "method_not_allowed", "method",
                   std::string(req.method_string()) + " is not allowed here; allowed: " + allowed);
  };
  if (path.empty() || path[0] != '/')
    throw ApiError(400, "bad_request", "path", "the request target must be an absolute path");
  if (path == "/metrics") {
    if (m != http::verb::get) refuse("GET");
    co_return co_await metrics(req);
  }
  if (path.rfind(kApi, 0) != 0) {
    if (m != http::verb::get) refuse("GET");
    co_return static_file(req, path);
  }
  const Segments s = split_path(path.substr(std::string(kApi).size() - 1));

  using Handler =
      std::function<boost::asio::awaitable<Reply>(Api&, Request&, const Segments&, const Query&)>;
  struct Method {
    http::verb verb;
    Handler run;
  };
  struct Route {
    std::vector<std::string> pattern;
    std::vector<Method> methods;
    const char* streamed = nullptr;
  };
  using V = http::verb;
  using R = Request;
  using S = Segments;
  using Q = Query;
  static const std::vector<Route> routes = {
      {{"health"}, {{V::get, [](Api& a, R& r, const S&, const Q&) { return a.health(r); }}}},
      {{"openapi.json"}, {{V::get, [](Api& a, R& r, const S&, const Q&) { return a.openapi(r); }}}},
      {{"points"}, {{V::post, [](Api& a, R& r, const S&, const Q&) { return a.post_point(r); }}}},
      {{"points", "{}"},
       {{V::get, [](Api& a, R& r, const S& s, const Q&) { return a.get_point(r, s[1]); }}}},
      {{"maps"},
       {{V::get, [](Api& a, R& r, const S&, const Q& q) { return a.list_maps(r, q); }},
        {V::post, [](Api& a, R& r, const S&, const Q&) { return a.post_map(r); }}}},
      {{"maps", "{}"},
       {{V::get, [](Api& a, R& r, const S& s, const Q& q) { return a.get_map(r, s[1], q); }},
        {V::delete_, [](Api& a, R& r, const S& s, const Q&) { return a.delete_map(r, s[1]); }}}},
      {{"maps", "{}", "rheology"},
       {{V::get, [](Api& a, R& r, const S& s, const Q&) { return a.get_rheology(r, s[1]); }}}},
      {{"rheology"},
       {{V::post, [](Api& a, R& r, const S&, const Q&) { return a.post_rheology(r); }}}},
      {{"rheology", "{}"},
       {{V::get, [](Api& a, R& r, const S& s, const Q&) { return a.get_rheology(r, s[1]); }}}},
      {{"runs"}, {{V::post, [](Api& a, R& r, const S&, const Q&) { return a.post_runs(r); }}}},
      {{"runs", "{}"},
       {{V::get, [](Api& a, R& r, const S& s, const Q&) { return a.get_run(r, s[1]); }}}},
      {{"runs", "{}", "timeseries"},
       {{V::get,
         [](Api& a, R& r, const S& s, const Q& q) { return a.get_run_timeseries(r, s[1], q); }}}},
      {{"runs", "{}", "h5"},
       {{V::get,
         [](Api& a, R& r, const S& s, const Q&) { return a.get_run_file(r, s[1], s[2]); }}}},
      {{"runs", "{}", "xdmf"},
       {{V::get,
         [](Api& a, R& r, const S& s, const Q&) { return a.get_run_file(r, s[1], s[2]); }}}},
      {{"calibrations"},
       {{V::post, [](Api& a, R& r, const S& s,
                     const Q&) { return a.calibration(r, s, estimate_only(r)); }}}},
      {{"calibrations", "{}"},
       {{V::get, [](Api& a, R& r, const S& s, const Q&) { return a.calibration(r, s); }},
        {V::delete_,
         [](Api& a, R& r, const S& s, const Q&) { return a.cancel_calibration(r, s[1]); }}}},
      // a calibration process's own queue calls (its --server has this prefix)
      {{"calibrations", "{}", "api", "v1", "runs"},
       {{V::post, [](Api& a, R& r, const S& s, const Q&) { return a.post_runs(r, s[1]); }}}},
      {{"calibrations", "{}", "api", "v1", "runs", "{}"},
       {{V::get, [](Api& a, R& r, const S& s, const Q&) { return a.get_run(r, s[5]); }}}},
      {{"calibrations", "{}", "{}"},
       {{V::get, [](Api& a, R& r, const S& s, const Q&) { return a.calibration(r, s); }}}},
      {{"yieldloci"},
       {{V::post, [](Api& a, R& r, const S& s, const Q&) { return a.yield_locus(r, s); }}}},
      {{"yieldloci", "{}"},
       {{V::get, [](Api& a, R& r, const S& s, const Q&) { return a.yield_locus(r, s); }}}},
      {{"worker", "lease"},
       {{V::post, [](Api& a, R& r, const S&, const Q&) { return a.worker_lease(r); }}}},
      {{"worker", "heartbeat"},
       {{V::post, [](Api& a, R& r, const S&, const Q&) { return a.worker_heartbeat(r); }}}},
      {{"worker", "complete"},
       {{V::post, [](Api& a, R& r, const S&, const Q&) { return a.worker_complete(r); }}}},
      {{"worker", "fail"},
       {{V::post, [](Api& a, R& r, const S&, const Q&) { return a.worker_fail(r); }}}},
      {{"worker", "release"},
       {{V::post, [](Api& a, R& r, const S&, const Q&) { return a.worker_release(r); }}}},
      {{"worker", "runs", "{}", "checkpoint"},
       {{V::get,
         [](Api& a, R& r, const S& s, const Q&) { return a.worker_get_checkpoint(r, s[2]); }}},
       "PUT"},
      {{"worker", "runs", "{}", "h5"}, {}, "PUT"},
      {{"worker", "runs", "{}", "xdmf"}, {}, "PUT"},
  };
  for (const Route& r : routes) {
    if (r.pattern.size() != s.size()) continue;
    bool match = true;
    for (std::size_t i = 0; i < s.size() && match; ++i)
      match = r.pattern[i] == "{}" || r.pattern[i] == s[i];
    if (!match) continue;
    std::string allowed;
    for (const Method& x : r.methods) {
      if (x.verb == m) {
        auto task = x.run(*this, req, s, query);
        co_return co_await std::move(task);
      }
      allowed += (allowed.empty() ? "" : ", ") + std::string(http::to_string(x.verb));
    }
    if (r.streamed) allowed += (allowed.empty() ? "" : ", ") + std::string(r.streamed);
    refuse(allowed);
  }
  throw ApiError(404, "not_found", "path", "no such endpoint: " + path);
}

boost::asio::awaitable<Reply> Api::openapi(Request& req) {
  // the compiled-in document, with the run parameters' schema made from the parameter table
  static const std::string doc = [] {
    for (auto& [name, text] : embedded::openapi_files())
      if (name == "openapi.json") {
        nlohmann::json j = nlohmann::json::parse(text);
        j["components"]["schemas"]["RunParameters"] = schema::run_params_openapi();
        nlohmann::json& cal = j["paths"]["/api/v1/calibrations"]["post"]["requestBody"]["content"]
                               ["application/json"]["schema"]["properties"];
        cal["candidates"]["items"]["enum"] = calibrate::candidate_names();
        // what the page shows beside each (calibrate/candidates.cpp, the one table)
        nlohmann::json labels = nlohmann::json::object();
        for (const calibrate::Candidate& c : calibrate::candidate_table()) labels[c.name] = c.label;
        cal["candidates"]["items"]["x-labels"] = labels;
        // the defaults are the calibration's own (calibrate/calibration.hpp)
        const calibrate::CalibrationOptions dflt;
        cal["particles"]["default"] = dflt.particles;
        cal["max_strain"]["default"] = dflt.max_strain;
        cal["target_se"]["default"] = dflt.target_se;
        cal["run_budget"]["default"] = dflt.run_budget;
        cal["max_particles"]["default"] = dflt.max_particles;
        cal["max_row_noise"]["default"] = dflt.max_row_noise;
        // the simulated yield locus' settings: the table `yieldlocus --simulate` makes its
        // flags from (cli/yieldlocus_simulate.cpp), and the run parameters it takes
        j["components"]["schemas"]["YieldLocusSimulate"] = YieldLoci::simulate_openapi();
        return j.dump(1);
      }
    return std::string("{}");
  }();
  co_return text_response(req, 200, "application/json", doc);
}

}  // namespace regimemap::server
