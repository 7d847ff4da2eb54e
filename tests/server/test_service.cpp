// `regimemap serve` as users run it (issue 5): real server and worker processes, a real SQLite
// file, real HTTP on loopback. Runs are tiny (100 particles, strain 2-3) so the suite stays
// short; where a run must last long enough to be interrupted, the workers sleep in their
// progress hook (REGIMEMAP_TEST_PROGRESS_DELAY_MS) instead of computing more.
#include <signal.h>

#include "calibrate/calibration.hpp"
#include "service_fixture.hpp"

TEST(Service, EndToEndPointThenCacheHit) {
  Server s("e2e");
  s.start({"--workers", "2"});
  HttpClient c = s.client();
  const json health = get_json(c, "/api/v1/health");
  EXPECT_EQ(health["status"], "ok");
  EXPECT_EQ(health["engine_version"], regimemap::engine::engine_version());

  json point = tiny_point(0.55);
  point.erase("replicas");  // the default: 2 replicas, 6 runs
  HttpResponse r = c.post("/api/v1/points", point);
  ASSERT_EQ(r.status, 202) << r.body;
  const json accepted = r.json();
  ASSERT_EQ(accepted["runs"].size(), 6u);
  EXPECT_EQ(accepted["replicas"], 2);
  EXPECT_EQ(r.headers["location"], "/api/v1/points/" + std::to_string(accepted["id"].get<int>()));
  const std::string target = "/api/v1/points/" + std::to_string(accepted["id"].get<int>());
  const json done = wait_status(c, target, {"done", "failed"}, 90);
  ASSERT_EQ(done["status"], "done") << done.dump();
  EXPECT_TRUE(kRegimes.count(done["regime"].get<std::string>())) << done.dump();
  EXPECT_TRUE(done["confidence"].is_number()) << done.dump();
  EXPECT_TRUE(done["candidates"].is_array()) << done.dump();
  if (done["regime"] == "uncertain") {
    EXPECT_EQ(done["candidates"].size(), 2u);
  }
  EXPECT_TRUE(done["evidence"]["slope"].is_number()) << done.dump();
  EXPECT_TRUE(done["evidence"]["slope_se"].is_number()) << done.dump();
  EXPECT_EQ(done["evidence"]["method"], "three_point");
  EXPECT_EQ(done["evidence"]["replicas"], 2);
  EXPECT_EQ(done["evidence"]["runs"].size(), 6u);
  EXPECT_GE(done["evidence"]["steady_blocks"].get<int>(), 1);
  // the confidence as reported: 3 significant figures, below 1
  const double conf = done["confidence"].get<double>();
  EXPECT_LT(conf, 1.0);
  char sig3[32];
  std::snprintf(sig3, sizeof sig3, "%.3g", conf);
  EXPECT_EQ(std::strtod(sig3, nullptr), conf);
  for (const json& run : done["runs"]) EXPECT_EQ(run["status"], "done");
  EXPECT_EQ(get_json(c, "/api/v1/health")["workers"], 2);

  // the run summary and its HDF5 file
  std::string key;
  for (const json& run : done["runs"])
    if (run["role"] == "center" && key.empty()) key = run["key"];
  const json run = get_json(c, "/api/v1/runs/" + key);
  EXPECT_EQ(run["status"], "done");
  EXPECT_EQ(run["attempts"], 1);
  EXPECT_EQ(run["summary"]["key"], key);
  EXPECT_TRUE(run["summary"]["stress"]["yy"].is_number());
  const HttpResponse h5 = c.get("/api/v1/runs/" + key + "/h5");
  ASSERT_EQ(h5.status, 200);
  EXPECT_EQ(h5.headers.at("content-type"), "application/x-hdf5");
  ASSERT_GT(h5.body.size(), 8u);
  EXPECT_EQ(h5.body.substr(0, 4), "\x89HDF");
  const fs::path copy = s.dir() / "copy.h5";
  std::ofstream(copy, std::ios::binary) << h5.body;
  const regimemap::io::RunFileContents f = regimemap::io::read_run_file(copy.string());
  EXPECT_EQ(json::parse(f.summary_json)["key"], key);
  EXPECT_EQ(f.particles, 100);
  const HttpResponse xdmf = c.get("/api/v1/runs/" + key + "/xdmf");
  EXPECT_EQ(xdmf.status, 200);
  EXPECT_NE(xdmf.body.find("Xdmf"), std::string::npos);

  // the same point again: answered from the cache, nothing new queued
  const long long runs_before = sql_int(s.db(), "SELECT count(*) FROM runs");
  HttpClient fresh = s.client();
  const auto t0 = std::chrono::steady_clock::now();
  r = fresh.post("/api/v1/points", point);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_LT(ms, 50.0);
  EXPECT_EQ(r.json()["cached"], true);
  EXPECT_EQ(r.json()["id"], accepted["id"]);
  EXPECT_EQ(r.json()["regime"], done["regime"]);
  EXPECT_TRUE(kRegimes.count(r.json()["regime"].get<std::string>()));
  EXPECT_EQ(r.json()["confidence"], done["confidence"]);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs"), runs_before);
  EXPECT_EQ(runs_before, 6);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM run_events WHERE event = 'completed'"), 6);

  const std::string metrics = c.get("/metrics").body;
  EXPECT_NE(metrics.find("regimemap_point_cache_hits_total 1"), std::string::npos) << metrics;
  EXPECT_NE(metrics.find("regimemap_runs{state=\"done\"} 6"), std::string::npos);
  EXPECT_NE(metrics.find("regimemap_workers 2"), std::string::npos);
  EXPECT_NE(metrics.find("regimemap_http_request_duration_seconds_bucket{le=\"+Inf\"}"),
            std::string::npos);
  const json api = get_json(c, "/api/v1/openapi.json");
  EXPECT_EQ(api["openapi"].get<std::string>().substr(0, 2), "3.");
  EXPECT_TRUE(api["paths"].contains("/api/v1/points"));
  EXPECT_TRUE(api["paths"]["/api/v1/runs"].contains("post"));
  // the calibration's candidates are this build's (the static document lacked polydispersity)
  const json& cal = api["paths"]["/api/v1/calibrations"]["post"]["requestBody"]["content"]
                       ["application/json"]["schema"]["properties"];
  EXPECT_EQ(cal["candidates"]["items"]["enum"], json(regimemap::calibrate::candidate_names()));
  for (const char* f : {"run_budget", "max_particles"}) EXPECT_TRUE(cal.contains(f)) << f;
  // OpenAPI 3.0: a schema's type is one string (null is "nullable": true), or generators and
  // validators reject the whole document
  std::function<void(const json&, const std::string&)> one_type = [&](const json& j,
                                                                      const std::string& at) {
    if (j.is_object()) {
      if (j.contains("type") && j["type"].is_array()) ADD_FAILURE() << at << ": type " << j["type"];
      for (auto it = j.begin(); it != j.end(); ++it) one_type(it.value(), at + "/" + it.key());
    } else if (j.is_array()) {
      for (std::size_t i = 0; i < j.size(); ++i) one_type(j[i], at + "/" + std::to_string(i));
    }
  };
  one_type(api, "");
  // static files: web/index.html is served when it exists, a JSON 404 otherwise
  EXPECT_EQ(c.get("/").status, 404);
  std::ofstream(s.dir() / "web" / "index.html") << "<!doctype html><title>regimemap</title>";
  const HttpResponse page = c.get("/");
  EXPECT_EQ(page.status, 200);
  EXPECT_EQ(page.headers.at("content-type"), "text/html; charset=utf-8");
  EXPECT_EQ(s.stop(), 0);
}

// The API's description of a run's parameters is the parameters the server takes: the same
// names, every listed choice accepted, anything else and values past a documented bound refused
// with 400 naming the field (the OpenAPI document had drifted: six effect fields missing, friction
// listed as coulomb only).
TEST(Service, OpenApiDescribesEveryRunParameterTheServerTakes) {
  Server s("openapi");
  s.start({"--workers", "0"});
  HttpClient c = s.client();
  const json api = json::parse(c.get("/api/v1/openapi.json").body);
  const json& props = api["components"]["schemas"]["RunParameters"]["properties"];
  std::set<std::string> documented;
  for (auto it = props.begin(); it != props.end(); ++it) documented.insert(it.key());
  EXPECT_EQ(documented, regimemap::schema::run_param_fields());
  // a choice may need its companions (Mindlin and Tsuji are Hertzian sub-models; the rescaled
  // Mindlin spring is refused at n = 1)
  const std::map<std::string, json> companions = {{"power", {{"exponent", 1.3}}},
                                                  {"mindlin", {{"law", "hertz"}}},
                                                  {"mindlin_rescale_force", {{"law", "hertz"}}},
                                                  {"tsuji", {{"law", "hertz"}}},
                                                  {"stress", {{"tstar", 1e-3}}}};
  int accepted = 0;
  for (auto it = props.begin(); it != props.end(); ++it) {
    const std::string field = it.key();
    const json& p = it.value();
    // stress-mode fields are checked in stress mode (in volume mode they are not used)
    const bool stress_only = field == "tstar" || field == "target_se_nu";
    auto post = [&](const json& value, const json& extra) {
      json body = tiny_point(0.55);
      if ((field == "mode" && value == "stress") || stress_only) {
        body.erase("nu");
        body["mode"] = "stress";
        body["tstar"] = 1e-3;
      }
      for (auto e = extra.begin(); e != extra.end(); ++e) body[e.key()] = e.value();
      body[field] = value;
      return c.post("/api/v1/points", body);
    };
    if (p.contains("enum")) {
      for (const json& v : p["enum"]) {
        const auto comp = companions.find(v.get<std::string>());
        const HttpResponse r = post(v, comp == companions.end() ? json::object() : comp->second);
        EXPECT_EQ(r.status, 202) << field << " = " << v << ": " << r.body;
        accepted += r.status == 202;
      }
      const HttpResponse bad = post("bogus", json::object());
      EXPECT_EQ(bad.status, 400) << field;
      EXPECT_EQ(bad.json().value("field", ""), field) << bad.body;
    }
    // OpenAPI 3.0 bounds: minimum/maximum, open where exclusiveMinimum/Maximum is true
    std::vector<double> past;
    if (p.contains("maximum") && field != "seed")
      past.push_back(p.value("exclusiveMaximum", false) ? p["maximum"].get<double>()
                                                        : p["maximum"].get<double>() * 1.5 + 1);
    if (p.contains("minimum"))
      past.push_back(p.value("exclusiveMinimum", false) ? p["minimum"].get<double>()
                                                        : p["minimum"].get<double>() - 1);
    for (const double v : past) {
      // the exponent is the power law's own coefficient (the other laws imply theirs)
      const json extra = field == "exponent" ? json{{"law", "power"}} : json::object();
      const HttpResponse bad =
          post(p["type"] == "integer" ? json(static_cast<long long>(v)) : json(v), extra);
      EXPECT_EQ(bad.status, 400) << field << " = " << v << ": " << bad.body;
      EXPECT_EQ(bad.json().value("field", ""), field) << bad.body;
    }
  }
  EXPECT_GE(accepted, 15);
  EXPECT_EQ(s.stop(), 0);
}

