// POST /api/v1/points and GET /api/v1/points/{id}.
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

// ---- points and maps ---------------------------------------------------------------------

boost::asio::awaitable<Reply> Api::post_point(Request& req) {
  const json body = parse_body(req);
  schema::PointSpec spec = point_from_request(body, cfg_.engine_version);
  if (estimate_only(req)) {
    std::vector<const schema::RunSpec*> all;
    for (const schema::RunSpec& r : spec.runs) all.push_back(&r);
    co_return json_ok(req, 200,
                      {{"estimate", true}, {"cost", request_cost(all, cfg_.max_run_cpu_hours)}});
  }
  if (auto hit = cache_.get("pk:" + spec.key)) {  // classified before: no database at all
    ++metrics_.point_cache_hits;
    metrics_.run_cache_hits += static_cast<long>(spec.runs.size());
    co_return cached_json(req, *hit);
  }
  std::vector<const schema::RunSpec*> needed;
  for (const schema::RunSpec& r : spec.runs) needed.push_back(&r);
  const json cost = request_cost(needed, cfg_.max_run_cpu_hours);  // 422 over the limit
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
  j["cost"] = cost;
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

}  // namespace regimemap::server
