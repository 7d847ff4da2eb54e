// The HTTP API of `regimemap serve` (a route table, validation, JSON errors); see openapi.json.
// Handlers run on the network threads and hand every SQLite access to the DbThread.
#pragma once
#include <boost/asio/awaitable.hpp>
#include <boost/beast/http.hpp>
#include <chrono>
#include <deque>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <shared_mutex>
#include <string>
#include <unordered_map>
#include <variant>
#include <vector>

#include "server/blocking_pool.hpp"
#include "server/calibrations.hpp"
#include "server/db_thread.hpp"
#include "server/metrics.hpp"
#include "server/requests.hpp"
#include "server/yield_loci.hpp"

namespace regimemap::server {

namespace http = boost::beast::http;

using Request = http::request<http::string_body>;
using StringResponse = http::response<http::string_body>;
using FileResponse = http::response<http::file_body>;
using Reply = std::variant<StringResponse, FileResponse>;
using Segments = std::vector<std::string>;         // a path's segments after /api/v1/
using Query = std::map<std::string, std::string>;  // its query parameters

struct ApiConfig {
  // a run's files in <key>/<lease token>/ (<key>.h5, <key>.h5.xdmf; runs done before
  // 2026-12-22 as <key>.h5 at the top); uploads in .staging/, runs' checkpoints in .checkpoints/
  std::filesystem::path results_dir;
  std::filesystem::path web_dir;  // static files at /; empty: none
  std::string token;              // empty: no authentication
  double lease_seconds = 30;
  std::string engine_version;
  std::size_t body_limit = 64 * 1024;               // JSON requests
  std::size_t upload_limit = std::size_t(1) << 30;  // PUT of run files by workers
  MapLimits map_limits;
  std::filesystem::path calibrations_dir;  // one folder per calibration; empty: endpoint off
  int max_calibrations = 2;                // calibration processes at once
  std::filesystem::path yieldloci_dir;     // one folder per simulated yield locus; empty: off
  int max_yieldloci = 2;                   // simulated yield-locus processes at once
  double max_run_cpu_hours = 24;           // a run estimated over it is refused (422 cost)
  // names the Host header may carry besides IP literals and localhost ("*": any)
  std::vector<std::string> allowed_hosts;
};

// Finished answers never change (a classified point, a done run): their JSON is kept in memory
// so repeated questions skip the DB thread. Bounded: cleared when full.
class ResponseCache {
 public:
  explicit ResponseCache(std::size_t max_entries = 100000) : max_(max_entries) {}
  std::optional<std::string> get(const std::string& key) const;
  void put(const std::string& key, std::string body);

 private:
  mutable std::shared_mutex mu_;
  std::unordered_map<std::string, std::string> map_;
  std::size_t max_;
};

// Completions by lease (run key and token): one at a time, and a repeat (a worker retrying
// after its client's timeout) answered as the first was, without touching a file. Only final
// answers are kept (done, invalid result, lease lost, no such run); bounded, oldest first out.
class CompletionLog {
 public:
  struct Answer {
    int status = 200;
    nlohmann::json body;
  };
  explicit CompletionLog(std::size_t max_entries = 10000) : max_(max_entries) {}
  // The first answer to this lease's completion, if it is known.
  std::optional<Answer> answer(const std::string& lease) const;
  // False if a completion of the lease is in flight; otherwise this caller's now.
  bool begin(const std::string& lease);
  // Ends the caller's completion; a final answer is kept for the repeats.
  void finish(const std::string& lease, const std::optional<Answer>& final_answer);

 private:
  mutable std::mutex mu_;
  std::set<std::string> in_flight_;
  std::unordered_map<std::string, Answer> answers_;
  std::deque<std::string> order_;
  std::size_t max_;
};

// A PUT of a run file by the lease holder, checked on its header (route, key, token, lease)
// before a byte of the body is read; the body then streams to `part`.
struct Upload {
  std::string key, token, kind;  // kind: h5 | xdmf | checkpoint
  std::filesystem::path part;
};

class Api {
 public:
  // db_read: a second connection for the long reads (map pages, whole maps); db_health: a third
  // for health and metrics, so that they answer while the writer commits a map's steps and
  // the reader loads big maps; both default db
  Api(ApiConfig c, DbThread& db, Metrics& m, std::function<int()> workers_alive,
      DbThread* db_read = nullptr, DbThread* db_health = nullptr);

  // After the header: a response to send at once (401, 413) before reading the body, or none.
  std::optional<StringResponse> precheck(const http::request_header<>& h) const;
  // collects finished calibration and yield-locus processes; the server calls it every second
  void reap_children();
  // The server's own address, once it listens: calibrations send their runs there (its queue).
  void set_self_url(const std::string& url);
  // Body size limit for this request (uploads get the larger one).
  std::size_t body_limit(const http::request_header<>& h) const;
  // Never throws: errors become JSON {error, field, detail} responses.
  boost::asio::awaitable<Reply> handle(Request req);
  // Uploads (PUT /api/v1/worker/runs/{key}/{h5|xdmf}): nullopt if the header is not one; else
  // the checked upload, or the error to answer before reading the body.
  boost::asio::awaitable<std::optional<std::variant<Upload, StringResponse>>> begin_upload(
      const http::request_header<>& h);
  // After the body is in u.part: its content and the lease checked again, the file staged for
  // the completion. Removes u.part whatever happens.
  boost::asio::awaitable<Reply> finish_upload(const Upload& u, unsigned version, bool keep_alive);
  std::size_t upload_limit() const { return cfg_.upload_limit; }