TEST(Service, BadInputGetsTheRightClientErrorNamingTheField) {
  Server s("badinput");
  s.start({"--workers", "0"});
  const std::string valid = std::string(64, 'a');
  const std::string token = std::string(32, 'b');
  auto point = [](std::function<void(json&)> change) {
    json j = tiny_point(0.55);
    change(j);
    return j.dump();
  };
  const std::string map_ok =
      R"("kstar": {"min": 1000, "max": 100000, "count": 3}, "mu": 0.5, "eps": 0.7)";
  std::string nested(20000, '[');
  nested += std::string(20000, ']');
  // POST /api/v1/runs: {"runs": [run parameters...]}; a bad element names runs[i].field
  auto runs = [](std::function<void(json&)> change) {
    json one = tiny_point(0.55);
    one.erase("replicas");
    json j = {{"runs", {one, one}}};
    change(j);
    return j.dump();
  };
  json over = json::parse(runs([](json&) {}));
  while (over["runs"].size() <= regimemap::server::kMaxRunsPerRequest)
    over["runs"].push_back(over["runs"][0]);
  json many_rows = json::parse("{" + map_ok + "}");
  many_rows["nu"] = json::array();
  for (int i = 0; i < 60; ++i) many_rows["nu"].push_back(0.3 + 0.001 * i);
  struct Case {
    std::string method, target, body;
    int status;
    std::string field;
    std::vector<std::pair<std::string, std::string>> headers = {};
  };
  const std::vector<Case> cases = {
      {"POST", "/api/v1/points", "", 400, "body"},
      {"POST", "/api/v1/points", "{", 400, "body"},
      {"POST", "/api/v1/points", "[1, 2]", 400, "body"},
      {"POST", "/api/v1/points", "null", 400, "body"},
      {"POST", "/api/v1/points", nested, 400, "body"},
      {"POST", "/api/v1/points", "{\"nu\": \"\xff\xfe\"}", 400, "body"},
      {"POST", "/api/v1/points", R"({"nu": NaN, "kstar": 1000, "mu": 0.5, "eps": 0.7})", 400,
       "body"},
      {"POST", "/api/v1/points", R"({"nu": 1e999, "kstar": 1000, "mu": 0.5, "eps": 0.7})", 400,
       "body"},
      {"POST", "/api/v1/points", point([](json& j) { j["nu"] = "0.5"; }), 400, "nu"},
      {"POST", "/api/v1/points", point([](json& j) { j["nu"] = -0.1; }), 400, "nu"},
      {"POST", "/api/v1/points", point([](json& j) { j["nu"] = 0.74; }), 400, "nu"},
      {"POST", "/api/v1/points", point([](json& j) { j.erase("nu"); }), 400, "nu"},
      {"POST", "/api/v1/points", point([](json& j) { j.erase("kstar"); }), 400, "kstar"},
      {"POST", "/api/v1/points", point([](json& j) { j.erase("mu"); }), 400, "mu"},
      {"POST", "/api/v1/points", point([](json& j) { j.erase("eps"); }), 400, "eps"},
      {"POST", "/api/v1/points", point([](json& j) { j["kstar"] = 0; }), 400, "kstar"},
      {"POST", "/api/v1/points", point([](json& j) { j["kstar"] = -5; }), 400, "kstar"},
      {"POST", "/api/v1/points", point([](json& j) { j["kstar"] = json::array({1}); }), 400,
       "kstar"},
      {"POST", "/api/v1/points", point([](json& j) { j["eps"] = 1.5; }), 400, "eps"},
      {"POST", "/api/v1/points", point([](json& j) { j["mu"] = -1; }), 400, "mu"},
      {"POST", "/api/v1/points", point([](json& j) { j["law"] = "quadratic"; }), 400, "law"},
      {"POST", "/api/v1/points", point([](json& j) { j["law"] = 3; }), 400, "law"},
      {"POST", "/api/v1/points", point([](json& j) {
         j["law"] = "power";
         j["exponent"] = 0;
       }),
       400, "exponent"},
      {"POST", "/api/v1/points", point([](json& j) { j["particles"] = 10; }), 400, "particles"},
      {"POST", "/api/v1/points", point([](json& j) { j["particles"] = 2.5; }), 400, "particles"},
      {"POST", "/api/v1/points", point([](json& j) { j["particles"] = 1e12; }), 400, "particles"},
      {"POST", "/api/v1/points", point([](json& j) { j["seed"] = -1; }), 400, "seed"},
      {"POST", "/api/v1/points", point([](json& j) { j["colour"] = "red"; }), 400, "colour"},
      {"POST", "/api/v1/points", point([](json& j) { j["replicas"] = 0; }), 400, "replicas"},
      {"POST", "/api/v1/points", point([](json& j) { j["replicas"] = 2.5; }), 400, "replicas"},
      {"POST", "/api/v1/points", point([](json& j) { j["mode"] = "fluid"; }), 400, "mode"},
      {"POST", "/api/v1/points", point([](json& j) { j["mode"] = "stress"; }), 400, "tstar"},
      {"POST", "/api/v1/points", point([](json& j) {
         j["mode"] = "stress";
         j.erase("nu");
         j["tstar"] = 0.5;
       }),
       400, "tstar"},
      // the other mode's fields are refused, not silently ignored
      {"POST", "/api/v1/points", point([](json& j) {
         j["mode"] = "stress";
         j["tstar"] = 1e-3;
       }),
       400, "nu"},
      {"POST", "/api/v1/points", point([](json& j) { j["tstar"] = 1e-3; }), 400, "tstar"},
      {"POST", "/api/v1/points", point([](json& j) { j["target_se_nu"] = 1e-3; }), 400,
       "target_se_nu"},
      {"POST", "/api/v1/runs", "[]", 400, "body"},
      {"POST", "/api/v1/runs", "{}", 400, "runs"},
      {"POST", "/api/v1/runs", R"({"runs": []})", 400, "runs"},
      {"POST", "/api/v1/runs", R"({"runs": {"nu": 0.5}})", 400, "runs"},
      {"POST", "/api/v1/runs", over.dump(), 400, "runs"},
      {"POST", "/api/v1/runs", runs([](json& j) { j["runs"][1] = 3; }), 400, "runs[1]"},
      {"POST", "/api/v1/runs", runs([](json& j) { j["runs"][1]["nu"] = 0.8; }), 400, "runs[1].nu"},
      {"POST", "/api/v1/runs", runs([](json& j) { j["runs"][0].erase("mu"); }), 400, "runs[0].mu"},
      {"POST", "/api/v1/runs", runs([](json& j) { j["runs"][1]["replicas"] = 2; }), 400,
       "runs[1].replicas"},
      {"POST", "/api/v1/runs", runs([](json& j) { j["runs"][0]["particles"] = 1e12; }), 400,
       "runs[0].particles"},
      {"POST", "/api/v1/runs", runs([](json& j) { j["priority"] = "urgent"; }), 400, "priority"},
      {"POST", "/api/v1/runs", runs([](json& j) { j["priority"] = 99; }), 400, "priority"},
      {"POST", "/api/v1/runs", runs([](json& j) { j["callback"] = "http://x"; }), 400, "callback"},
      {"GET", "/api/v1/runs", "", 405, "method"},
      {"POST", "/api/v1/points", "{\"pad\": \"" + std::string(1 << 20, 'x') + "\"}", 413, "body"},
      {"POST", "/api/v1/points", "{}", 431, "header", {{"X-Junk", std::string(20000, 'j')}}},
      {"PUT", "/api/v1/points", "{}", 405, "method"},
      {"GET", "/api/v1/points", "", 405, "method"},
      {"GET", "/api/v1/points/abc", "", 400, "id"},
      {"GET", "/api/v1/points/-1", "", 400, "id"},
      {"GET", "/api/v1/points/99999", "", 404, "id"},
      {"GET", "/api/v1/runs/../../etc/passwd", "", 404, "path"},
      {"GET", "/api/v1/runs/%2e%2e%2f%2e%2e%2fetc%2fpasswd", "", 400, "key"},
      {"GET", "/api/v1/runs/ABC", "", 400, "key"},
      {"GET", "/api/v1/runs/" + std::string(64, 'A'), "", 400, "key"},
      {"GET", "/api/v1/runs/" + valid + "%00", "", 400, "key"},
      {"GET", "/api/v1/runs/" + valid, "", 404, "key"},
      {"GET", "/api/v1/runs/" + valid + "/h5", "", 404, "key"},
      {"GET", "/api/v1/runs/" + valid + "/passwd", "", 404, "path"},
      {"GET", "/api/v1/maps/0", "", 400, "id"},
      {"GET", "/api/v1/maps/1?format=xml", "", 400, "format"},
      {"DELETE", "/api/v1/maps/12345", "", 404, "id"},
      {"POST", "/api/v1/maps", R"({"nu": [0.5, 0.9], )" + map_ok + "}", 400, "nu[1]"},
      {"POST", "/api/v1/maps", R"({"nu": 0.5, )" + map_ok + "}", 400, "nu"},
      {"POST", "/api/v1/maps",
       R"({"nu": [0.5], "kstar": {"min": 1000, "max": 100000, "count": 1}, "mu": 0.5, "eps": 0.7})",
       400, "kstar.count"},
      {"POST", "/api/v1/maps", R"({"nu": [0.5], "kstar": "big", "mu": 0.5, "eps": 0.7})", 400,
       "kstar"},
      {"POST", "/api/v1/maps", many_rows.dump(), 400, "nu"},
      {"POST", "/api/v1/worker/lease", "{}", 400, "worker"},
      {"POST", "/api/v1/worker/lease", R"({"worker": "w", "engine_version": "0.0.0"})", 409,
       "engine_version"},
      {"POST", "/api/v1/worker/heartbeat", R"({"key": "x", "token": "y"})", 400, "key"},
      {"POST", "/api/v1/worker/complete", R"({"key": ")" + valid + R"(", "token": "zz"})", 400,
       "token"},
      {"POST", "/api/v1/worker/fail",
       R"({"key": ")" + valid + R"(", "token": ")" + token + R"(", "reason": "x"})", 404, "key"},
      {"PUT", "/api/v1/worker/runs/" + valid + "/h5", "\x89HDF\r\n\x1a\n", 400, "X-Lease-Token"},
      {"PUT",
       "/api/v1/worker/runs/" + valid + "/h5",
       "not hdf5",
       409,
       "X-Lease-Token",  // no such lease: refused on the header, before the body is read
       {{"X-Lease-Token", token}}},
      {"GET", "/../../etc/passwd", "", 400, "path"},
      {"GET", "/%2e%2e/%2e%2e/etc/passwd", "", 400, "path"},
      {"GET", "/nothing-here.js", "", 404, "path"},
  };
  ASSERT_GE(cases.size(), 30u);
  for (const Case& k : cases) {
    HttpClient c = s.client();
    const std::string what =
        k.method + " " + k.target.substr(0, 80) + " [" + k.body.substr(0, 60) + "]";
    HttpResponse r;
    try {
      r = c.request(k.method, k.target, k.body, "application/json", k.headers);
    } catch (const std::exception& e) {
      ADD_FAILURE() << what << " -> " << e.what();
      continue;
    }
    EXPECT_EQ(r.status, k.status) << what << " -> " << r.body;
    const json j = r.json();
    ASSERT_TRUE(j.is_object()) << what << " -> not JSON: " << r.body.substr(0, 200);
    EXPECT_EQ(j.value("field", ""), k.field) << what << " -> " << r.body;
    EXPECT_TRUE(j.contains("error") && j.contains("detail")) << what;
  }
  HttpClient c = s.client();
  EXPECT_EQ(c.get("/api/v1/health").status, 200);  // still serving
  EXPECT_TRUE(s.running());
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs"), 0);
}

TEST(Service, TokenFileGuardsWritesAndWorkerEndpoints) {
  Server s("auth");
  const fs::path tf = s.dir() / "token";
  std::ofstream(tf) << "s3cret-token\n";
  s.start({"--workers", "1", "--token-file", tf.string()});
  HttpClient anon = s.client(), wrong = s.client("nope"), ok = s.client("s3cret-token");
  const std::string body = tiny_point(0.5).dump();
  HttpResponse r = anon.request("POST", "/api/v1/points", body, "application/json");
  EXPECT_EQ(r.status, 401);
  EXPECT_EQ(r.json()["field"], "Authorization");
  EXPECT_EQ(wrong.request("POST", "/api/v1/points", body, "application/json").status, 401);
  EXPECT_EQ(anon.post("/api/v1/worker/lease", {{"worker", "intruder"}}).status, 401);
  EXPECT_EQ(anon.request("DELETE", "/api/v1/maps/1").status, 401);
  EXPECT_EQ(anon.get("/api/v1/health").status, 200);  // reads stay open
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs"), 0);
  r = ok.request("POST", "/api/v1/points", body, "application/json");
  ASSERT_EQ(r.status, 202) << r.body;
  // the supervised worker got the token from the server and can do the runs
  const json done = wait_status(anon, "/api/v1/points/" + std::to_string(r.json()["id"].get<int>()),
                                {"done", "failed"}, 90);
  EXPECT_EQ(done["status"], "done") << done.dump();
  EXPECT_EQ(s.stop(), 0);
}

