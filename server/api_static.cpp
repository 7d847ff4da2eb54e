// Health, metrics, the calibrations, the yield loci and the static files of the page.
#include <openssl/crypto.h>

#include <algorithm>
#include <boost/asio/this_coro.hpp>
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

// ---- calibrations (a process each; see server/calibrations.hpp) ---------------------------

boost::asio::awaitable<Reply> Api::calibration(Request& req, const std::vector<std::string>& s,
                                               bool estimate) {
  // starting one writes its data set and spawns a process; status and reports read files
  co_return co_await files_.run([&]() -> Reply { return calibration_files(req, s, estimate); });
}

boost::asio::awaitable<Reply> Api::cancel_calibration(Request& req, const std::string& id) {
  if (!calibrations_)
    throw ApiError(404, "not_found", "path", "calibrations are not enabled on this server");
  // ending the process waits for it (up to a few seconds): off the network threads
  auto end = files_.run([this, id]() { return calibrations_->cancel(id); });
  const std::optional<Calibrations::Cancelled> c = co_await std::move(end);
  if (!c) throw ApiError(404, "not_found", "id", "no calibration " + id);
  if (c->status != "running" && c->status != "cancelled")
    throw ApiError(
        409, "not_running", "id",
        "calibration " + id + " is " + c->status + "; only a running one can be cancelled");
  auto task = db_.run([keys = c->run_keys, id](Store& st) {
    return st.cancel_runs(keys, "calibration " + id + " cancelled");
  });
  const schema::CancelResult r = co_await std::move(task);
  co_return json_ok(req, 200,
                    {{"id", id},
                     {"status", "cancelled"},
                     {"already", c->status == "cancelled"},
                     {"runs_sent", c->run_keys.size()},
                     {"runs_cancelled", r.runs_cancelled}});
}

Reply Api::calibration_files(Request& req, const std::vector<std::string>& s, bool estimate) {
  if (!calibrations_)
    throw ApiError(404, "not_found", "path", "calibrations are not enabled on this server");
  if (s.size() == 1) {
    if (estimate) return json_ok(req, 200, calibrations_->start(parse_body(req), true));
    return json_ok(req, 202, calibrations_->start(parse_body(req)));
  }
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

// ---- yield loci (an export evaluated now; a simulated test a process each) ---------------

boost::asio::awaitable<Reply> Api::yield_locus(Request& req, const std::vector<std::string>& s) {
  // planning a simulated test and spawning it, or reading its directory: off the network threads
  co_return co_await files_.run([&]() -> Reply {
    if (!yield_loci_)
      throw ApiError(404, "not_found", "path", "yield loci are not enabled on this server");
    if (s.size() == 1) {
      auto [status, body] = yield_loci_->post(parse_body(req));
      return json_ok(req, status, body);
    }
    auto st = yield_loci_->status(s[1]);
    if (!st) throw ApiError(404, "not_found", "id", "no yield locus " + s[1]);
    return json_ok(req, 200, *st);
  });
}

// ---- health, metrics, static files ---------------------------------------------------------

boost::asio::awaitable<Reply> Api::health(Request& req) {
  // on a connection of its own: health answers while the writer works (a map's steps and
  // their commits) and the reader loads big maps, and says whether the database can be read
  auto task14 = db_health_.run(
      [](Store& s) { return std::make_pair(s.run_counts(), s.slurm_task_counts()); });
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
  auto task15 = db_health_.run([](Store& s) {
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
