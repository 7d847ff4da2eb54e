// The worker endpoints (/api/v1/worker/...): leases, heartbeats, uploads, checkpoints, completions.
#include <openssl/crypto.h>

#include <algorithm>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/this_coro.hpp>
#include <boost/asio/use_awaitable.hpp>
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
#include "server/api.hpp"
#include "server/api_util.hpp"
#include "server/classify_point.hpp"
#include "server/rheology.hpp"
#include "server/store/store.hpp"
#include "server/views.hpp"

namespace regimemap::server {

namespace fs = std::filesystem;
using nlohmann::json;
using schema::Store;

// ---- worker endpoints ----------------------------------------------------------------------

boost::asio::awaitable<Reply> Api::worker_lease(Request& req) {
  const json body = parse_body(req);
  const std::string worker = string_field(body, "worker", 200);
  // an id is logged and shown: no control characters (a newline forges a log line, an escape
  // sequence rewrites a terminal)
  if (worker.empty() || std::any_of(worker.begin(), worker.end(), [](char ch) {
        const auto u = static_cast<unsigned char>(ch);
        return u < 0x20 || u == 0x7f;
      }))
    throw ApiError(400, "invalid_parameter", "worker",
                   "worker must be a non-empty id without control characters");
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
  auto probe = files_.run([f = checkpoint_file(l->key)]() {
    std::error_code e;
    return fs::exists(f, e);
  });
  const bool resumable = co_await std::move(probe);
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
  u.part = staging(u.key, u.token, u.kind).string() + "." + std::to_string(++serial) + ".part";
  co_return Result{std::move(u)};
}

boost::asio::awaitable<Reply> Api::finish_upload(const Upload& u, unsigned version,
                                                 bool keep_alive) {
  // the file work on the pool, not on this network thread
  auto head = files_.run([part = u.part]() {
    std::error_code e;
    const auto size = fs::file_size(part, e);
    std::string magic(8, '\0');
    std::ifstream f(part, std::ios::binary);
    f.read(magic.data(), 8);
    return std::make_pair(e ? std::uintmax_t(-1) : size, magic);
  });
  const auto [bytes, magic] = co_await std::move(head);
  const bool unreadable = bytes == std::uintmax_t(-1);
  if (u.kind != "xdmf" && (unreadable || magic != std::string("\x89HDF\r\n\x1a\n", 8))) {
    auto gone = remove_on_pool(u.part);
    co_await std::move(gone);
    co_return error(version, keep_alive, 400, "invalid_parameter", "body",
                    "the body is not an HDF5 file");
  }
  auto task = db_.run([k = u.key, t = u.token](Store& st) { return st.lease_valid(k, t); });
  const bool valid = co_await std::move(task);
  if (!valid) {
    auto gone = remove_on_pool(u.part);
    co_await std::move(gone);
    co_return error(version, keep_alive, 409, "lease_lost", "X-Lease-Token",
                    "the lease on this run is gone");
  }
  if (u.kind == "checkpoint") co_return co_await store_checkpoint(u, version, keep_alive, bytes);
  auto stage = files_.run([part = u.part, dest = staging(u.key, u.token, u.kind)]() {
    std::error_code e;
    fs::rename(part, dest, e);
    if (e) fs::remove(part, e);
    return !e;
  });
  if (!co_await std::move(stage))
    co_return error(version, keep_alive, 500, "internal", "", "cannot stage the upload");
  co_return json_response(version, keep_alive, 200, {{"stored", bytes}});
}

// A checkpoint upload, once its lease is checked: it must be a checkpoint of this run (its
// parameters reproduce the key, every array has its shape; the arrays are not read, so memory
// stays flat whatever the file claims) before it replaces the run's previous one.
boost::asio::awaitable<Reply> Api::store_checkpoint(const Upload& u, unsigned version,
                                                    bool keep_alive, std::uintmax_t bytes) {
  double strain = 0;
  std::string invalid;
  try {
    auto inspect = files_.run([part = u.part.string()]() { return io::inspect_checkpoint(part); });
    const io::CheckpointInfo cp = co_await std::move(inspect);
    if (cp.key != u.key) invalid = "the checkpoint is of another run (or another engine version)";
    strain = cp.strain;
  } catch (const std::exception&) {
    invalid = "the body is not a readable checkpoint";
  }
  if (!invalid.empty()) {
    auto gone = remove_on_pool(u.part);
    co_await std::move(gone);
    co_return error(version, keep_alive, 422, "invalid_checkpoint", "body", invalid);
  }
  const nlohmann::json detail = {{"strain", strain}, {"bytes", bytes}};
  const fs::path dest = checkpoint_file(u.key);
  auto folder = files_.run([d = dest.parent_path()]() {
    std::error_code e;
    return fs::create_directories(d, e);
  });
  co_await std::move(folder);
  auto task = db_.run([k = u.key, t = u.token, detail, part = u.part, dest](Store& st) {
    // on the DB thread, where leases change: a lease lost meanwhile leaves the checkpoint in
    // place alone, and a checkpoint in place has its event
    if (!st.lease_valid(k, t)) return false;
    std::error_code e;
    fs::rename(part, dest, e);
    return !e && st.checkpoint(k, t, detail) == schema::Outcome::ok;
  });
  const bool stored = co_await std::move(task);
  auto gone = remove_on_pool(u.part);
  co_await std::move(gone);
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
// carries the same summary, field for field. Otherwise what is wrong, in words.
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
  // every field: the classifier and the page read many (contact_time_ratio, nu, ...), and the
  // summary stored is the one the run file carries, which downloads of it give
  if (in_file != summary) {
    std::string differ;
    if (in_file.is_object())
      for (auto it = summary.begin(); it != summary.end() && differ.empty(); ++it)
        if (in_file.value(it.key(), json()) != it.value()) differ = it.key();
    if (differ.empty() && in_file.is_object())
      for (auto it = in_file.begin(); it != in_file.end() && differ.empty(); ++it)
        if (!summary.contains(it.key())) differ = it.key();
    return "the run file's summary differs from the one sent (" +
           (differ.empty() ? std::string("not an object") : differ) + ")";
  }
  return "";
}

std::optional<CompletionLog::Answer> CompletionLog::answer(const std::string& lease) const {
  std::lock_guard<std::mutex> l(mu_);
  const auto it = answers_.find(lease);
  if (it == answers_.end()) return std::nullopt;
  return it->second;
}

bool CompletionLog::begin(const std::string& lease) {
  std::lock_guard<std::mutex> l(mu_);
  return in_flight_.insert(lease).second;
}

void CompletionLog::finish(const std::string& lease, const std::optional<Answer>& final_answer) {
  std::lock_guard<std::mutex> l(mu_);
  in_flight_.erase(lease);
  if (!final_answer || !answers_.emplace(lease, *final_answer).second) return;
  order_.push_back(lease);
  while (order_.size() > max_) {
    answers_.erase(order_.front());
    order_.pop_front();
  }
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
  // A completion is idempotent: one of a lease at a time (a repeat waits for the one in
  // flight), the first's answer for every repeat. Two at once used to race on the staged
  // file, and the loser's failed check removed the winner's folder.
  const std::string lease = key + "/" + token;
  for (;;) {
    if (auto first = completions_.answer(lease)) {
      if (first->status == 200) first->body["duplicate"] = true;
      co_return json_ok(req, first->status, first->body);
    }
    if (completions_.begin(lease)) break;
    boost::asio::steady_timer wait(co_await boost::asio::this_coro::executor,
                                   std::chrono::milliseconds(20));
    co_await wait.async_wait(boost::asio::use_awaitable);
  }
  CompletionLog::Answer answer;
  bool final_answer = true;
  try {
    auto task = complete_lease(key, token, summary);
    answer = co_await std::move(task);
  } catch (const ApiError& e) {
    answer.status = e.status;
    answer.body = {{"error", e.code},
                   {"field", e.field.empty() ? json(nullptr) : json(e.field)},
                   {"detail", e.what()}};
    // a missing upload can still come; every other refusal is this lease's last word
    final_answer = e.code != "missing_upload";
  } catch (...) {
    completions_.finish(lease, std::nullopt);
    throw;
  }
  std::optional<CompletionLog::Answer> kept;
  if (final_answer) kept = answer;
  completions_.finish(lease, kept);
  co_return json_ok(req, answer.status, answer.body);
}

boost::asio::awaitable<CompletionLog::Answer> Api::complete_lease(const std::string& key,
                                                                  const std::string& token,
                                                                  const json& summary) {
  // Done by this lease already (an earlier try committed; this server may have restarted since,
  // forgetting its answer): the run's files are its result and nothing here touches them.
  auto done = db_.run([=](Store& s) { return s.completed_by(key, token); });
  if (co_await std::move(done))
    co_return CompletionLog::Answer{200, {{"status", "done"}, {"duplicate", true}}};
  // The files, off the network threads and outside any transaction. The staged upload exists
  // only if this token's holder uploaded it (the upload checks the lease). Before it can become
  // the run's result the claim is checked (a result that does not hold up is a failed attempt,
  // and the run goes back to the queue), and it moves into this lease's own folder,
  // <results>/<key>/<token>/, which no other lease writes. The transaction then records whose
  // files are the run's: the committed lease's folder is the result, a refused one's is removed
  // after it, and a stale holder can never replace the files of the lease that won.
  const fs::path lease_dir = lease_results_dir(key, token);
  const std::string h5_name = key + ".h5";
  struct Staged {
    bool present = false;  // this lease's HDF5 file is in its folder
    std::string invalid;   // what is wrong with the claim, if anything
  };
  auto stage = files_.run([this, key, token, summary, lease_dir, h5_name]() {
    const fs::path h5 = staging(key, token, "h5"), xdmf = staging(key, token, "xdmf");
    Staged st;
    // (in its folder already: an earlier try of this completion moved it, then the server died)
    const fs::path placed = lease_dir / h5_name;
    std::error_code ec;
    const fs::path file = fs::exists(h5, ec) ? h5 : placed;
    if (!fs::exists(file, ec)) return st;
    st.invalid = invalid_result(key, summary, file);
    if (!st.invalid.empty()) {
      // the run is not done by this lease (checked above, and no other completion of it runs):
      // its folder is no run's result
      fs::remove(h5, ec);
      fs::remove(xdmf, ec);
      fs::remove_all(lease_dir, ec);
      return st;
    }
    if (file == h5) {
      fs::create_directories(lease_dir, ec);
      fs::rename(h5, placed, ec);
      if (ec) return st;
      if (fs::exists(xdmf, ec)) fs::rename(xdmf, lease_dir / (h5_name + ".xdmf"), ec);
    }
    st.present = true;
    return st;
  });
  const Staged staged = co_await std::move(stage);
  if (!staged.invalid.empty()) {
    auto task =
        db_.run([=](Store& s) { return s.fail(key, token, "invalid result: " + staged.invalid); });
    co_await std::move(task);
    ++metrics_.failures;
    throw ApiError(422, "invalid_result", "summary", staged.invalid);
  }
  const std::string h5_path = (fs::path(key) / token / h5_name).string();  // under results
  auto task11 = db_.run([=](Store& s) {
    if (!staged.present && s.lease_valid(key, token))
      throw ApiError(409, "missing_upload", "h5",
                     "upload the HDF5 file (PUT /api/v1/worker/runs/{key}/h5) before completing");
    return s.complete(key, token, summary, h5_path);
  });
  auto o = co_await std::move(task11);
  auto tidy = files_.run([this, o, key, lease_dir]() {
    std::error_code ec;
    if (o == schema::Outcome::ok) fs::remove(checkpoint_file(key), ec);  // nothing resumes it
    // a refused completion's files are no run's result (a duplicate's are: the same lease won)
    if (o == schema::Outcome::stale || o == schema::Outcome::not_found)
      fs::remove_all(lease_dir, ec);
    return 0;
  });
  co_await std::move(tidy);
  switch (o) {
    case schema::Outcome::ok:
      ++metrics_.completions;
      co_return CompletionLog::Answer{200, {{"status", "done"}, {"duplicate", false}}};
    case schema::Outcome::duplicate:
      co_return CompletionLog::Answer{200, {{"status", "done"}, {"duplicate", true}}};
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

}  // namespace regimemap::server