TEST(Service, StaleLeaseCannotCompleteAfterReLease) {
  Server s("stale");
  s.start({"--workers", "0", "--lease-seconds", "1", "--retry-backoff", "0"});
  HttpClient c = s.client();
  ASSERT_EQ(c.post("/api/v1/points", tiny_point(0.5)).status, 202);
  const std::string ev = regimemap::engine::engine_version();
  const json a = c.post("/api/v1/worker/lease", {{"worker", "A"}, {"engine_version", ev}}).json();
  const std::string key = a["key"], ta = a["token"];
  std::this_thread::sleep_for(1500ms);  // A is silent: its lease expires
  json b;
  ASSERT_TRUE(eventually(
      [&] {
        const HttpResponse r = c.post("/api/v1/worker/lease", {{"worker", "B"}});
        if (r.status == 200) b = r.json();
        return r.status == 200 && b["key"] == key;
      },
      10));
  EXPECT_EQ(b["attempt"], 2);
  const std::string tb = b["token"];
  const RealResult result = real_result(a, s.dir());
  const std::string& hdf = result.h5;
  const json& summary = result.summary;
  EXPECT_EQ(c.post("/api/v1/worker/heartbeat", {{"key", key}, {"token", ta}}).status, 409);
  EXPECT_EQ(c.request("PUT", "/api/v1/worker/runs/" + key + "/h5", hdf, "application/x-hdf5",
                      {{"X-Lease-Token", ta}})
                .status,
            409);
  HttpResponse r =
      c.post("/api/v1/worker/complete", {{"key", key}, {"token", ta}, {"summary", summary}});
  EXPECT_EQ(r.status, 409) << r.body;
  EXPECT_EQ(r.json()["error"], "lease_lost");
  EXPECT_EQ(c.post("/api/v1/worker/fail", {{"key", key}, {"token", ta}, {"reason", "late"}}).status,
            409);
  // B, the holder, completes; completing again is idempotent; A stays refused
  r = c.post("/api/v1/worker/complete", {{"key", key}, {"token", tb}, {"summary", summary}});
  EXPECT_EQ(r.status, 409) << "completion without the uploaded file must be refused";
  EXPECT_EQ(r.json()["field"], "h5");
  ASSERT_EQ(c.request("PUT", "/api/v1/worker/runs/" + key + "/h5", hdf, "application/x-hdf5",
                      {{"X-Lease-Token", tb}})
                .status,
            200);
  r = c.post("/api/v1/worker/complete", {{"key", key}, {"token", tb}, {"summary", summary}});
  EXPECT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(r.json()["duplicate"], false);
  r = c.post("/api/v1/worker/complete", {{"key", key}, {"token", tb}, {"summary", summary}});
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.json()["duplicate"], true);
  EXPECT_EQ(
      c.post("/api/v1/worker/complete", {{"key", key}, {"token", ta}, {"summary", summary}}).status,
      409);
  const json run = get_json(c, "/api/v1/runs/" + key);
  EXPECT_EQ(run["status"], "done");
  EXPECT_EQ(run["attempts"], 2);
  EXPECT_EQ(c.get("/api/v1/runs/" + key + "/h5").body, hdf);
  // the run's file is the winning lease's, in that lease's own folder, and the only one
  EXPECT_EQ(sql_text(s.db(), "SELECT h5_path FROM runs WHERE key = '" + key + "'"),
            key + "/" + tb + "/" + key + ".h5");
  std::vector<std::string> leases_with_files;
  for (const auto& e : fs::directory_iterator(s.results() / key))
    leases_with_files.push_back(e.path().filename().string());
  EXPECT_EQ(leases_with_files, std::vector<std::string>{tb});
  const std::string q =
      "SELECT count(*) FROM run_events WHERE run_key = '" + key + "' AND event = ";
  EXPECT_EQ(sql_int(s.db(), q + "'completed'"), 1);
  EXPECT_EQ(sql_int(s.db(), q + "'expired'"), 1);
  EXPECT_GE(sql_int(s.db(), q + "'stale'"), 2);
  EXPECT_EQ(s.stop(), 0);
}

// The server moves a result's files into its lease's folder before the transaction records it.
// If it dies between the two, the worker's retry of the completion finds them there (and checks
// them again) instead of being told to upload a file it no longer has.
TEST(Service, ACompletionRetriedAfterTheFilesMovedCompletes) {
  Server s("moved");
  s.start({"--workers", "0", "--retry-backoff", "0"});
  HttpClient c = s.client();
  json one = tiny_point(0.5);
  one.erase("replicas");
  ASSERT_EQ(c.post("/api/v1/runs", json{{"runs", {one}}}).status, 202);  // one run queued
  const std::string ev = regimemap::engine::engine_version();
  const json l = c.post("/api/v1/worker/lease", {{"worker", "A"}, {"engine_version", ev}}).json();
  ASSERT_TRUE(l.contains("key")) << l.dump();
  const std::string key = l["key"], token = l["token"];
  const RealResult result = real_result(l, s.dir());
  // as the first try left it: the file in the lease's folder, nothing staged, nothing recorded
  const fs::path placed = s.results() / key / token / (key + ".h5");
  fs::create_directories(placed.parent_path());
  std::ofstream(placed, std::ios::binary) << result.h5;
  // a forged summary is still refused, and the file with it
  json forged = result.summary;
  forged["stress"]["yy"] = forged["stress"]["yy"].get<double>() * 2;
  HttpResponse r =
      c.post("/api/v1/worker/complete", {{"key", key}, {"token", token}, {"summary", forged}});
  EXPECT_EQ(r.status, 422) << r.body;
  EXPECT_FALSE(fs::exists(placed));
  // the honest retry completes from the placed file
  const json l2 = c.post("/api/v1/worker/lease", {{"worker", "A"}, {"engine_version", ev}}).json();
  ASSERT_EQ(l2.value("key", ""), key) << l2.dump();
  const std::string token2 = l2["token"];
  const fs::path placed2 = s.results() / key / token2 / (key + ".h5");
  fs::create_directories(placed2.parent_path());
  std::ofstream(placed2, std::ios::binary) << result.h5;
  r = c.post("/api/v1/worker/complete",
             {{"key", key}, {"token", token2}, {"summary", result.summary}});
  EXPECT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(get_json(c, "/api/v1/runs/" + key)["status"], "done");
  EXPECT_EQ(c.get("/api/v1/runs/" + key + "/h5").body, result.h5);
  EXPECT_EQ(s.stop(), 0);
}

TEST(Service, PoisonRunFailsAfterThreeAttemptsWithoutBlockingTheQueue) {
  Server s("poison");
  s.start({"--workers", "1", "--retry-backoff", "0.2"});
  HttpClient c = s.client();
  json bad = tiny_point(0.55);
  bad["overlap_mean_limit"] = 1e-9;  // every run of this point stops at once: overlap too large
  HttpResponse r = c.post("/api/v1/points", bad);
  ASSERT_EQ(r.status, 202) << r.body;
  const int bad_id = r.json()["id"];
  r = c.post("/api/v1/points", tiny_point(0.5));
  ASSERT_EQ(r.status, 202) << r.body;
  const int good_id = r.json()["id"];
  const json good =
      wait_status(c, "/api/v1/points/" + std::to_string(good_id), {"done", "failed"}, 90);
  EXPECT_EQ(good["status"], "done") << good.dump();
  const json failed =
      wait_status(c, "/api/v1/points/" + std::to_string(bad_id), {"done", "failed"}, 90);
  ASSERT_EQ(failed["status"], "failed") << failed.dump();
  EXPECT_NE(failed.value("reason", "").find("overlap"), std::string::npos) << failed.dump();
  // the point failed with its first failed run; the others get their three attempts too
  json runs;
  EXPECT_TRUE(eventually(
      [&] {
        runs = c.get("/api/v1/points/" + std::to_string(bad_id)).json()["runs"];
        return std::all_of(runs.begin(), runs.end(),
                           [](const json& r) { return r["status"] == "failed"; });
      },
      60))
      << runs.dump();
  for (const json& run : runs) {
    EXPECT_EQ(run["status"], "failed");
    EXPECT_EQ(run["attempts"], 3);
    EXPECT_NE(run.value("error", "").find("overlap"), std::string::npos);
  }
  // a failed point is a cached answer too
  r = c.post("/api/v1/points", bad);
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.json()["status"], "failed");
  EXPECT_EQ(s.stop(), 0);
}

TEST(Service, KilledWorkerRunIsReLeasedAfterExpiryAndCompletesOnce) {
  Server s("killworker");
  s.start({"--workers", "1", "--lease-seconds", "2", "--retry-backoff", "0.2"},
          {"REGIMEMAP_TEST_PROGRESS_DELAY_MS=150"});
  HttpClient c = s.client();
  HttpResponse r = c.post("/api/v1/points", tiny_point(0.55, 1000, 3));
  ASSERT_EQ(r.status, 202);
  const std::string target = "/api/v1/points/" + std::to_string(r.json()["id"].get<int>());
  std::string victim;
  ASSERT_TRUE(eventually(
      [&] {
        const json point = c.get(target).json();
        for (const json& run : point["runs"])
          if (run["status"] == "running" && !run["progress"].is_null()) victim = run["key"];
        return !victim.empty();
      },
      30));
  const std::vector<pid_t> workers = s.workers();
  ASSERT_EQ(workers.size(), 1u);
  kill(workers[0], SIGKILL);
  const json done = wait_status(c, target, {"done", "failed"}, 120);
  ASSERT_EQ(done["status"], "done") << done.dump();
  const json run = get_json(c, "/api/v1/runs/" + victim);
  EXPECT_EQ(run["attempts"], 2);
  const std::string q =
      "SELECT count(*) FROM run_events WHERE run_key = '" + victim + "' AND event = ";
  EXPECT_EQ(sql_int(s.db(), q + "'completed'"), 1);
  EXPECT_EQ(sql_int(s.db(), q + "'expired'"), 1);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM run_events WHERE event = 'completed'"), 3);
  const std::vector<pid_t> now = s.workers();
  ASSERT_EQ(now.size(), 1u);  // restarted
  EXPECT_NE(now[0], workers[0]);
  EXPECT_NE(c.get("/metrics").body.find("regimemap_worker_restarts_total 1"), std::string::npos);
  EXPECT_EQ(s.stop(), 0);
}

// A server killed between moving a completion's files into its lease folder and recording them
// leaves that folder behind; the run is done again under another lease (CI saw 7 run files for
// 6 runs once, 2026-12-24). The next server removes folders no result names and no lease holds,
// and keeps the results.
TEST(Service, AStartingServerRemovesResultFoldersNoRunNames) {
  Server s("unclaimed");
  const std::vector<std::string> args = {"--workers", "2"};
  s.start(args);
  HttpClient c = s.client();
  HttpResponse r = c.post("/api/v1/maps", tiny_map({0.6}, 2));
  ASSERT_EQ(r.status, 202) << r.body;
  const std::string target = "/api/v1/maps/" + std::to_string(r.json()["id"].get<int>());
  ASSERT_EQ(wait_status(c, target, {"done", "failed"}, 120)["status"], "done");
  EXPECT_EQ(s.stop(), 0);
  std::vector<fs::path> kept;  // the runs' own result files
  for (auto it = fs::recursive_directory_iterator(s.results()); it != decltype(it)(); ++it)
    if (it->path().extension() == ".h5" && it->path().string().find("/.") == std::string::npos)
      kept.push_back(it->path());
  ASSERT_FALSE(kept.empty());
  // an unrecorded completion's folder beside the first run's result
  const fs::path key_dir = kept[0].parent_path().parent_path();
  const fs::path orphan = key_dir / "0123456789abcdef0123456789abcdef";
  fs::create_directories(orphan);
  fs::copy_file(kept[0], orphan / kept[0].filename());
  s.start(args);
  EXPECT_TRUE(eventually([&] { return !fs::exists(orphan); }, 30)) << orphan;
  for (const fs::path& f : kept) EXPECT_TRUE(fs::exists(f)) << f;
  const std::string log = read_text(s.log());
  EXPECT_NE(log.find("removed 1 result folders"), std::string::npos) << log;
  EXPECT_EQ(s.stop(), 0);
}

// A SIGTERM the moment the server says it listens stops it cleanly, exit status 0 (the signal
// handler was installed after that line: CI 2026-12-24 saw the previous test's stop at once
// after a start end by the default action, status -1).
TEST(Service, ASigtermRightAfterListeningStopsTheServerCleanly) {
  Server s("earlyterm");
  for (int i = 0; i < 3; ++i) {
    // held 300 ms after the line, where the handler used to be installed
    s.start({"--workers", "2"}, {"REGIMEMAP_TEST_DELAY_AFTER_LISTEN_MS=300"});
    EXPECT_EQ(s.stop(), 0) << "round " << i << "\n" << read_text(s.log());
  }
}

TEST(Service, KilledServerRestartsOnSameDatabaseAndFinishesTheMapExactlyOnce) {
  Server s("killserver");
  const std::vector<std::string> args = {"--workers", "2", "--lease-seconds", "3"};
  s.start(args, {"REGIMEMAP_TEST_PROGRESS_DELAY_MS=100"});
  HttpClient c = s.client();
  const json map = tiny_map({0.55, 0.6}, 3);
  HttpResponse r = c.post("/api/v1/maps", map);
  ASSERT_EQ(r.status, 202) << r.body;
  const int id = r.json()["id"];
  EXPECT_EQ(r.json()["points"], 6);
  EXPECT_EQ(r.json()["runs"], 6);
  const std::string target = "/api/v1/maps/" + std::to_string(id);
  ASSERT_TRUE(eventually(
      [&] {
        const json m = c.get(target).json();
        return m["progress"]["runs_done"].get<int>() >= 1 &&
               sql_int(s.db(), "SELECT count(*) FROM runs WHERE status = 'running'") >= 1;
      },
      60));
  s.kill9();
  // the workers die with their server (PR_SET_PDEATHSIG)
  for (pid_t w : s.old_workers())
    EXPECT_TRUE(eventually([&] { return !process_alive(w); }, 15)) << "orphan worker " << w;
  const long long interrupted =
      sql_int(s.db(), "SELECT count(*) FROM runs WHERE status = 'running'");

  s.start(args);  // same folder, same database; no delay now
  HttpClient c2 = s.client();
  const json m = wait_status(c2, target, {"done", "failed", "cancelled"}, 120);
  ASSERT_EQ(m["status"], "done") << m.dump();
  EXPECT_EQ(m["points"].size(), 6u);
  for (const json& p : m["points"]) EXPECT_EQ(p["status"], "done");
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM maps"), 1);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM map_points"), 6);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM points"), 6);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs"), 6);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs WHERE status = 'done'"), 6);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM run_events WHERE event = 'completed'"), 6);
  EXPECT_EQ(sql_int(s.db(),
                    "SELECT count(DISTINCT run_key) FROM run_events "
                    "WHERE event = 'completed'"),
            6);
  // the dead server's leases were handed back at start-up, not left to expire
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM run_events WHERE event = 'released'"),
            interrupted);
  // one run file per run, each the one its row names (staged and scratch files aside)
  int files = 0;
  for (auto it = fs::recursive_directory_iterator(s.results()); it != decltype(it)(); ++it) {
    if (it->path().filename().string()[0] == '.') {
      it.disable_recursion_pending();
      continue;
    }
    files += it->path().extension() == ".h5";
  }
  EXPECT_EQ(files, 6);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(DISTINCT h5_path) FROM runs WHERE status = 'done'"), 6);
  const std::string csv = c2.get(target + "?format=csv").body;
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 7) << csv;
  EXPECT_EQ(csv.substr(0, 19), "row,col,nu,kstar,po");
  EXPECT_EQ(s.stop(), 0);
}