  // A JSON error response in the API's shape.
  static StringResponse error(unsigned version, bool keep_alive, int status,
                              const std::string& code, const std::string& field,
                              const std::string& detail);

 private:
  // The route table (api.cpp); each handler lives in the file of its resource: api_points.cpp,
  // api_maps.cpp (maps and rheology), api_runs.cpp, api_worker.cpp, api_static.cpp (health,
  // metrics, calibrations, yield loci, the page's files). Views of the records: views.hpp.
  boost::asio::awaitable<Reply> route(Request& req);
  boost::asio::awaitable<Reply> openapi(Request& req);
  boost::asio::awaitable<Reply> post_point(Request& req);
  boost::asio::awaitable<Reply> calibration(Request& req, const std::vector<std::string>& path,
                                            bool estimate = false);
  Reply calibration_files(Request& req, const std::vector<std::string>& path,
                          bool estimate);  // blocking
  // DELETE /api/v1/calibrations/{id}: ends its process and cancels the runs it sent that nothing
  // else needs
  boost::asio::awaitable<Reply> cancel_calibration(Request& req, const std::string& id);
  boost::asio::awaitable<Reply> yield_locus(Request& req, const std::vector<std::string>& path);
  boost::asio::awaitable<Reply> get_point(Request& req, const std::string& id);
  boost::asio::awaitable<Reply> post_map(Request& req);
  boost::asio::awaitable<Reply> post_rheology(Request& req);
  boost::asio::awaitable<Reply> get_rheology(Request& req, const std::string& id);
  boost::asio::awaitable<Reply> list_maps(Request& req,
                                          const std::map<std::string, std::string>& q);
  boost::asio::awaitable<Reply> get_map(Request& req, const std::string& id, const Query& q);
  boost::asio::awaitable<Reply> delete_map(Request& req, const std::string& id);
  // calibration: the id whose process sent them (its prefix, Calibrations::record_runs); by
  // value, as a coroutine parameter must be (a default argument's temporary dies at the call)
  boost::asio::awaitable<Reply> post_runs(Request& req, std::string calibration = {});
  boost::asio::awaitable<Reply> get_run(Request& req, const std::string& key);
  boost::asio::awaitable<Reply> get_run_file(Request& req, const std::string& key,
                                             const std::string& kind);
  boost::asio::awaitable<Reply> get_run_timeseries(Request& req, const std::string& key,
                                                   const std::map<std::string, std::string>& q);
  boost::asio::awaitable<Reply> worker_lease(Request& req);
  boost::asio::awaitable<Reply> worker_heartbeat(Request& req);
  boost::asio::awaitable<Reply> worker_complete(Request& req);
  // worker_complete's work once the lease is its alone: the answer, or an ApiError
  boost::asio::awaitable<CompletionLog::Answer> complete_lease(const std::string& key,
                                                               const std::string& token,
                                                               const nlohmann::json& summary);
  boost::asio::awaitable<Reply> worker_get_checkpoint(Request& req, const std::string& key);
  boost::asio::awaitable<Reply> store_checkpoint(const Upload& u, unsigned version, bool keep_alive,
                                                 std::uintmax_t bytes);
  std::string invalid_result(const std::string& key, const nlohmann::json& summary,
                             const std::filesystem::path& h5) const;
  boost::asio::awaitable<Reply> worker_fail(Request& req);
  boost::asio::awaitable<Reply> worker_release(Request& req);
  boost::asio::awaitable<Reply> health(Request& req);
  boost::asio::awaitable<Reply> metrics(Request& req);
  Reply static_file(Request& req, const std::string& path);

  bool needs_auth(http::verb method, const std::string& path) const;
  std::filesystem::path checkpoint_file(const std::string& key) const;
  // Removes a file on the blocking pool (off the network threads); true if it was there.
  auto remove_on_pool(std::filesystem::path p) {
    return files_.run([p = std::move(p)]() {
      std::error_code e;
      return std::filesystem::remove(p, e);
    });
  }
  // The folder a lease's result files move to before its completion is recorded.
  std::filesystem::path lease_results_dir(const std::string& key, const std::string& token) const;
  std::filesystem::path staging(const std::string& key, const std::string& token,
                                const std::string& kind) const;

  ApiConfig cfg_;
  std::unique_ptr<Calibrations> calibrations_;
  std::unique_ptr<YieldLoci> yield_loci_;
  DbThread& db_;
  DbThread& db_read_;
  DbThread& db_health_;  // health and metrics: a connection nothing else waits on
  Metrics& metrics_;
  std::function<int()> workers_alive_;
  std::chrono::steady_clock::time_point started_;
  ResponseCache cache_;
  CompletionLog completions_;
  // file and HDF5 reads of requests; last, so it is joined before the members its work uses
  BlockingPool files_{2};
};

// True for a run key as the API accepts it: 64 lowercase hex digits.
bool valid_run_key(const std::string& s);

}  // namespace regimemap::server
