// Maps and rheology sweeps: POST/GET /api/v1/maps, GET/DELETE /api/v1/maps/{id}, /api/v1/rheology.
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

namespace {

// Creates the map (maps and rheology sweeps alike) on the DB thread and reads it back: in
// steps of at most kMapStepSeconds of the writer's time each, so that the leases, heartbeats
// and health queued meanwhile go between them (a 50 x 50 map at 8 replicas held the writer
// for 3.9 s in one transaction).
constexpr double kMapStepSeconds = 0.002;
boost::asio::awaitable<std::optional<schema::MapRecord>> create_and_read(
    DbThread& db, DbThread& db_read, std::shared_ptr<const schema::MapSpec> spec) {
  auto begin = db.run([spec](Store& s) { return s.begin_map(*spec); });
  const double started = co_await std::move(begin);
  for (std::size_t next = 0; next < spec->points.size();) {
    auto step =
        db.run([spec, next](Store& s) { return s.add_map_points(*spec, next, kMapStepSeconds); });
    next = co_await std::move(step);
  }
  auto finish = db.run([spec, started](Store& s) { return s.finish_map(*spec, started); });
  const long long id = co_await std::move(finish);
  auto read = db_read.run([id](Store& s) { return s.map(id); });  // (WAL: sees the commit)
  co_return co_await std::move(read);
}

// Every run of the map's points (a refined map's midpoints come later and are not in it).
json map_cost(const schema::MapSpec& spec, double limit) {
  std::vector<const schema::RunSpec*> runs;
  for (const schema::PointSpec& p : spec.points)
    for (const schema::RunSpec& r : p.runs) runs.push_back(&r);
  return request_cost(runs, limit);
}

}  // namespace

boost::asio::awaitable<Reply> Api::post_map(Request& req) {
  const json body = parse_body(req);
  // 20,000 run keys to hash: on the pool, not on a network thread
  auto build = files_.run([&body, this]() {
    auto spec = std::make_shared<const schema::MapSpec>(
        map_from_request(body, cfg_.engine_version, cfg_.map_limits));
    return std::make_pair(spec, map_cost(*spec, cfg_.max_run_cpu_hours));
  });
  const auto [spec, cost] = co_await std::move(build);
  const std::size_t npoints = spec->points.size();
  if (estimate_only(req))
    co_return json_ok(req, 200, {{"estimate", true}, {"points", npoints}, {"cost", cost}});
  auto task3 = create_and_read(db_, db_read_, spec);
  auto m = co_await std::move(task3);
  json j = {{"id", m->id},           {"status", m->status},       {"points", npoints},
            {"runs", m->runs_total}, {"runs_done", m->runs_done}, {"cost", cost}};
  StringResponse r = json_ok(req, 202, j);
  r.set(http::field::location, std::string(kApi) + "maps/" + std::to_string(m->id));
  co_return r;
}

boost::asio::awaitable<Reply> Api::post_rheology(Request& req) {
  const json body = parse_body(req);
  auto build = files_.run([&body, this]() {
    auto spec = std::make_shared<const schema::MapSpec>(
        rheology_from_request(body, cfg_.engine_version, cfg_.map_limits));
    return std::make_pair(spec, map_cost(*spec, cfg_.max_run_cpu_hours));
  });
  const auto [spec, cost] = co_await std::move(build);
  const std::size_t levels = spec->points.size();
  if (estimate_only(req))
    co_return json_ok(req, 200, {{"estimate", true}, {"levels", levels}, {"cost", cost}});
  auto task = create_and_read(db_, db_read_, spec);
  auto m = co_await std::move(task);
  const std::string id = std::to_string(m->id);
  json j = {{"id", m->id},
            {"status", m->status},
            {"levels", levels},
            {"runs", m->runs_total},
            {"runs_done", m->runs_done},
            {"map", std::string(kApi) + "maps/" + id},
            {"rheology", std::string(kApi) + "rheology/" + id},
            {"cost", cost}};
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

boost::asio::awaitable<Reply> Api::get_map(Request& req, const std::string& ids, const Query& q) {
  const auto f = q.find("format");
  const std::string format = f == q.end() ? "json" : f->second;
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

}  // namespace regimemap::server