TEST(Service, SigtermReturnsRunningRunsToTheQueue) {
  Server s("sigterm");
  s.start({"--workers", "1"}, {"REGIMEMAP_TEST_PROGRESS_DELAY_MS=150"});
  HttpClient c = s.client();
  HttpResponse r = c.post("/api/v1/points", tiny_point(0.6, 1000, 3));
  ASSERT_EQ(r.status, 202);
  ASSERT_TRUE(eventually(
      [&] { return sql_int(s.db(), "SELECT count(*) FROM runs WHERE status = 'running'") == 1; },
      30));
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(s.stop(), 0);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 8s);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs WHERE status = 'running'"), 0);
  EXPECT_EQ(sql_int(s.db(),
                    "SELECT count(*) FROM runs WHERE status = 'queued' AND attempts = 0 "
                    "AND key IN (SELECT run_key FROM run_events WHERE event = 'released')"),
            1);
  s.start({"--workers", "1"});
  HttpClient c2 = s.client();
  const json done = wait_status(c2, "/api/v1/points/1", {"done", "failed"}, 90);
  EXPECT_EQ(done["status"], "done") << done.dump();
  EXPECT_EQ(s.stop(), 0);
}

TEST(Service, ConcurrentOverlappingMapsQueueEachRunOnce) {
  Server s("concurrent");
  s.start({"--workers", "0"});
  std::vector<json> maps;
  for (int i = 0; i < 8; ++i)
    maps.push_back({{"nu", i % 2 ? json{0.5, 0.55} : json{0.55, 0.6}},
                    {"kstar", {{"min", 1000}, {"max", 100000}, {"count", i % 3 ? 3 : 5}}},
                    {"mu", 0.5},
                    {"eps", 0.7},
                    {"particles", 100},
                    {"max_strain", 2}});
  std::set<std::string> expected;
  for (const json& m : maps)
    for (const auto& p :
         regimemap::server::map_from_request(m, regimemap::engine::engine_version()).points)
      for (const auto& run : p.runs) expected.insert(run.key);
  std::atomic<int> ready{0}, accepted{0};
  std::vector<std::thread> clients;
  for (int i = 0; i < 8; ++i)
    clients.emplace_back([&, i] {
      HttpClient c = s.client();
      c.get("/api/v1/health");  // connected before the race starts
      ++ready;
      while (ready.load() < 8) std::this_thread::yield();
      if (c.post("/api/v1/maps", maps[i]).status == 202) ++accepted;
    });
  for (auto& t : clients) t.join();
  EXPECT_EQ(accepted.load(), 8);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM maps"), 8);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs"), static_cast<long long>(expected.size()));
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM run_events WHERE event = 'enqueued'"),
            static_cast<long long>(expected.size()));
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs WHERE status = 'queued'"),
            static_cast<long long>(expected.size()));
  EXPECT_EQ(s.stop(), 0);
}

TEST(Service, DeletingAMapCancelsOnlyRunsNoOtherRequestNeeds) {
  Server s("cancel");
  s.start({"--workers", "0"});
  HttpClient c = s.client();
  const json map = {{"nu", {0.5}},
                    {"kstar", {{"min", 1000}, {"max", 100000}, {"count", 3}}},
                    {"mu", 0.5},
                    {"eps", 0.7},
                    {"particles", 100}};
  const auto spec = regimemap::server::map_from_request(map, regimemap::engine::engine_version());
  HttpResponse r = c.post("/api/v1/maps", map);
  ASSERT_EQ(r.status, 202);
  const int id = r.json()["id"];
  json point = {{"nu", 0.5}, {"kstar", 100000}, {"mu", 0.5}, {"eps", 0.7}, {"particles", 100}};
  ASSERT_EQ(c.post("/api/v1/points", point).status, 202);  // shares the k* = 1e5 runs
  r = c.request("DELETE", "/api/v1/maps/" + std::to_string(id));
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(r.json()["runs_cancelled"], 4);               // k* = 1e3 and 1e4, 2 replicas each
  const std::string shared = spec.points[2].runs[1].key;  // centre of the last column
  EXPECT_EQ(get_json(c, "/api/v1/runs/" + shared)["status"], "queued");
  EXPECT_EQ(get_json(c, "/api/v1/runs/" + spec.points[0].runs[0].key)["status"], "cancelled");
  EXPECT_EQ(get_json(c, "/api/v1/maps/" + std::to_string(id))["status"], "cancelled");
  r = c.request("DELETE", "/api/v1/maps/" + std::to_string(id));
  EXPECT_EQ(r.json()["already_cancelled"], true);
  EXPECT_EQ(s.stop(), 0);
}

// The read-only endpoints the web page uses (issue 6): the list of maps with progress, a map's
// boundary polylines, and a run's stress time series read back from its HDF5 file.
TEST(Service, MapListBoundaryLinesAndRunTimeSeriesForThePage) {
  Server s("webapi");
  s.start({"--workers", "2"});
  HttpClient c = s.client();
  json list = get_json(c, "/api/v1/maps");
  EXPECT_EQ(list["total"], 0);
  EXPECT_TRUE(list["maps"].is_array() && list["maps"].empty()) << list.dump();

  json a = tiny_map({0.6, 0.5}, 3);  // rows not sorted: the boundaries must still join neighbours
  json b = a;
  b["nu"] = {0.55};
  b["kstar"]["count"] = 2;
  ASSERT_EQ(c.post("/api/v1/maps", a).status, 202);
  ASSERT_EQ(c.post("/api/v1/maps", b).status, 202);

  list = get_json(c, "/api/v1/maps");
  EXPECT_EQ(list["total"], 2);
  ASSERT_EQ(list["maps"].size(), 2u);
  EXPECT_EQ(list["maps"][0]["id"], 2);  // newest first
  EXPECT_EQ(list["maps"][1]["id"], 1);
  EXPECT_EQ(list["maps"][1]["rows"], json({0.6, 0.5}));
  EXPECT_EQ(list["maps"][1]["progress"]["points_total"], 6);
  EXPECT_EQ(list["maps"][0]["progress"]["points_total"], 2);
  EXPECT_EQ(list["maps"][1]["request"]["mu"], 0.5);
  EXPECT_FALSE(list["maps"][0].contains("points"));  // the list stays small
  const json one = get_json(c, "/api/v1/maps?limit=1");
  ASSERT_EQ(one["maps"].size(), 1u);
  EXPECT_EQ(one["maps"][0]["id"], 2);
  EXPECT_EQ(one["total"], 2);
  for (const char* bad : {"0", "abc", "501", ""}) {
    const HttpResponse r = c.get(std::string("/api/v1/maps?limit=") + bad);
    EXPECT_EQ(r.status, 400) << bad;
    EXPECT_EQ(r.json()["field"], "limit") << r.body;
  }

  const json m = wait_status(c, "/api/v1/maps/1", {"done", "failed", "cancelled"}, 120);
  ASSERT_EQ(m["status"], "done") << m.dump();
  list = get_json(c, "/api/v1/maps");
  const json& e1 = list["maps"][1];
  EXPECT_EQ(e1["status"], "done");
  EXPECT_EQ(e1["progress"]["points_done"], 6);
  EXPECT_EQ(e1["progress"]["runs_done"], e1["progress"]["runs_total"]);

  // boundary_lines: present exactly where grid neighbours' (most likely) regimes differ, inside
  // the grid, each point [nu, kstar]
  std::map<std::pair<int, int>, std::string> best;
  for (const json& p : m["points"]) {
    ASSERT_EQ(p["status"], "done") << p.dump();
    const std::string r = p["regime"];
    best[{p["row"], p["col"]}] = r == "uncertain" ? p["candidates"][0].get<std::string>() : r;
  }
  bool differ = false;
  for (const auto& [rc, r] : best)
    for (auto [dr, dc] : {std::pair{0, 1}, std::pair{1, 0}}) {
      auto it = best.find({rc.first + dr, rc.second + dc});
      differ |= it != best.end() && it->second != r;
    }
  ASSERT_TRUE(m["boundary_lines"].is_array()) << m.dump();
  EXPECT_EQ(!m["boundary_lines"].empty(), differ) << m.dump();
  for (const json& bl : m["boundary_lines"]) {
    ASSERT_EQ(bl["regimes"].size(), 2u);
    EXPECT_NE(bl["regimes"][0], bl["regimes"][1]);
    for (const json& line : bl["polylines"])
      for (const json& pt : line) {
        EXPECT_GE(pt[0].get<double>(), 0.5 - 1e-12);
        EXPECT_LE(pt[0].get<double>(), 0.6 + 1e-12);
        EXPECT_GE(pt[1].get<double>(), 1000 * (1 - 1e-9));
        EXPECT_LE(pt[1].get<double>(), 10000 * (1 + 1e-9));
      }
  }

  // the time series of a done run equals its HDF5 file; the steady window is the summary's
  const json point =
      get_json(c, "/api/v1/points/" + std::to_string(m["points"][1]["id"].get<int>()));
  std::string key;
  for (const json& r : point["runs"])
    if (r["role"] == "center") key = r["key"];
  ASSERT_FALSE(key.empty()) << point.dump();
  const json run = get_json(c, "/api/v1/runs/" + key);
  const auto f = regimemap::io::read_run_file(
      (s.results() / sql_text(s.db(), "SELECT h5_path FROM runs WHERE key = '" + key + "'"))
          .string());
  const std::vector<double>& strain = f.series.at("strain");
  json ts = get_json(c, "/api/v1/runs/" + key + "/timeseries");
  EXPECT_EQ(ts["key"], key);
  EXPECT_EQ(ts["source"], "h5");
  EXPECT_EQ(ts["rows"], strain.size());
  EXPECT_EQ(ts["stride"], 1);
  ASSERT_EQ(ts["strain"].size(), strain.size());
  ASSERT_EQ(ts["series"]["stress_yy"].size(), strain.size());
  const std::vector<double>& yy = f.series.at("stress_yy");
  for (std::size_t i = 0; i < yy.size(); i += 37)
    EXPECT_DOUBLE_EQ(ts["series"]["stress_yy"][i], yy[i]);
  EXPECT_TRUE(ts["series"].contains("stress_xy"));
  EXPECT_EQ(ts["steady"]["start_strain"], run["summary"]["transient_strain"]);
  EXPECT_EQ(ts["steady"]["end_strain"], run["summary"]["strain"]);
  EXPECT_EQ(ts["steady"]["start_row"], f.steady_start_row);
  EXPECT_EQ(ts["steady"]["mean"]["stress_yy"], run["summary"]["stress"]["yy"]);
  EXPECT_EQ(ts["steady"]["se"]["stress_xy"], run["summary"]["stress_se"]["xy"]);

  ts = get_json(c, "/api/v1/runs/" + key + "/timeseries?max_points=10");
  ASSERT_LE(ts["strain"].size(), 10u);
  EXPECT_GT(ts["stride"].get<int>(), 1);
  EXPECT_DOUBLE_EQ(ts["strain"][0], strain.front());
  EXPECT_DOUBLE_EQ(ts["strain"].back(), strain.back());  // the end of the run is kept
  EXPECT_DOUBLE_EQ(ts["strain"][1], strain[ts["stride"].get<std::size_t>()]);  // rows, not means

  struct Bad {
    std::string target;
    int status;
    std::string field;
  };
  for (const Bad& k :
       std::vector<Bad>{{"/api/v1/runs/" + key + "/timeseries?max_points=5", 400, "max_points"},
                        {"/api/v1/runs/" + std::string(64, 'a') + "/timeseries", 404, "key"},
                        {"/api/v1/runs/ABC/timeseries", 400, "key"}}) {
    const HttpResponse r = c.get(k.target);
    EXPECT_EQ(r.status, k.status) << k.target << " -> " << r.body;
    EXPECT_EQ(r.json()["field"], k.field) << r.body;
  }
  EXPECT_EQ(c.request("POST", "/api/v1/runs/" + key + "/timeseries", "{}").status, 405);
  EXPECT_EQ(s.stop(), 0);
}

