// GET /api/v1/runs/{key}, its files and its time series.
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

// ---- runs ----------------------------------------------------------------------------------

// A client's own runs (a calibration's): queued at their priority, joined or answered from the
// cache like a point's runs; the answer gives each run's key and state, with the summary of the
// ones already done. Polling GET /api/v1/runs/{key} follows the rest.
boost::asio::awaitable<Reply> Api::post_runs(Request& req, std::string calibration) {
  // a calibration's process sends under its own prefix: refused once it is cancelled (or done),
  // so no run of a cancelled calibration is queued after its runs were cancelled
  if (!calibration.empty() && !(calibrations_ && calibrations_->accepting(calibration)))
    throw ApiError(409, "not_running", "id",
                   "calibration " + calibration + " is not running; its runs are not taken");
  const json body = parse_body(req);
  RunsRequest rr = runs_from_request(body, cfg_.engine_version);
  std::vector<const schema::RunSpec*> needed;
  for (const schema::RunSpec& r : rr.runs) needed.push_back(&r);
  const json cost = request_cost(needed, cfg_.max_run_cpu_hours);
  // recorded before they are queued, so a cancellation from now on finds them
  std::vector<std::string> keys;
  for (const schema::RunSpec& r : rr.runs) keys.push_back(r.key);
  if (!calibration.empty()) calibrations_->record_runs(calibration, keys);
  auto task =
      db_.run([rr = std::move(rr)](Store& s) { return s.submit_runs(rr.runs, rr.priority); });
  const Store::SubmittedRuns got = co_await std::move(task);
  metrics_.runs_enqueued += got.created;
  if (!calibration.empty() && !calibrations_->accepting(calibration)) {
    // cancelled while they were being queued: take them back
    auto undo = db_.run([keys, calibration](Store& s) {
      return s.cancel_runs(keys, "calibration " + calibration + " cancelled");
    });
    co_await std::move(undo);
    throw ApiError(409, "not_running", "id",
                   "calibration " + calibration + " was cancelled; its runs are not taken");
  }
  json runs = json::array();
  bool waiting = false;
  for (const schema::RunRecord& r : got.runs) {
    json j = {{"key", r.key}, {"status", r.status}};
    if (r.status == "done") j["summary"] = r.summary;
    if (r.status == "failed") j["error"] = r.error;
    waiting = waiting || (r.status != "done" && r.status != "failed");
    runs.push_back(std::move(j));
  }
  co_return json_ok(
      req, waiting ? 202 : 200,
      {{"engine_version", cfg_.engine_version}, {"runs", std::move(runs)}, {"cost", cost}});
}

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
    auto read = files_.run(
        [path = (cfg_.results_dir / r->h5_path).string()]() { return io::read_run_file(path); });
    f = co_await std::move(read);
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

}  // namespace regimemap::server