// POST /api/v1/runs: a client's own runs (a calibration's) join the queue at their priority,
// once each, are run by the server's workers and come back with their summaries.
TEST(Service, AClientsRunsQueueAtTheirPriorityOnceAndComeBackWithTheirSummaries) {
  Server s("clientruns");
  s.start({"--workers", "0"});
  HttpClient c = s.client();
  const std::string ev = regimemap::engine::engine_version();
  json a = tiny_point(0.55), b = tiny_point(0.55);
  a.erase("replicas");
  b.erase("replicas");
  b["seed"] = 7;
  HttpResponse r = c.post("/api/v1/runs", json{{"runs", {a, b}}});
  ASSERT_EQ(r.status, 202) << r.body;
  json j = r.json();
  EXPECT_EQ(j["engine_version"], ev);
  ASSERT_EQ(j["runs"].size(), 2u);
  const std::string ka = j["runs"][0]["key"], kb = j["runs"][1]["key"];
  // the keys are the ones the client computes, so its cache and the server's agree
  EXPECT_EQ(ka, regimemap::schema::run_key(regimemap::schema::params_from_json(a), ev));
  EXPECT_EQ(kb, regimemap::schema::run_key(regimemap::schema::params_from_json(b), ev));
  EXPECT_NE(ka, kb);
  EXPECT_EQ(j["runs"][0]["status"], "queued");
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs WHERE priority = 5"), 2);
  // asked again: joined, not duplicated; asked at point priority: raised, never lowered
  r = c.post("/api/v1/runs", json{{"runs", {a, b, a}}});
  EXPECT_EQ(r.status, 202) << r.body;
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs"), 2);
  // the metrics count the runs this route queued, once each
  EXPECT_NE(c.get("/metrics").body.find("regimemap_runs_enqueued_total 2\n"), std::string::npos);
  r = c.post("/api/v1/runs", json{{"runs", {a}}, {"priority", "point"}});
  EXPECT_EQ(r.status, 202) << r.body;
  r = c.post("/api/v1/runs", json{{"runs", {a}}, {"priority", "map"}});
  EXPECT_EQ(sql_int(s.db(), "SELECT priority FROM runs WHERE key = '" + ka + "'"), 10);
  EXPECT_EQ(sql_int(s.db(), "SELECT priority FROM runs WHERE key = '" + kb + "'"), 5);
  // a map run queued after them leases after them: the calibration's b before the map's run
  json m = tiny_point(0.57);
  m.erase("replicas");
  r = c.post("/api/v1/runs", json{{"runs", {m}}, {"priority", "map"}});
  const std::string km = r.json()["runs"][0]["key"];
  const json
      lease1 = c.post("/api/v1/worker/lease", json{{"worker", "t"}, {"engine_version", ev}}).json(),
      lease2 = c.post("/api/v1/worker/lease", json{{"worker", "t"}, {"engine_version", ev}}).json(),
      lease3 = c.post("/api/v1/worker/lease", json{{"worker", "t"}, {"engine_version", ev}}).json();
  EXPECT_EQ(lease1.value("key", ""), ka) << lease1.dump();
  EXPECT_EQ(lease2.value("key", ""), kb) << lease2.dump();
  EXPECT_EQ(lease3.value("key", ""), km) << lease3.dump();
  for (const json& l : {lease1, lease2, lease3})
    c.post("/api/v1/worker/release", json{{"key", l["key"]}, {"token", l["token"]}});
  EXPECT_EQ(s.stop(), 0);

  // the same database with a worker: the runs are done and the answer carries their summaries
  s.start({"--workers", "1"});
  HttpClient c2 = s.client();
  for (const std::string& k : {ka, kb, km})
    EXPECT_EQ(wait_status(c2, "/api/v1/runs/" + k, {"done", "failed"}, 120).value("status", ""),
              "done");
  r = c2.post("/api/v1/runs", json{{"runs", {b, a}}});
  ASSERT_EQ(r.status, 200) << r.body;  // nothing left to wait for
  j = r.json();
  EXPECT_EQ(j["runs"][0]["key"], kb);
  EXPECT_EQ(j["runs"][0]["status"], "done");
  const auto sb = regimemap::io::summary_from_json(j["runs"][0]["summary"]);
  EXPECT_EQ(sb.params.seed, 7u);
  EXPECT_GT(sb.stress_elastic_scaled_yy, 0);
  EXPECT_EQ(regimemap::schema::run_key(sb.params, ev), kb);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs"), 3);
  EXPECT_EQ(s.stop(), 0);
}

// POST /api/v1/calibrations: bad data is refused naming the line and column; a good one runs as
// a separate process, a client of the server whose runs go to its queue; it reports progress
// and ends with its report, served as JSON and Markdown. The same calibration from the CLI,
// through the same server or on its own, gives the same report.
TEST(Service, CalibrationRunsAsItsOwnProcessAndReportsOverHttp) {
  Server s("calibration");
  s.start({"--workers", "1"});
  HttpClient c = s.client();
  const std::string head =
      "material.name,soft\nmaterial.diameter_m,0.001\nmaterial.density_kg_m3,1000\n"
      "material.exponent,1\nmaterial.k_n,1\nmaterial.mu,0.5\nmaterial.eps,0.7\n"
      "mode,nu,shear_rate_s,tau_yy_pa,tau_yy_u_pa,tau_xy_pa,tau_xy_u_pa\n";
  HttpResponse bad = c.post("/api/v1/calibrations",
                            json{{"data_csv", head + "volume,0.59,10,0.2,0.01,0.07,0.004\n"
                                                     "volume,0.9,10,0.2,0.01,0.07,0.004\n"}});
  EXPECT_EQ(bad.status, 400);
  EXPECT_EQ(bad.json()["field"], "data_csv.nu") << bad.body;
  EXPECT_NE(bad.json()["detail"].get<std::string>().find("line 10"), std::string::npos);
  bad = c.post("/api/v1/calibrations", json{{"data_csv", head}, {"candidates", {"magic"}}});
  EXPECT_EQ(bad.status, 400);
  bad = c.post("/api/v1/calibrations",
               json{{"data_csv", head + "volume,0.59,10,0.2,0.01,0.07,0.004\n"}, {"particles", 3}});
  EXPECT_EQ(bad.status, 400);
  EXPECT_EQ(bad.json()["field"], "particles");

  const json body = {{"data_csv", head + "volume,0.59,10,0.2,0.01,0.07,0.004\n"
                                         "volume,0.62,10,1.0,0.05,0.35,0.02\n"
                                         "volume,0.62,20,1.0,0.05,0.35,0.02\n"},
                     {"particles", 100},
                     {"max_strain", 4},
                     {"candidates", {"cohesion"}}};
  const HttpResponse r = c.post("/api/v1/calibrations", body);
  ASSERT_EQ(r.status, 202) << r.body;
  const std::string id = r.json()["id"];
  // a separate OS process of this executable, child of the server
  const bool seen = eventually(
      [&] {
        for (pid_t p : s.workers())  // the server's children: workers and the calibration
          if (read_text("/proc/" + std::to_string(p) + "/cmdline").find("calibrate") !=
              std::string::npos)
            return true;
        return false;
      },
      5);
  EXPECT_TRUE(seen) << "no calibrate process among the server's children";
  const json done = wait_status(c, "/api/v1/calibrations/" + id, {"done", "failed"}, 240);
  ASSERT_EQ(done.value("status", ""), "done") << done.dump();
  const json& rep = done["report"];
  for (const char* k : {"effect", "parameters", "rms_log_error_before", "rms_log_error_after",
                        "heldout_rms_log_error_before", "heldout_rms_log_error_after", "candidates",
                        "runs", "wall_seconds"})
    EXPECT_TRUE(rep.contains(k)) << k;
  EXPECT_GT(rep["runs"].get<int>(), 3);
  EXPECT_EQ(done["progress"]["runs"], rep["runs"]);
  const HttpResponse md = c.get("/api/v1/calibrations/" + id + "/report.md");
  EXPECT_EQ(md.status, 200);
  EXPECT_NE(md.body.find("# Calibration report: soft"), std::string::npos);
  EXPECT_EQ(c.get("/api/v1/calibrations/99").status, 404);

  // its runs went to the server's queue at calibration priority and were run by the workers:
  // no cache of its own, every distinct run once in the server's database
  const fs::path cal_dir = s.results().parent_path() / "calibrations" / id;
  EXPECT_FALSE(fs::exists(cal_dir / "runs")) << "the calibration kept a cache of its own";
  const long long executed = rep["runs_executed"].get<long long>();
  EXPECT_GT(executed, 3);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs WHERE priority = 5 AND status = 'done'"),
            executed);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(DISTINCT lease_owner) FROM runs WHERE priority = 5"), 1);
  // "jobs" means nothing when the workers run the runs: refused, not ignored
  json with_jobs = body;
  with_jobs["jobs"] = 2;
  const HttpResponse bad_jobs = c.post("/api/v1/calibrations", with_jobs);
  EXPECT_EQ(bad_jobs.status, 400);
  EXPECT_EQ(bad_jobs.json().value("field", ""), "jobs");

  // the CLI through the same server: the shared cache answers every run, the report is the same
  const std::string csv_path = (s.dir() / "data.csv").string();
  std::ofstream(csv_path) << body["data_csv"].get<std::string>();
  auto calibrate = [&](const std::string& out, const std::vector<std::string>& extra) {
    std::string cmd = std::string(REGIMEMAP_EXE) + " calibrate " + csv_path + " --out " +
                      (s.dir() / out).string() +
                      " --particles 100 --max-strain 4 --candidates cohesion --quiet";
    for (const std::string& e : extra) cmd += " " + e;
    const int rc =
        std::system((cmd + " > /dev/null 2> " + (s.dir() / (out + ".err")).string()).c_str());
    EXPECT_EQ(rc, 0) << cmd << ": " << read_text(s.dir() / (out + ".err"));
    return json::parse(read_text(s.dir() / out / "report.json"), nullptr, false);
  };
  const json via = calibrate("via-server", {"--server", s.url()});
  EXPECT_EQ(via.value("runs_executed", -1), 0) << "the server's cache did not answer";
  EXPECT_EQ(via.value("runs_cached", -1), rep["runs"].get<int>());
  EXPECT_FALSE(fs::exists(s.dir() / "via-server" / "runs"));
  // and on its own, with no server: the same engine gives the same runs, so the same report
  const json alone = calibrate("alone", {"--jobs", "2"});
  EXPECT_TRUE(fs::exists(s.dir() / "alone" / "runs"));
  for (const json* other : {&via, &alone})
    for (const char* k : {"effect", "parameters", "rms_log_error_before", "rms_log_error_after",
                          "candidates", "base_fit", "runs"})
      EXPECT_EQ((*other)[k], rep[k]) << k;
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs WHERE priority = 5"), executed);
  // started again into the same --out (a replay from its cache): the first start's trace of
  // evaluations is kept and the second's follows it, each line naming its start
  const json again = calibrate("alone", {"--jobs", "2"});
  EXPECT_EQ(again.value("runs_executed", -1), 0);
  std::vector<json> lines;
  {
    std::ifstream in(s.dir() / "alone" / "evaluations.jsonl");
    for (std::string l; std::getline(in, l);) lines.push_back(json::parse(l));
  }
  ASSERT_GE(lines.size(), 2u);
  ASSERT_EQ(lines.size() % 2, 0u);
  const std::size_t half = lines.size() / 2;
  const std::string first = lines.front().value("calibration_started", "");
  const std::string second = lines[half].value("calibration_started", "");
  EXPECT_FALSE(first.empty());
  EXPECT_NE(first, second);
  for (std::size_t i = 0; i < half; ++i) {
    EXPECT_EQ(lines[i].value("calibration_started", ""), first) << i;
    EXPECT_EQ(lines[half + i].value("calibration_started", ""), second) << i;
    for (const char* k : {"phase", "model", "theta", "chi2", "ok", "largest_residuals"})
      EXPECT_EQ(lines[half + i][k], lines[i][k]) << "evaluation " << i << " " << k;
    // the quantities that carry the chi2, largest |z| first, each no more than the whole
    const json& big = lines[i]["largest_residuals"];
    if (!lines[i].value("ok", false)) continue;
    ASSERT_TRUE(big.is_array() && !big.empty() && big.size() <= 3) << big.dump();
    double last = INFINITY;
    for (const json& b : big) {
      const double z = std::abs(b.at("z").get<double>());
      EXPECT_LE(z, last);
      EXPECT_LE(z * z, lines[i]["chi2"].get<double>() * (1 + 1e-9));
      EXPECT_GT(b.at("line").get<int>(), 0);
      last = z;
    }
  }
  // a server that is not there is named at once, and nothing is run here instead
  const fs::path err = s.dir() / "nowhere.err";
  const std::string cmd = "timeout 20 " + std::string(REGIMEMAP_EXE) + " calibrate " + csv_path +
                          " --server http://127.0.0.1:1 --quiet --out " +
                          (s.dir() / "nowhere").string() + " > /dev/null 2> " + err.string();
  const int rc = std::system(cmd.c_str());
  EXPECT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) != 0 && WEXITSTATUS(rc) != 124) << rc;
  EXPECT_NE(read_text(err).find("cannot reach the server at http://127.0.0.1:1"), std::string::npos)
      << read_text(err);
  EXPECT_FALSE(fs::exists(s.dir() / "nowhere" / "runs"));
}

// ---- hostile input (issue 16) ------------------------------------------------------------

TEST(Service, DeeplyNestedBodiesAreRefusedBeforeAnyWorkOnEveryRoute) {
  // 100,000 levels used to crash the server (recursive dump()); 64 KiB of them cost 10 s of a
  // network thread and 1.9 GB (a path string built per level before the unknown-field check)
  Server s("nested");
  s.start({"--workers", "0"});
  const std::string ev = regimemap::engine::engine_version();
  auto nest = [](int depth) {
    return "{\"a\": " + std::string(depth, '[') + std::string(depth, ']') + "}";
  };
  const long hwm0 = proc_status_kb(s.pid(), "VmHWM");
  ASSERT_GT(hwm0, 0);
  struct Case {
    std::string target;
    int depth;
  };
  // the JSON routes' limit is 64 KiB (4 MiB for calibrations, which carry their data inline)
  const std::vector<Case> cases = {{"/api/v1/calibrations", 100000},
                                   {"/api/v1/points", 32000},
                                   {"/api/v1/maps", 32000},
                                   {"/api/v1/worker/lease", 32000},
                                   {"/api/v1/worker/heartbeat", 32000},
                                   {"/api/v1/worker/complete", 32000},
                                   {"/api/v1/worker/fail", 32000},
                                   {"/api/v1/worker/release", 32000}};
  for (const Case& k : cases) {
    HttpClient c = s.client();
    const HttpResponse r = c.request("POST", k.target, nest(k.depth), "application/json");
    EXPECT_EQ(r.status, 400) << k.target << ": " << r.body.substr(0, 300);
    EXPECT_EQ(r.json().value("field", ""), "body") << k.target;
    EXPECT_NE(r.body.find("deeper than 32"), std::string::npos) << r.body.substr(0, 300);
    EXPECT_LT(r.body.size(), 1000u) << "the nesting must not be echoed";
  }
  // 32 levels are still JSON the routes read (and refuse for what they hold, not how)
  HttpClient c = s.client();
  json deep = 1;
  for (int i = 0; i < 30; ++i) deep = json::array({deep});
  json body = tiny_point(0.5);
  body["nu"] = deep;
  HttpResponse r = c.post("/api/v1/points", body);
  EXPECT_EQ(r.status, 400);
  EXPECT_EQ(r.json().value("field", ""), "nu") << r.body;
  EXPECT_TRUE(s.running());
  EXPECT_EQ(c.get("/api/v1/health").status, 200);
  const long hwm1 = proc_status_kb(s.pid(), "VmHWM");
  EXPECT_LT(hwm1 - hwm0, 100 * 1024) << "peak resident memory rose by " << (hwm1 - hwm0) << " kB";
  std::printf("nested bodies: peak resident memory %ld -> %ld kB\n", hwm0, hwm1);
}

TEST(Service, TransferCodingOtherThanChunkedIsRefusedAndNothingIsSmuggled) {
  Server s("smuggle");
  s.start({"--workers", "0"});
  // gzip without chunked: the body's end is undefined; what follows must not be served as a
  // second request (a proxy in front would not have seen it)
  for (const std::string te : {"gzip", "chunked, gzip", "identity"}) {
    const int fd = tcp_connect(s.port());
    ASSERT_GE(fd, 0);
    const std::string req =
        "POST /api/v1/points HTTP/1.1\r\nHost: 127.0.0.1\r\nTransfer-Encoding: " + te +
        "\r\nContent-Type: application/json\r\n\r\n"
        "GET /api/v1/health HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n";
    ASSERT_EQ(send(fd, req.data(), req.size(), MSG_NOSIGNAL), static_cast<ssize_t>(req.size()));
    const std::string got = read_until_closed(fd);
    close(fd);
    EXPECT_EQ(got.rfind("HTTP/1.1 400", 0), 0u) << te << ": " << got.substr(0, 200);
    std::size_t responses = 0;
    for (std::size_t at = got.find("HTTP/1.1 "); at != std::string::npos;
         at = got.find("HTTP/1.1 ", at + 1))
      ++responses;
    EXPECT_EQ(responses, 1u) << te << ": the trailing request was served:\n" << got;
    EXPECT_NE(got.find("Transfer-Encoding"), std::string::npos) << got;
  }
  // chunked is still read
  const int fd = tcp_connect(s.port());
  const std::string body = tiny_point(0.5).dump();
  char size[16];
  std::snprintf(size, sizeof size, "%zx", body.size());
  const std::string req =
      "POST /api/v1/points HTTP/1.1\r\nHost: 127.0.0.1\r\nTransfer-Encoding: chunked\r\n"
      "Content-Type: application/json\r\nConnection: close\r\n\r\n" +
      std::string(size) + "\r\n" + body + "\r\n0\r\n\r\n";
  ASSERT_EQ(send(fd, req.data(), req.size(), MSG_NOSIGNAL), static_cast<ssize_t>(req.size()));
  const std::string got = read_until_closed(fd);
  close(fd);
  EXPECT_EQ(got.rfind("HTTP/1.1 202", 0), 0u) << got.substr(0, 300);
}

TEST(Service, ForgedTokenWorkerCallsRecordNothing) {
  Server s("forged");
  s.start({"--workers", "0"});
  HttpClient c = s.client();
  ASSERT_EQ(c.post("/api/v1/points", tiny_point(0.5)).status, 202);
  const std::string ev = regimemap::engine::engine_version();
  const json a = c.post("/api/v1/worker/lease", {{"worker", "A"}, {"engine_version", ev}}).json();
  const std::string key = a["key"], token = a["token"];
  const long long rows0 = sql_int(s.db(), "SELECT count(*) FROM run_events");
  ASSERT_GT(rows0, 0);
  for (int k = 0; k < 300; ++k) {
    char forged[33];
    std::snprintf(forged, sizeof forged, "%032x", 0xf00d0000 + k);
    const json b = {{"key", key}, {"token", forged}, {"reason", "forged"}};
    const json summary = {{"key", key}, {"status", "converged"}};
    EXPECT_EQ(c.post(k % 2 ? "/api/v1/worker/fail" : "/api/v1/worker/complete",
                     k % 2 ? b : json{{"key", key}, {"token", forged}, {"summary", summary}})
                  .status,
              409);
  }
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM run_events"), rows0)
      << "a token never issued for the run left rows";
  // the holder's own failure is recorded, once
  EXPECT_EQ(
      c.post("/api/v1/worker/fail", {{"key", key}, {"token", token}, {"reason", "real"}}).status,
      200);
  const long long rows1 = sql_int(s.db(), "SELECT count(*) FROM run_events");
  EXPECT_GT(rows1, rows0);
  // and a late call with that (once valid) token is remembered as stale: it came from a worker
  EXPECT_EQ(
      c.post("/api/v1/worker/fail", {{"key", key}, {"token", token}, {"reason", "late"}}).status,
      409);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM run_events WHERE event = 'stale'"), 1);
}

TEST(Service, ConnectionFloodDoesNotStarveHealth) {
  // 20,200 idle sockets used to exhaust the descriptors. Now, at the cap, a new connection
  // closes the one that has waited longest for a request; a client that sends its request at
  // once is served whatever the flood holds.
  Server s("flood");
  s.start({"--workers", "0", "--max-connections", "256"});
  std::vector<int> flood;
  for (int k = 0; k < 3000; ++k) {
    const int fd = tcp_connect(s.port(), false);
    if (fd >= 0) flood.push_back(fd);
  }
  ASSERT_GT(flood.size(), 2900u);
  std::vector<double> ms;
  for (int k = 0; k < 40; ++k) {
    // more idle sockets between the health checks: the flood goes on
    for (int j = 0; j < 50; ++j) {
      const int fd = tcp_connect(s.port(), false);
      if (fd >= 0) flood.push_back(fd);
    }
    HttpClient c = s.client();
    const auto t0 = std::chrono::steady_clock::now();
    const HttpResponse r = c.get("/api/v1/health");
    ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    EXPECT_EQ(r.status, 200) << r.body;
  }
  std::sort(ms.begin(), ms.end());
  std::printf("health during a flood of %zu idle sockets (cap 256): median %.2f ms, max %.2f ms\n",
              flood.size(), ms[ms.size() / 2], ms.back());
  EXPECT_LT(ms[ms.size() / 2], 50.0);
  for (int fd : flood) close(fd);
  HttpClient c = s.client();
  const std::string m = c.get("/metrics").body;
  const auto at = m.find("\nregimemap_http_connections_evicted_total ");
  ASSERT_NE(at, std::string::npos);
  EXPECT_GT(std::stol(m.substr(at + 42)), 2000) << m.substr(at, 80);
  EXPECT_TRUE(s.running());
}

// Issue 36: a calibration is estimated before it starts (nothing started); DELETE ends its
// process and the runs it sent to the queue, and refuses any run it sends later; one whose
// process was killed says so in its status, not "failed" with nothing after it.
TEST(Service, ACancelledCalibrationEndsItsProcessAndItsRunsAndAKilledOneSaysWhy) {
  Server s("calcancel");
  // runs that last long enough to be cancelled: the worker sleeps 200 ms per progress report
  s.start({"--workers", "1"}, {"REGIMEMAP_TEST_PROGRESS_DELAY_MS=200"});
  HttpClient c = s.client();
  const json body = {{"data_csv", two_row_calibration_csv()},
                     {"particles", 60},
                     {"max_strain", 6},
                     {"candidates", {"cohesion"}},
                     {"run_budget", 12}};
  const HttpResponse est = c.post("/api/v1/calibrations?estimate=1", body);
  ASSERT_EQ(est.status, 200) << est.body;
  EXPECT_EQ(est.json()["estimate"], true);
  EXPECT_EQ(est.json()["budget"]["run_budget"], 12);
  EXPECT_GT(est.json()["cost"]["dearest_row_cpu_hours"].get<double>(), 0);
  // the bound where rows are raised to max_particles (the default 1000 against 60 here)
  EXPECT_GT(est.json()["cost"]["cpu_hours_at_most"].get<double>(),
            10 * est.json()["cost"]["cpu_hours"].get<double>())
      << est.body;
  EXPECT_EQ(c.get("/api/v1/calibrations/1").status, 404) << "an estimate starts nothing";
  json bad = body;
  bad["run_budget"] = "abc";
  const HttpResponse b = c.post("/api/v1/calibrations?estimate=1", bad);
  EXPECT_EQ(b.status, 400);
  EXPECT_EQ(b.json().value("field", ""), "run_budget");
  EXPECT_NE(b.json().value("detail", "").find("[1, 100000]"), std::string::npos) << b.body;

  auto calibrate_child = [&]() -> pid_t {
    for (pid_t p : s.workers())
      if (read_text("/proc/" + std::to_string(p) + "/cmdline").find("calibrate") !=
          std::string::npos)
        return p;
    return -1;
  };
  const HttpResponse r = c.post("/api/v1/calibrations", body);
  ASSERT_EQ(r.status, 202) << r.body;
  const std::string id = r.json()["id"];
  auto unfinished = [&] {
    return sql_int(s.db(),
                   "SELECT count(*) FROM runs WHERE priority = 5 AND status IN ('queued', "
                   "'running')");
  };
  ASSERT_TRUE(eventually([&] { return unfinished() > 0; }, 60)) << "it queued no runs";
  const pid_t child = calibrate_child();
  ASSERT_GT(child, 0);
  const HttpResponse del = c.request("DELETE", "/api/v1/calibrations/" + id);
  ASSERT_EQ(del.status, 200) << del.body;
  EXPECT_GT(del.json()["runs_sent"].get<int>(), 0);
  EXPECT_GT(del.json()["runs_cancelled"].get<int>(), 0);
  const json st = json::parse(c.get("/api/v1/calibrations/" + id).body);
  EXPECT_EQ(st["status"], "cancelled");
  EXPECT_NE(st.value("reason", "").find("cancelled"), std::string::npos) << st.dump();
  EXPECT_EQ(calibrate_child(), -1) << "its process still runs";
  // its runs leave the queue (the running one at its worker's next heartbeat)
  EXPECT_TRUE(eventually([&] { return unfinished() == 0; }, 30)) << unfinished() << " left";
  // a run it sends now is refused; a second DELETE says it was cancelled already
  const HttpResponse late =
      c.post("/api/v1/calibrations/" + id + "/api/v1/runs",
             json{{"runs", json::array({json{{"nu", 0.6}, {"kstar", 1e4}, {"particles", 60}}})}});
  EXPECT_EQ(late.status, 409) << late.body;
  const HttpResponse again = c.request("DELETE", "/api/v1/calibrations/" + id);
  EXPECT_EQ(again.status, 200);
  EXPECT_EQ(again.json()["already"], true);

  // a calibration whose process is killed: failed, and why
  json other = body;
  other["seed"] = 2;
  const HttpResponse r2 = c.post("/api/v1/calibrations", other);
  ASSERT_EQ(r2.status, 202) << r2.body;
  const std::string id2 = r2.json()["id"];
  pid_t child2 = -1;
  ASSERT_TRUE(eventually([&] { return (child2 = calibrate_child()) > 0; }, 10));
  kill(child2, SIGKILL);
  const json failed = wait_status(c, "/api/v1/calibrations/" + id2, {"failed", "done"}, 30);
  EXPECT_EQ(failed.value("status", ""), "failed") << failed.dump();
  EXPECT_NE(failed.value("reason", "").find("killed by signal 9"), std::string::npos)
      << failed.dump();
  EXPECT_EQ(c.request("DELETE", "/api/v1/calibrations/" + id2).status, 409);
  EXPECT_EQ(s.stop(), 0);
}

TEST(Service, CalibrationProcessesAreCappedAndReaped) {
  Server s("calcap");
  s.start({"--workers", "1", "--max-calibrations", "1"});
  HttpClient c = s.client();
  const std::string csv = two_row_calibration_csv();
  const json body = {{"data_csv", csv},
                     {"particles", 60},
                     {"max_strain", 2},
                     {"candidates", {"cohesion"}},
                     {"run_budget", 12}};
  const HttpResponse a = c.post("/api/v1/calibrations", body);
  ASSERT_EQ(a.status, 202) << a.body;
  const HttpResponse b = c.post("/api/v1/calibrations", body);
  EXPECT_EQ(b.status, 503) << b.body;
  EXPECT_EQ(b.json().value("error", ""), "busy");
  const std::string id = a.json()["id"];
  const json done = wait_status(c, "/api/v1/calibrations/" + id, {"done", "failed"}, 240);
  EXPECT_TRUE(done.contains("status")) << done.dump();
  // finished processes are collected by the server itself within about a second
  auto zombies = [&] {
    int n = 0;
    for (const auto& e : fs::directory_iterator("/proc")) {
      const std::string name = e.path().filename().string();
      if (name.find_first_not_of("0123456789") != std::string::npos) continue;
      const std::string st = read_text(e.path() / "stat");
      const auto close = st.rfind(')');
      if (close == std::string::npos) continue;
      std::istringstream rest(st.substr(close + 2));
      char state;
      int ppid;
      rest >> state >> ppid;
      n += ppid == s.pid() && state == 'Z';
    }
    return n;
  };
  EXPECT_TRUE(eventually([&] { return zombies() == 0; }, 3)) << zombies() << " zombies";
  // the calibration child inherited no socket of the server (listening or clients'): the only
  // sockets it holds are its own connections to the server, none of them one of the server's
  auto sockets_of = [](pid_t p) {
    std::set<std::string> out;
    std::error_code ec;
    for (const auto& fd : fs::directory_iterator("/proc/" + std::to_string(p) + "/fd", ec)) {
      const std::string t = fs::read_symlink(fd.path(), ec).string();
      if (t.rfind("socket:", 0) == 0) out.insert(t);
    }
    return out;
  };
  // (another seed: the first calibration's runs are all in the server's cache now, and a
  // calibration answered from it ends before its process can be looked at)
  json again = body;
  again["seed"] = 2;
  again["max_strain"] = 4;
  EXPECT_EQ(c.post("/api/v1/calibrations", again).status, 202);
  bool checked = false;
  eventually(
      [&] {
        for (pid_t p : s.workers()) {
          const std::string cmdline = read_text("/proc/" + std::to_string(p) + "/cmdline");
          if (cmdline.find("calibrate") == std::string::npos) continue;
          EXPECT_NE(cmdline.find("--server"), std::string::npos) << "not a client of the queue";
          const std::set<std::string> server = sockets_of(s.pid());
          for (const std::string& sock : sockets_of(p))
            EXPECT_EQ(server.count(sock), 0u) << "calibration process " << p << " holds " << sock;
          checked = true;
          return true;
        }
        return false;
      },
      5);
  EXPECT_TRUE(checked) << "no calibration process seen";
}

TEST(Service, ForgedResultsAreRefusedAndTheRunGoesBackToTheQueue) {
  // 15 bytes with the HDF5 magic and {"key": K, "status": "converged"} used to finish a run for
  // good, its point "failed". Each forgery here is tried on a run of its own (a run has 3
  // attempts), with the holder's real result at hand to forge from.
  Server s("forgedresult");
  // a refused result is a failed attempt: the backoff keeps the run out of the next leases
  s.start({"--workers", "0", "--retry-backoff", "600"});
  HttpClient c = s.client();
  ASSERT_EQ(c.post("/api/v1/points", tiny_point(0.5)).status, 202);
  ASSERT_EQ(c.post("/api/v1/points", tiny_point(0.55)).status, 202);
  const std::string ev = regimemap::engine::engine_version();
  auto lease = [&] {
    return c.post("/api/v1/worker/lease", {{"worker", "W"}, {"engine_version", ev}}).json();
  };
  auto upload_and_complete = [&](const json& lz, const std::string& h5, const json& summary) {
    const std::string k = lz["key"], t = lz["token"];
    EXPECT_EQ(c.request("PUT", "/api/v1/worker/runs/" + k + "/h5", h5, "application/x-hdf5",
                        {{"X-Lease-Token", t}})
                  .status,
              200);
    return c.post("/api/v1/worker/complete", {{"key", k}, {"token", t}, {"summary", summary}});
  };
  // a lease holder's upload that is not HDF5 is refused and stages nothing
  {
    const json l = lease();
    const HttpResponse nh =
        c.request("PUT", "/api/v1/worker/runs/" + l["key"].get<std::string>() + "/h5", "not hdf5",
                  "application/x-hdf5", {{"X-Lease-Token", l["token"]}});
    EXPECT_EQ(nh.status, 400) << nh.body;
    EXPECT_EQ(nh.json().value("field", ""), "body");
    c.post("/api/v1/worker/release", {{"key", l["key"]}, {"token", l["token"]}});
  }
  const std::vector<std::pair<
      std::string, std::function<std::pair<std::string, json>(const json&, const RealResult&)>>>
      forgeries = {
          {"magic bytes and a two-field summary",
           [](const json& l, const RealResult&) {
             return std::make_pair(std::string("\x89HDF\r\n\x1a\n", 8) + "1234567",
                                   json{{"key", l["key"]}, {"status", "converged"}});
           }},
          {"a real summary with a file that is not HDF5 inside",
           [](const json&, const RealResult& r) {
             return std::make_pair(std::string("\x89HDF\r\n\x1a\n", 8) + std::string(4000, 'x'),
                                   r.summary);
           }},
          {"parameters of another run",
           [](const json&, const RealResult& r) {
             json sm = r.summary;
             sm["params"]["mu"] = 0.1;
             return std::make_pair(r.h5, sm);
           }},
          {"a stress the file does not carry",
           [](const json&, const RealResult& r) {
             json sm = r.summary;
             sm["stress"]["xy"] = 1e6;
             return std::make_pair(r.h5, sm);
           }},
      };
  std::set<std::string> forged_keys;
  for (const auto& [what, forge] : forgeries) {
    const json l = lease();
    ASSERT_TRUE(l.contains("key")) << what << ": nothing to lease";
    const std::string key = l["key"];
    EXPECT_TRUE(forged_keys.insert(key).second) << what << ": a refused run was leased again";
    const RealResult real = real_result(l, s.dir());
    const auto [h5, summary] = forge(l, real);
    const HttpResponse r = upload_and_complete(l, h5, summary);
    EXPECT_EQ(r.status, 422) << what << ": " << r.body;
    EXPECT_EQ(r.json().value("error", ""), "invalid_result") << what;
    const json run = get_json(c, "/api/v1/runs/" + key);
    EXPECT_EQ(run["status"], "queued") << what << ": the run goes back to the queue";
    // no file of the refused result is left, staged or in a lease's folder
    EXPECT_FALSE(fs::exists(s.results() / key)) << what;
    for (const auto& e : fs::directory_iterator(s.results() / ".staging"))
      EXPECT_EQ(e.path().filename().string().rfind(key, 0), std::string::npos) << e.path();
  }
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs WHERE status = 'done'"), 0);
  // the holder's real result of a leased run is accepted
  const json l2 = lease();
  ASSERT_TRUE(l2.contains("key"));
  const RealResult r2 = real_result(l2, s.dir());
  // ... but a run file or junk is not a checkpoint: 422, and nothing a later lease resumes from
  for (const std::string& body : {r2.h5, std::string("\x89HDF\r\n\x1a\n", 8) + "junk"}) {
    const HttpResponse cr =
        c.request("PUT", "/api/v1/worker/runs/" + l2["key"].get<std::string>() + "/checkpoint",
                  body, "application/x-hdf5", {{"X-Lease-Token", l2["token"]}});
    EXPECT_EQ(cr.status, 422) << cr.body;
    EXPECT_EQ(cr.json().value("error", ""), "invalid_checkpoint");
  }
  EXPECT_FALSE(get_json(c, "/api/v1/runs/" + l2["key"].get<std::string>()).contains("checkpoint"));
  const HttpResponse r = upload_and_complete(l2, r2.h5, r2.summary);
  EXPECT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs WHERE status = 'done'"), 1);
  // reading the damaged files left nothing of HDF5's open: it closes cleanly at exit
  EXPECT_EQ(s.stop(), 0);
  const std::string log = read_text(s.log());
  EXPECT_EQ(log.find("infinite loop"), std::string::npos) << log;
  EXPECT_EQ(log.find("HDF5-DIAG"), std::string::npos) << log;
}

TEST(Service, UploadsStreamToDiskAndForgedOnesAreRefusedOnTheHeader) {
  // uploads used to be held in memory whole before the token or even the route was checked
  Server s("upload");
  s.start({"--workers", "0"});
  HttpClient c = s.client();
  ASSERT_EQ(c.post("/api/v1/points", tiny_point(0.5)).status, 202);
  const std::string ev = regimemap::engine::engine_version();
  const json l = c.post("/api/v1/worker/lease", {{"worker", "W"}, {"engine_version", ev}}).json();
  const std::string key = l["key"], token = l["token"];
  const long hwm0 = proc_status_kb(s.pid(), "VmHWM");
  // 50 MB with a token never issued: answered on the header
  std::string big(50u << 20, 'x');
  std::memcpy(big.data(), "\x89HDF\r\n\x1a\n", 8);
  try {
    const HttpResponse r =
        c.request("PUT", "/api/v1/worker/runs/" + key + "/h5", big, "application/x-hdf5",
                  {{"X-Lease-Token", std::string(32, 'f')}});
    EXPECT_EQ(r.status, 409) << r.body.substr(0, 200);
  } catch (const std::exception&) {
    // the server may close before the client has sent it all: that is the point
  }
  // 150 MB from the holder: streamed to the staging folder, not into memory
  big.resize(150u << 20, 'y');
  HttpClient holder = s.client();
  holder.set_timeout(120s);
  const HttpResponse r = holder.request("PUT", "/api/v1/worker/runs/" + key + "/h5", big,
                                        "application/x-hdf5", {{"X-Lease-Token", token}});
  EXPECT_EQ(r.status, 200) << r.body.substr(0, 200);
  EXPECT_EQ(r.json().value("stored", 0LL), static_cast<long long>(big.size()));
  const long hwm1 = proc_status_kb(s.pid(), "VmHWM");
  std::printf("uploads of 50 MB (forged) and 150 MB: server peak resident memory %ld -> %ld kB\n",
              hwm0, hwm1);
  EXPECT_LT(hwm1 - hwm0, 100 * 1024);
  std::size_t staged = 0;
  for (const auto& e : fs::directory_iterator(s.results() / ".staging"))
    if (e.path().string().find(key) != std::string::npos && e.path().extension() == ".h5")
      staged = fs::file_size(e.path());
  EXPECT_EQ(staged, big.size());
  EXPECT_EQ(c.get("/api/v1/health").status, 200);
}

TEST(Service, ListingBigMapsDoesNotDelayHealthOrLeases) {
  // GET /maps used to bisect for the newest map with three aggregate joins per probe, all on
  // the one DB thread: 100 maps of 2,500 points took 3.6 s a call, and 10 calls delayed health
  // by 22 s (and leases and heartbeats with it). Now a page is read on its own connection.
  Server s("listmaps");
  s.start({"--workers", "0"});
  HttpClient c = s.client();
  c.set_timeout(120s);
  const int kMaps = 8;
  for (int m = 0; m < kMaps; ++m) {
    json nu = json::array();
    for (int i = 0; i < 50; ++i) nu.push_back(0.30 + 0.006 * i);
    const json req = {{"nu", nu},
                      {"kstar", {{"min", 1e3}, {"max", 1e6}, {"count", 50}}},
                      {"mu", 0.1 + 0.05 * m},
                      {"eps", 0.7},
                      {"particles", 100},
                      {"replicas", 1}};
    const HttpResponse r = c.post("/api/v1/maps", req);
    ASSERT_EQ(r.status, 202) << r.body.substr(0, 300);
  }
  const json page = get_json(c, "/api/v1/maps?limit=3");
  EXPECT_EQ(page["total"], kMaps);
  ASSERT_EQ(page["maps"].size(), 3u);
  EXPECT_EQ(page["maps"][0]["id"], kMaps);  // newest first
  EXPECT_EQ(page["maps"][0]["progress"]["points_total"], 2500);
  EXPECT_EQ(page["next_before"], kMaps - 2);
  const json rest = get_json(c, "/api/v1/maps?before=" + std::to_string(kMaps - 2));
  EXPECT_EQ(rest["maps"].size(), static_cast<std::size_t>(kMaps - 3));
  EXPECT_TRUE(rest["next_before"].is_null());
  // 16 clients list every map again and again; health and leases go on meanwhile
  std::atomic<bool> stop{false};
  std::atomic<int> lists{0};
  std::vector<std::thread> listers;
  for (int k = 0; k < 16; ++k)
    listers.emplace_back([&] {
      HttpClient lc = s.client();
      lc.set_timeout(300s);
      while (!stop) {
        if (lc.get("/api/v1/maps?limit=50").status == 200) ++lists;
      }
    });
  std::this_thread::sleep_for(300ms);
  std::vector<double> health_ms, lease_ms;
  const std::string ev = regimemap::engine::engine_version();
  for (int k = 0; k < 20; ++k) {
    HttpClient hc = s.client();
    auto t0 = std::chrono::steady_clock::now();
    EXPECT_EQ(hc.get("/api/v1/health").status, 200);
    health_ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    t0 = std::chrono::steady_clock::now();
    EXPECT_EQ(hc.post("/api/v1/worker/lease", {{"worker", "W"}, {"engine_version", ev}}).status,
              200);
    lease_ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    std::this_thread::sleep_for(50ms);
  }
  stop = true;
  for (auto& t : listers) t.join();
  std::sort(health_ms.begin(), health_ms.end());
  std::sort(lease_ms.begin(), lease_ms.end());
  std::printf(
      "while 16 clients listed %d maps of 2,500 points (%d pages): health median %.1f ms, max "
      "%.1f ms; lease median %.1f ms, max %.1f ms\n",
      kMaps, lists.load(), health_ms[10], health_ms.back(), lease_ms[10], lease_ms.back());
  EXPECT_GT(lists.load(), 0);
  EXPECT_LT(health_ms[10], 50.0);
  EXPECT_LT(lease_ms[10], 50.0);
}

TEST(Service, KilledWorkersRunResumesFromItsCheckpointAndGivesTheUninterruptedSummary) {
  Killer killer;
  Server s("resume");
  s.start({"--workers", "0", "--lease-seconds", "2", "--retry-backoff", "0.2"});
  HttpClient c = s.client();
  json point = tiny_point(0.55, 1000, 12);
  point["target_se"] = 1e-4;  // runs to the strain limit: 12 blocks
  HttpResponse r = c.post("/api/v1/points", point);
  ASSERT_EQ(r.status, 202) << r.body;
  const std::string target = "/api/v1/points/" + std::to_string(r.json()["id"].get<int>());
  // worker A: slowed to 0.3 s a block, a checkpoint at every block
  const fs::path log_a = s.dir() / "worker-a.log", log_b = s.dir() / "worker-b.log";
  const pid_t a = start_worker(s, log_a, {"--id", "A", "--checkpoint-every", "0.01"},
                               {"REGIMEMAP_TEST_PROGRESS_DELAY_MS=300"});
  ASSERT_GT(a, 0);
  killer.pids.push_back(a);
  std::string key;
  double at_strain = 0;
  ASSERT_TRUE(eventually(
      [&] {
        const json point_now = c.get(target).json();
        for (const json& pr : point_now["runs"]) {  // A's first run
          const json run = get_json(c, "/api/v1/runs/" + pr["key"].get<std::string>());
          if (!run.contains("checkpoint")) continue;
          key = pr["key"];
          at_strain = run["checkpoint"]["strain"].get<double>();
        }
        return at_strain >= 6;
      },
      60))
      << read_text(log_a);
  kill(a, SIGKILL);  // at about half the run
  waitpid(a, nullptr, 0);
  killer.pids[0] = -1;
  EXPECT_LT(at_strain, 12);
  EXPECT_TRUE(fs::exists(s.results() / ".checkpoints" / (key + ".h5")));

  // worker B takes the run over once A's lease expires, and resumes it (and does the point's
  // other runs)
  const pid_t b = start_worker(s, log_b, {"--id", "B"});
  ASSERT_GT(b, 0);
  killer.pids.push_back(b);
  const json done = wait_status(c, target, {"done", "failed"}, 90);
  kill(b, SIGTERM);
  waitpid(b, nullptr, 0);
  killer.pids[1] = -1;
  ASSERT_EQ(done["status"], "done") << done.dump() << read_text(log_b);
  EXPECT_NE(read_text(log_b).find("resuming run " + key.substr(0, 12)), std::string::npos)
      << read_text(log_b);
  const json run = get_json(c, "/api/v1/runs/" + key);
  EXPECT_EQ(run["attempts"], 2);
  EXPECT_FALSE(run.contains("checkpoint"));  // done: nothing resumes it any more
  EXPECT_FALSE(fs::exists(s.results() / ".checkpoints" / (key + ".h5")));
  const std::string q =
      "SELECT count(*) FROM run_events WHERE run_key = '" + key + "' AND event = ";
  EXPECT_EQ(sql_int(s.db(), q + "'completed'"), 1);
  EXPECT_GE(sql_int(s.db(), q + "'checkpoint'"), 6);

  // the same run uninterrupted, here: the same summary to the last digit (wall time aside)
  regimemap::engine::RunParams p = regimemap::schema::params_from_json(run["params"]);
  const regimemap::engine::RunResult whole = regimemap::engine::run_point(p);
  json want = regimemap::io::summary_to_json(whole.summary, key);
  json got = run["summary"];
  for (json* j : {&want, &got}) {
    j->erase("wall_seconds");
    j->erase("particle_steps_per_second");
  }
  EXPECT_EQ(got.dump(), want.dump());
  // and the run file's time series is the uninterrupted one's, row for row
  const auto file = regimemap::io::read_run_file(
      (s.results() / sql_text(s.db(), "SELECT h5_path FROM runs WHERE key = '" + key + "'"))
          .string());
  ASSERT_EQ(file.series.at("stress_xy").size(), whole.series.find("stress_xy")->size());
  EXPECT_EQ(file.series.at("stress_xy"), *whole.series.find("stress_xy"));
  EXPECT_EQ(s.stop(), 0);
}

TEST(Service, CheckpointsOfCancelledRunsAreRemoved) {
  Killer killer;
  Server s("ckptcancel");
  s.start({"--workers", "0", "--lease-seconds", "2"});
  HttpClient c = s.client();
  json map = tiny_map({0.55}, 2);
  map["max_strain"] = 12;
  map["target_se"] = 1e-4;
  ASSERT_EQ(c.post("/api/v1/maps", map).status, 202);
  const fs::path log = s.dir() / "worker.log";
  killer.pids.push_back(start_worker(s, log, {"--id", "A", "--checkpoint-every", "0.01"},
                                     {"REGIMEMAP_TEST_PROGRESS_DELAY_MS=300"}));
  const fs::path dir = s.results() / ".checkpoints";
  auto files = [&] {
    std::error_code ec;
    long n = 0;
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) ++n;
    return n;
  };
  ASSERT_TRUE(eventually([&] { return files() == 1; }, 60)) << read_text(log);
  ASSERT_EQ(c.request("DELETE", "/api/v1/maps/1").status, 200);
  EXPECT_TRUE(eventually([&] { return files() == 0; }, 10))
      << "a cancelled run kept its checkpoint";
  EXPECT_EQ(s.stop(), 0);
}

TEST(Service, RheologySweepQueuesLikeAMapSharesTheCliRunsAndFitsFromThem) {
  Server s("rheology");
  s.start({"--workers", "2"});
  HttpClient c = s.client();
  const json req = {{"tstar", 1e-3},
                    {"inertial", {{"min", 0.05}, {"max", 0.3}, {"count", 4}}},
                    {"mu", 0.5},
                    {"eps", 0.7},
                    {"particles", 100},
                    {"max_strain", 4},
                    {"growth_strain", 0.5},
                    {"min_blocks", 4},
                    {"replicas", 2}};
  // bad requests name their field and queue nothing
  struct Bad {
    std::function<void(json&)> edit;
    const char* field;
  };
  const std::vector<Bad> bad = {{[](json& j) { j.erase("tstar"); }, "tstar"},
                                {[](json& j) { j["tstar"] = 0.5; }, "tstar"},
                                {[](json& j) {
                                   j["kstar"] = {{"min", 1e4}, {"max", 1e5}, {"count", 2}};
                                 },
                                 "inertial"},
                                {[](json& j) { j["inertial"]["count"] = 0; }, "inertial.count"},
                                {[](json& j) { j["inertial"]["max"] = 50; }, "inertial.max"},
                                {[](json& j) { j["inertial"]["step"] = 2; }, "inertial.step"},
                                {[](json& j) { j["mode"] = "volume"; }, "mode"},
                                {[](json& j) { j["damping"] = "foo"; }, "damping"},
                                {[](json& j) { j["replicas"] = 9; }, "replicas"},
                                {[](json& j) { j["particles"] = 10; }, "particles"}};
  for (const Bad& b : bad) {
    json j = req;
    b.edit(j);
    const HttpResponse r = c.post("/api/v1/rheology", j);
    EXPECT_EQ(r.status, 400) << j.dump() << " -> " << r.body;
    EXPECT_EQ(r.json().value("field", ""), b.field) << r.body;
  }
  EXPECT_EQ(get_json(c, "/api/v1/maps")["total"], 0);

  const HttpResponse posted = c.post("/api/v1/rheology", req);
  ASSERT_EQ(posted.status, 202) << posted.body;
  const json p = posted.json();
  EXPECT_EQ(p["levels"], 4);
  EXPECT_EQ(p["runs"], 8);
  const std::string url = p["rheology"];
  // while it runs, the view says how much is missing
  const json early = get_json(c, url);
  EXPECT_EQ(early["kind"], "rheology");
  ASSERT_EQ(early["rows"].size(), 1u);

  const json m = wait_status(c, p["map"].get<std::string>(), {"done", "failed"}, 180);
  ASSERT_EQ(m["status"], "done") << m.dump();
  const json view = get_json(c, url);
  EXPECT_EQ(view, get_json(c, p["map"].get<std::string>() + "/rheology"));
  const json& rep = view["report"];
  ASSERT_EQ(rep["levels"].size(), 4u);
  double last_i = 0;
  for (const json& l : rep["levels"]) {
    EXPECT_EQ(l["runs"].get<int>() + l["failed"].get<int>(), 2) << l.dump();
    EXPECT_EQ(l["pending"], 0);
    if (l["runs"] == 0) continue;
    EXPECT_GT(l["inertial_number"].get<double>(), last_i);  // by increasing I
    last_i = l["inertial_number"];
    EXPECT_GT(l["mu"].get<double>(), 0.1);
    EXPECT_LT(l["mu"].get<double>(), 0.9);
    EXPECT_GT(l["nu"].get<double>(), 0.4);
    EXPECT_LT(l["nu"].get<double>(), 0.66);
  }
  for (const char* f : {"mu", "mu_p", "mu_linear", "mu_p_linear", "phi", "phi_linear"})
    EXPECT_TRUE(rep["fits"].contains(f)) << f;
  EXPECT_FALSE(rep["published"].empty());

  // the CLI plans the same runs: with the server's engine they are the server's run keys
  const fs::path out = s.dir() / "cli";
  const std::string cmd = std::string(REGIMEMAP_EXE) +
                          " rheology --tstar 1e-3 --inertial 0.05:0.3:4 --mu 0.5 --eps 0.7 "
                          "--particles 100 --max-strain 4 --growth-strain 0.5 --min-blocks 4 "
                          "--replicas 2 --quiet --json --cache " +
                          (s.dir() / "cache").string() + " > " + out.string();
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  std::ifstream in(out);
  const json cli = json::parse(in);
  ASSERT_EQ(cli["runs"].size(), 8u);
  for (const json& key : cli["runs"]) {
    const HttpResponse r = c.get("/api/v1/runs/" + key.get<std::string>());
    EXPECT_EQ(r.status, 200) << key;
  }
  for (std::size_t i = 0; i < 4; ++i)
    EXPECT_EQ(cli["levels"][i]["kstar"], rep["levels"][i]["kstar"]) << i;

  // a volume map has no rheology
  ASSERT_EQ(c.post("/api/v1/maps", tiny_map({0.5}, 2)).status, 202);
  const HttpResponse v = c.get("/api/v1/maps/2/rheology");
  EXPECT_EQ(v.status, 422) << v.body;
  EXPECT_EQ(c.get("/api/v1/rheology/99").status, 404);
}
