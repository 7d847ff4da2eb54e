// Issue 35: the second audit's attacks, each as a service test that failed before its fix.
#include <mutex>

#include "service_fixture.hpp"

namespace {

// Sends raw bytes on a fresh connection and returns what the server answers until it closes.
std::string raw_exchange(int port, const std::string& bytes) {
  const int fd = tcp_connect(port);
  if (fd < 0) return "";
  std::size_t sent = 0;
  while (sent < bytes.size()) {
    const ssize_t n = send(fd, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) break;
    sent += static_cast<std::size_t>(n);
  }
  std::string got = read_until_closed(fd);
  close(fd);
  return got;
}

}  // namespace

// Item 1: a chunked trailer field over 64 KiB made Beast throw length_error on a network
// thread (SIGABRT). Now a trailer longer than the header limit's buffer is 431 and the server
// serves on; a small trailer is still read.
TEST(Hardening, OversizedChunkedTrailerEndsOnlyItsConnection) {
  Server s("trailer");
  s.start({"--workers", "0", "--threads", "1"});
  for (const std::size_t n : {std::size_t(65600), std::size_t(70000), std::size_t(1) << 20}) {
    const std::string req =
        "GET /api/v1/health HTTP/1.1\r\nHost: 127.0.0.1\r\nTransfer-Encoding: chunked\r\n\r\n"
        "0\r\nX-T: " +
        std::string(n, 't') + "\r\n\r\n";
    const std::string got = raw_exchange(s.port(), req);
    EXPECT_EQ(got.rfind("HTTP/1.1 431", 0), 0u) << n << ": " << got.substr(0, 200);
    ASSERT_TRUE(s.running()) << "the server died on a trailer of " << n << " bytes";
  }
  // a trailer within the limit is read, and the connection serves the next request
  const std::string ok =
      "GET /api/v1/health HTTP/1.1\r\nHost: 127.0.0.1\r\nTransfer-Encoding: chunked\r\n\r\n"
      "0\r\nX-T: small\r\n\r\n"
      "GET /api/v1/health HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
  const std::string got = raw_exchange(s.port(), ok);
  EXPECT_EQ(got.rfind("HTTP/1.1 200", 0), 0u) << got.substr(0, 200);
  EXPECT_NE(got.find("HTTP/1.1 200", 10), std::string::npos) << got;
  HttpClient c = s.client();
  EXPECT_EQ(c.get("/api/v1/health").status, 200);
  EXPECT_TRUE(s.running());
}

// Item 2: four identical completions of one lease at once (a worker retrying after its
// client's timeout) raced on the staged file: 500s, and once the loser's failed check removed
// the accepted run's folder. Now the first wins, the repeats get its answer, the file stays.
TEST(Hardening, DuplicateCompletionsAtOnceAnswerAsTheFirstAndKeepTheFile) {
  Server s("dupcomplete");
  s.start({"--workers", "0", "--retry-backoff", "0"});
  HttpClient c = s.client();
  constexpr int kTrials = 6;
  json runs = json::array();
  for (int k = 0; k < kTrials; ++k) {
    json one = tiny_point(0.5);
    one.erase("replicas");
    one["seed"] = 100 + k;
    runs.push_back(one);
  }
  ASSERT_EQ(c.post("/api/v1/runs", json{{"runs", runs}}).status, 202);
  int bad_answers = 0, winners = 0, files_lost = 0;
  for (int trial = 0; trial < kTrials; ++trial) {
    const json l = c.post("/api/v1/worker/lease", {{"worker", "A"}}).json();
    ASSERT_TRUE(l.contains("key")) << l.dump();
    const std::string key = l["key"], token = l["token"];
    const RealResult result = real_result(l, s.dir());
    ASSERT_EQ(c.request("PUT", "/api/v1/worker/runs/" + key + "/h5", result.h5,
                        "application/x-hdf5", {{"X-Lease-Token", token}})
                  .status,
              200);
    const json body = {{"key", key}, {"token", token}, {"summary", result.summary}};
    std::vector<HttpResponse> answers(4);
    std::vector<std::thread> senders;
    std::atomic<int> ready{0};
    for (int k = 0; k < 4; ++k)
      senders.emplace_back([&, k] {
        HttpClient mine = s.client();
        ++ready;
        while (ready.load() < 4) std::this_thread::yield();
        answers[k] = mine.post("/api/v1/worker/complete", body);
      });
    for (auto& t : senders) t.join();
    for (const HttpResponse& r : answers) {
      if (r.status != 200) ++bad_answers;
      if (r.status == 200 && !r.json().value("duplicate", true)) ++winners;
      EXPECT_EQ(r.status, 200) << r.body;
    }
    EXPECT_EQ(get_json(c, "/api/v1/runs/" + key)["status"], "done");
    const HttpResponse file = c.get("/api/v1/runs/" + key + "/h5");
    if (file.status != 200 || file.body != result.h5) ++files_lost;
    // a later repeat, after all of them, is the same answer again
    const HttpResponse again = c.post("/api/v1/worker/complete", body);
    EXPECT_EQ(again.status, 200) << again.body;
    EXPECT_TRUE(again.json().value("duplicate", false)) << again.body;
  }
  EXPECT_EQ(bad_answers, 0);
  EXPECT_EQ(winners, kTrials) << "each lease's completion is accepted exactly once";
  EXPECT_EQ(files_lost, 0) << "a done run's file was removed";
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs WHERE status = 'done'"), kTrials);
  EXPECT_EQ(s.stop(), 0);
}

// Item 3: k* had no upper bound (from 4e39 the sample interval overflowed: a run that never
// ends), and a legal request could need years. Every 202 now carries the estimated cost; a run
// over --max-run-cpu-hours is 422 naming cost, with the estimate, the limit and the way out;
// k* has an upper bound that names the field and its range; the CLI refuses with exit 2.
TEST(Hardening, RunCostIsEstimatedAndRunsOverTheLimitAreRefused) {
  Server s("cost");
  s.start({"--workers", "0", "--max-run-cpu-hours", "24"});
  HttpClient c = s.client();
  // the estimate alone (what the page shows before a request is sent): nothing queued
  HttpResponse r = c.post("/api/v1/points?estimate=1", tiny_point(0.5));
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(r.json()["cost"].value("runs", 0), 3) << r.body;
  r = c.post("/api/v1/maps?estimate=1", tiny_map());
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_GT(r.json()["cost"].value("cpu_hours", 0.0), 0) << r.body;
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs"), 0);
  // a point's 202: the sum of its runs
  r = c.post("/api/v1/points", tiny_point(0.5));
  ASSERT_EQ(r.status, 202) << r.body;
  const json cost = r.json()["cost"];
  EXPECT_EQ(cost.value("runs", 0), 3) << cost.dump();
  EXPECT_GT(cost.value("particle_steps", 0.0), 0) << cost.dump();
  EXPECT_GT(cost.value("cpu_hours", 0.0), 0) << cost.dump();
  EXPECT_LT(cost.value("cpu_hours", 1.0), 0.1) << cost.dump();
  EXPECT_EQ(cost.value("limit_run_cpu_hours", 0.0), 24) << cost.dump();
  // a map's and a client's runs' answers too
  r = c.post("/api/v1/maps", tiny_map());
  ASSERT_EQ(r.status, 202) << r.body;
  EXPECT_GT(r.json()["cost"].value("cpu_hours", 0.0), 0) << r.body;
  json one = tiny_point(0.55);
  one.erase("replicas");
  r = c.post("/api/v1/runs", json{{"runs", {one}}});
  ASSERT_EQ(r.status, 202) << r.body;
  EXPECT_EQ(r.json()["cost"].value("runs", 0), 1) << r.body;
  const long long runs_before = sql_int(s.db(), "SELECT count(*) FROM runs");
  // the ring-shear tester's glass beads: about 1e9 steps per unit strain
  const json beads = {{"mode", "stress"}, {"tstar", 1e-7},  {"kstar", 1e18}, {"mu", 0.5},
                      {"eps", 0.7},       {"law", "hertz"}, {"replicas", 1}};
  r = c.post("/api/v1/points", beads);
  EXPECT_EQ(r.status, 422) << r.body;
  EXPECT_EQ(r.json().value("field", ""), "cost") << r.body;
  const std::string detail = r.json().value("detail", "");
  EXPECT_NE(detail.find("CPU-hours"), std::string::npos) << detail;
  EXPECT_NE(detail.find("24"), std::string::npos) << detail;
  EXPECT_NE(detail.find("rate-independent"), std::string::npos) << detail;
  json beads_runs = beads;
  beads_runs.erase("replicas");
  r = c.post("/api/v1/runs", json{{"runs", {beads_runs}}});
  EXPECT_EQ(r.status, 422) << r.body;
  EXPECT_EQ(r.json().value("field", ""), "cost") << r.body;
  // k* beyond its bound: 400 naming kstar and its range, on every route
  json huge = tiny_point(0.5);
  huge["kstar"] = 4e39;
  r = c.post("/api/v1/points", huge);
  EXPECT_EQ(r.status, 400) << r.body;
  EXPECT_EQ(r.json().value("field", ""), "kstar") << r.body;
  EXPECT_NE(r.json().value("detail", "").find("1e+20"), std::string::npos) << r.body;
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs"), runs_before)
      << "a refused run was queued";
  // the CLI: exit 2, one line naming cost; nothing on stdout
  const fs::path err = s.dir() / "cli.err", out = s.dir() / "cli.out";
  const std::string cmd = "timeout 60 " + std::string(REGIMEMAP_EXE) +
                          " point --mode stress --tstar 1e-7 --kstar 1e18 --law hertz --mu 0.5 "
                          "--eps 0.7 >" +
                          out.string() + " 2>" + err.string();
  const int rc = std::system(cmd.c_str());
  EXPECT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 2) << rc << read_text(err);
  EXPECT_NE(read_text(err).find("cost"), std::string::npos) << read_text(err);
  EXPECT_NE(read_text(err).find("--max-cpu-hours"), std::string::npos) << read_text(err);
  EXPECT_TRUE(read_text(out).empty());
  EXPECT_EQ(s.stop(), 0);
}

// Item 6: a completion compared 7 summary fields with the uploaded file's; contact_time_ratio
// (which the classifier reads) and the rest could be forged with a genuine file, and were
// stored. Now every field must match, and the summary stored is the file's.
TEST(Hardening, ForgedSummaryFieldsWithAGenuineFileAreRefused) {
  Server s("forgedfields");
  s.start({"--workers", "0", "--retry-backoff", "0"});
  HttpClient c = s.client();
  json one = tiny_point(0.5);
  one.erase("replicas");
  ASSERT_EQ(c.post("/api/v1/runs", json{{"runs", {one}}}).status, 202);
  json l = c.post("/api/v1/worker/lease", {{"worker", "A"}}).json();
  ASSERT_TRUE(l.contains("key")) << l.dump();
  const std::string key = l["key"];
  const RealResult result = real_result(l, s.dir());
  int stored_forged = 0, tried = 0;
  // fields the classifier and the page read, each forged alone
  for (const char* f : {"contact_time_ratio", "nu", "coordination", "inertial_number",
                        "stress_ratio", "granular_temperature"}) {
    ASSERT_TRUE(result.summary.contains(f)) << f;
    if (tried > 0) l = c.post("/api/v1/worker/lease", {{"worker", "A"}}).json();
    ASSERT_EQ(l.value("key", ""), key) << l.dump();
    const std::string token = l["token"];
    ++tried;
    json forged = result.summary;
    forged[f] = forged[f].get<double>() * 3 + 1;
    ASSERT_EQ(c.request("PUT", "/api/v1/worker/runs/" + key + "/h5", result.h5,
                        "application/x-hdf5", {{"X-Lease-Token", token}})
                  .status,
              200);
    const HttpResponse r =
        c.post("/api/v1/worker/complete", {{"key", key}, {"token", token}, {"summary", forged}});
    if (r.status == 200) {
      ++stored_forged;
      break;  // the run is done with the forgery: nothing more to try
    }
    EXPECT_EQ(r.status, 422) << f << ": " << r.body;
    EXPECT_EQ(r.json().value("error", ""), "invalid_result") << r.body;
    EXPECT_NE(r.json().value("detail", "").find(f), std::string::npos) << r.body;
    // give the attempt back, so the run's three attempts last for every field
    sqlite3* d = nullptr;
    ASSERT_EQ(sqlite3_open(s.db().c_str(), &d), SQLITE_OK);
    sqlite3_busy_timeout(d, 5000);
    sqlite3_exec(d, "UPDATE runs SET attempts = 0, not_before = 0", nullptr, nullptr, nullptr);
    sqlite3_close(d);
  }
  EXPECT_EQ(stored_forged, 0) << "a forged summary was stored";
  // the honest completion is stored as the file has it
  if (stored_forged == 0) {
    l = c.post("/api/v1/worker/lease", {{"worker", "A"}}).json();
    const std::string token = l["token"];
    ASSERT_EQ(c.request("PUT", "/api/v1/worker/runs/" + key + "/h5", result.h5,
                        "application/x-hdf5", {{"X-Lease-Token", token}})
                  .status,
              200);
    const HttpResponse r = c.post("/api/v1/worker/complete",
                                  {{"key", key}, {"token", token}, {"summary", result.summary}});
    EXPECT_EQ(r.status, 200) << r.body;
    const json run = get_json(c, "/api/v1/runs/" + key);
    EXPECT_EQ(run["summary"]["contact_time_ratio"], result.summary["contact_time_ratio"]);
  }
  EXPECT_EQ(s.stop(), 0);
}

// Item 8: staged uploads left by a killed worker (or server) were removed only at a restart,
// and only when a day old. Now they go when their lease ends; a held lease's stay.
TEST(Hardening, StagedUploadsGoWhenTheirLeaseEnds) {
  Server s("staging");
  s.start({"--workers", "0", "--lease-seconds", "2", "--retry-backoff", "600"});
  HttpClient c = s.client();
  json runs = json::array();
  for (int k = 0; k < 2; ++k) {
    json one = tiny_point(0.5);
    one.erase("replicas");
    one["seed"] = 7 + k;
    runs.push_back(one);
  }
  ASSERT_EQ(c.post("/api/v1/runs", json{{"runs", runs}}).status, 202);
  const json dead = c.post("/api/v1/worker/lease", {{"worker", "killed"}}).json();
  const json alive = c.post("/api/v1/worker/lease", {{"worker", "honest"}}).json();
  ASSERT_TRUE(dead.contains("key") && alive.contains("key")) << dead.dump() << alive.dump();
  const std::string hdf5_magic("\x89HDF\r\n\x1a\nrest", 12);
  for (const json* l : {&dead, &alive})
    ASSERT_EQ(c.request("PUT", "/api/v1/worker/runs/" + (*l)["key"].get<std::string>() + "/h5",
                        hdf5_magic, "application/x-hdf5", {{"X-Lease-Token", (*l)["token"]}})
                  .status,
              200);
  const fs::path staging = s.results() / ".staging";
  // what a kill mid-upload leaves: a part file of the dead lease
  const std::string dead_name =
      dead["key"].get<std::string>() + "-" + dead["token"].get<std::string>();
  std::ofstream(staging / (dead_name + ".h5.99.part")) << "partial";
  auto staged = [&](const json& l) {
    int n = 0;
    const std::string prefix = l["key"].get<std::string>() + "-" + l["token"].get<std::string>();
    for (const auto& e : fs::directory_iterator(staging))
      if (e.path().filename().string().rfind(prefix, 0) == 0) ++n;
    return n;
  };
  EXPECT_EQ(staged(dead), 2);
  EXPECT_EQ(staged(alive), 1);
  // the honest worker heartbeats; the killed one's lease expires after 2 s
  const auto end = std::chrono::steady_clock::now() + 6s;
  bool dead_gone = false;
  while (std::chrono::steady_clock::now() < end && !dead_gone) {
    EXPECT_EQ(c.post("/api/v1/worker/heartbeat", {{"key", alive["key"]}, {"token", alive["token"]}})
                  .status,
              200);
    dead_gone = staged(dead) == 0;
    std::this_thread::sleep_for(300ms);
  }
  EXPECT_TRUE(dead_gone) << "the expired lease's staged files are still there";
  EXPECT_EQ(staged(alive), 1) << "a held lease's upload was removed";
  // a lease given back: its upload goes too
  ASSERT_EQ(
      c.post("/api/v1/worker/release", {{"key", alive["key"]}, {"token", alive["token"]}}).status,
      200);
  EXPECT_TRUE(eventually([&] { return staged(alive) == 0; }, 3));
  EXPECT_EQ(s.stop(), 0);
}

// Item 9, the smaller ones: -0.0 and 0 are one run; no control characters in worker ids; no raw
// nlohmann text in a 400; a 3 MB CSV costs no more than a few times its size; the OpenAPI entry
// of /api/v1/maps/{id}/rheology has its get.
TEST(Hardening, NegativeZeroControlCharactersJsonTextCsvMemoryAndOpenApi) {
  Server s("smaller");
  s.start({"--workers", "0"});
  HttpClient c = s.client();
  // -0.0 and 0: one key
  json zero = tiny_point(0.5);
  zero.erase("replicas");
  zero["mu"] = 0.0;
  json negative = zero;
  negative["mu"] = -0.0;
  ASSERT_TRUE(std::signbit(negative["mu"].get<double>()));
  const HttpResponse a = c.post("/api/v1/runs", json{{"runs", {zero}}});
  const HttpResponse b = c.post("/api/v1/runs", json{{"runs", {negative}}});
  ASSERT_EQ(a.status, 202) << a.body;
  ASSERT_EQ(b.status, 202) << b.body;
  EXPECT_EQ(a.json()["runs"][0]["key"], b.json()["runs"][0]["key"]);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs"), 1);
  // worker ids: no control characters (log injection)
  for (const std::string& id : {std::string("w\x1b[2Jx"), std::string("w\nFAKE log line"),
                                std::string("w\x7f"), std::string("w\0x", 3)}) {
    const HttpResponse r = c.post("/api/v1/worker/lease", {{"worker", id}});
    EXPECT_EQ(r.status, 400) << r.body;
    EXPECT_EQ(r.json().value("field", ""), "worker") << r.body;
  }
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs WHERE status = 'running'"), 0);
  // a value of the wrong type: a 400 in the API's words, not nlohmann's
  const std::string key(64, 'a'), token(32, 'b');
  for (const json& body :
       {json{{"key", key}, {"token", token}, {"summary", {{"key", 5}}}},
        json{{"key", key}, {"token", token}, {"summary", {{"key", key}, {"status", 3}}}}}) {
    const HttpResponse r = c.post("/api/v1/worker/complete", body);
    EXPECT_EQ(r.status, 400) << r.body;
    EXPECT_EQ(r.body.find("json.exception"), std::string::npos) << r.body;
  }
  // a 3 MB data set of 1.5 million covariate cells
  std::string csv =
      "material.diameter_m,0.001\nmaterial.density_kg_m3,1000\nmaterial.exponent,1\n"
      "material.k_n,1\nmaterial.mu,0.5\nmaterial.eps,0.7\n"
      "mode,nu,shear_rate_s,tau_yy_pa,tau_yy_u_pa,tau_xy_pa,tau_xy_u_pa";
  constexpr int kCovariates = 1000;
  for (int k = 0; k < kCovariates; ++k) csv += ",covariate_" + std::to_string(100000 + k);
  csv += "\n";
  std::string row = "volume,0.59,10,0.2,0.01,0.07,0.004";
  for (int k = 0; k < kCovariates; ++k) row += ",1";
  row += "\n";
  while (csv.size() < 3000000) csv += row;
  const long hwm0 = proc_status_kb(s.pid(), "VmHWM");
  HttpClient slow = s.client();
  slow.set_timeout(60s);
  const HttpResponse r = slow.post("/api/v1/calibrations", {{"data_csv", csv}});
  EXPECT_EQ(r.status, 400) << r.body.substr(0, 300);
  const long grew_mb = (proc_status_kb(s.pid(), "VmHWM") - hwm0) / 1024;
  std::fprintf(stderr, "3 MB CSV: peak RSS grew by %ld MB\n", grew_mb);
  EXPECT_LT(grew_mb, 40) << "a 3 MB data set";
  // the OpenAPI document: every path item's operations are under their methods
  const json doc = get_json(c, "/api/v1/openapi.json");
  const std::set<std::string> item_keys = {"get",         "put",     "post",      "delete",
                                           "patch",       "head",    "options",   "summary",
                                           "description", "servers", "parameters"};
  for (auto it = doc["paths"].begin(); it != doc["paths"].end(); ++it) {
    bool has_method = false;
    for (auto k = it.value().begin(); k != it.value().end(); ++k) {
      EXPECT_TRUE(item_keys.count(k.key())) << it.key() << " has " << k.key();
      has_method = has_method || (k.key() != "summary" && k.key() != "description" &&
                                  k.key() != "servers" && k.key() != "parameters");
    }
    EXPECT_TRUE(has_method) << it.key();
  }
  EXPECT_TRUE(doc["paths"]["/api/v1/maps/{id}/rheology"].contains("get"));
  EXPECT_EQ(s.stop(), 0);
}

// Item 7: in the default no-token mode a page of any site could queue work with a text/plain
// POST (CSRF) or drive the API through DNS rebinding. Now JSON bodies need application/json,
// writes from another origin are 403, and a Host that is not an address, localhost or an
// --allowed-host name is 403.
TEST(Hardening, CrossOriginWritesOtherContentTypesAndRebindingHostsAreRefused) {
  Server s("csrf");
  s.start({"--workers", "0", "--allowed-host", "lab.example"});
  const std::string port = std::to_string(s.port());
  const std::string body = tiny_point(0.5).dump();
  auto raw = [&](const std::string& method, const std::string& path, const std::string& host,
                 const std::string& headers, const std::string& payload) {
    const std::string req =
        method + " " + path + " HTTP/1.1\r\nHost: " + host + "\r\nConnection: close\r\n" + headers +
        "Content-Length: " + std::to_string(payload.size()) + "\r\n\r\n" + payload;
    const std::string got = raw_exchange(s.port(), req);
    return got.size() > 12 ? std::stoi(got.substr(9, 3)) : 0;
  };
  const std::string self = "127.0.0.1:" + port;
  // what a page elsewhere can send without a preflight
  EXPECT_EQ(raw("POST", "/api/v1/points", self, "Content-Type: text/plain\r\n", body), 415);
  EXPECT_EQ(raw("POST", "/api/v1/points", self,
                "Content-Type: application/x-www-form-urlencoded\r\n", body),
            415);
  EXPECT_EQ(raw("POST", "/api/v1/points", self, "", body), 415);
  EXPECT_EQ(raw("POST", "/api/v1/points", self,
                "Content-Type: application/json\r\nOrigin: http://evil.example\r\n", body),
            403);
  EXPECT_EQ(raw("POST", "/api/v1/points", self,
                "Content-Type: application/json\r\nOrigin: null\r\n", body),
            403);
  EXPECT_EQ(raw("POST", "/api/v1/points", self,
                "Content-Type: application/json\r\nSec-Fetch-Site: cross-site\r\n", body),
            403);
  // DNS rebinding: evil.example now resolves to 127.0.0.1, the page is same-origin with itself
  EXPECT_EQ(
      raw("POST", "/api/v1/points", "evil.example:" + port,
          "Content-Type: application/json\r\nOrigin: http://evil.example:" + port + "\r\n", body),
      403);
  EXPECT_EQ(raw("GET", "/api/v1/maps", "evil.example:" + port, "", ""), 403);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs"), 0) << "a refused write queued runs";
  // the server's own page, its addresses, localhost and an allowed name are served
  EXPECT_EQ(raw("GET", "/api/v1/health", "localhost:" + port, "", ""), 200);
  EXPECT_EQ(raw("GET", "/api/v1/health", "lab.example:" + port, "", ""), 200);
  EXPECT_EQ(raw("GET", "/api/v1/health", "[::1]:" + port, "", ""), 200);
  EXPECT_EQ(raw("POST", "/api/v1/points", self,
                "Content-Type: application/json; charset=utf-8\r\nOrigin: http://" + self +
                    "\r\nSec-Fetch-Site: same-origin\r\n",
                body),
            202);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs"), 3);
  EXPECT_EQ(s.stop(), 0);
}

// Item 4: a 50 x 50 map at 8 replicas (20,000 runs) held the database writer for 3.9 s; four at
// once took 18 s, health timed out, and with --lease-seconds 3 an honest worker heartbeating
// every second lost its lease. Now a map is accepted in bounded transactions.
TEST(Hardening, LongBigMapsAcceptedAtOnceDelayNeitherHealthNorHeartbeats) {
  Server s("bigmaps");
  s.start({"--workers", "0", "--lease-seconds", "3"});
  HttpClient c = s.client();
  json one = tiny_point(0.5);
  one.erase("replicas");
  ASSERT_EQ(c.post("/api/v1/runs", json{{"runs", {one}}}).status, 202);
  const json l = c.post("/api/v1/worker/lease", {{"worker", "honest"}}).json();
  ASSERT_TRUE(l.contains("key")) << l.dump();
  std::atomic<bool> stop{false};
  std::atomic<int> lost{0}, beats{0};
  std::atomic<long> beat_us_max{0};
  std::thread worker([&] {  // the honest worker: a heartbeat every second
    HttpClient wc = s.client();
    wc.set_timeout(30s);
    while (!stop) {
      const auto t0 = std::chrono::steady_clock::now();
      HttpResponse r;
      try {
        r = wc.post("/api/v1/worker/heartbeat", {{"key", l["key"]}, {"token", l["token"]}});
      } catch (const std::exception&) {
        r.status = 0;
      }
      const long us = static_cast<long>(
          std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
      if (us > beat_us_max) beat_us_max = us;
      if (r.status == 200)
        ++beats;
      else
        ++lost;
      std::this_thread::sleep_until(t0 + 1s);
    }
  });
  std::vector<double> health_ms;
  std::mutex health_mu;
  std::thread pinger([&] {
    HttpClient hc = s.client();
    hc.set_timeout(30s);
    while (!stop) {
      const auto t0 = std::chrono::steady_clock::now();
      int st = 0;
      try {
        st = hc.get("/api/v1/health").status;
      } catch (const std::exception&) {
      }
      const double ms =
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      {
        std::lock_guard<std::mutex> g(health_mu);
        health_ms.push_back(st == 200 ? ms : 1e9);
      }
      std::this_thread::sleep_for(20ms);
    }
  });
  std::this_thread::sleep_for(500ms);
  std::vector<double> idle_ms;
  {
    std::lock_guard<std::mutex> g(health_mu);
    idle_ms = health_ms;  // before the maps: what this machine's load alone costs
    health_ms.clear();
  }
  std::sort(idle_ms.begin(), idle_ms.end());
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<std::thread> posters;
  std::atomic<int> accepted{0};
  for (int m = 0; m < 4; ++m)
    posters.emplace_back([&, m] {
      json nu = json::array();
      for (int i = 0; i < 50; ++i) nu.push_back(0.30 + 0.006 * i);
      const json req = {{"nu", nu},
                        {"kstar", {{"min", 1e3}, {"max", 1e6}, {"count", 50}}},
                        {"mu", 0.1 + 0.05 * m},
                        {"eps", 0.7},
                        {"particles", 100},
                        {"max_strain", 2},
                        {"replicas", 8}};
      HttpClient pc = s.client();
      pc.set_timeout(300s);
      const HttpResponse r = pc.post("/api/v1/maps", req);
      EXPECT_EQ(r.status, 202) << r.body.substr(0, 300);
      if (r.status == 202) ++accepted;
    });
  for (auto& t : posters) t.join();
  const double accept_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::size_t during = 0;
  {
    std::lock_guard<std::mutex> g(health_mu);
    during = health_ms.size();
  }
  std::this_thread::sleep_for(1500ms);  // a heartbeat after the last map
  stop = true;
  worker.join();
  pinger.join();
  std::vector<double> after(health_ms.begin() + static_cast<long>(during), health_ms.end());
  std::sort(after.begin(), after.end());
  health_ms.resize(during);
  std::sort(health_ms.begin(), health_ms.end());
  ASSERT_FALSE(health_ms.empty());
  std::printf("health after the maps, 80,000 runs queued: median %.1f ms\n",
              after.empty() ? 0.0 : after[after.size() / 2]);
  const double p95 = health_ms[health_ms.size() * 95 / 100], worst = health_ms.back();
  std::printf(
      "4 maps of 20,000 runs accepted in %.1f s; health: %zu requests, median %.1f ms, 95th "
      "percentile %.1f ms, max %.1f ms (before the maps: median %.1f ms, max %.1f ms); "
      "heartbeats %d ok (slowest %.0f ms), %d lost; server peak RSS %ld MB\n",
      accept_s, health_ms.size(), health_ms[health_ms.size() / 2], p95, worst,
      idle_ms.empty() ? 0.0 : idle_ms[idle_ms.size() / 2], idle_ms.empty() ? 0.0 : idle_ms.back(),
      beats.load(), beat_us_max.load() / 1000.0, lost.load(),
      proc_status_kb(s.pid(), "VmHWM") / 1024);
  EXPECT_EQ(accepted.load(), 4);
  EXPECT_EQ(lost.load(), 0) << "an honest worker lost its lease";
  EXPECT_LE(p95, 50.0);
  EXPECT_LT(worst, 1000.0);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs WHERE status = 'queued'"), 80000);
  EXPECT_EQ(s.stop(), 0);
}

// Item 5: one 30 s timer covered a whole request, bodies included: a valid 3 MB checkpoint at
// 64 KB/s was cut at 30.1 s, a 63 MB download to a slow reader at 18.7 MB. Now the timer covers
// a gap between two pieces, and a transfer is cut only when its average rate falls below
// 8 KiB/s once the timeout has passed. Here at --read-timeout 2: an 8 s upload at 40 KB/s and
// an 8 MiB download to a reader taking about 6 s go through; a trickle of a byte every 0.5 s
// (inside every gap) is cut soon after the 2 s.
TEST(Hardening, SlowTransfersGoOnWhileTheyMoveAndATrickleIsCut) {
  Server s("pace");
  s.start({"--workers", "0", "--read-timeout", "2"});
  HttpClient c = s.client();
  ASSERT_EQ(c.post("/api/v1/points", tiny_point(0.5)).status, 202);
  const json l = c.post("/api/v1/worker/lease",
                        {{"worker", "W"}, {"engine_version", regimemap::engine::engine_version()}})
                     .json();
  const std::string key = l["key"], token = l["token"];
  auto put_header = [&](std::size_t length) {
    return "PUT /api/v1/worker/runs/" + key +
           "/h5 HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/x-hdf5\r\n"
           "X-Lease-Token: " +
           token + "\r\nContent-Length: " + std::to_string(length) +
           "\r\nConnection: close\r\n\r\n";
  };
  auto send_all = [](int fd, const char* p, std::size_t n) {
    while (n > 0) {
      const ssize_t k = send(fd, p, n, MSG_NOSIGNAL);
      if (k <= 0) return false;
      p += k, n -= static_cast<std::size_t>(k);
    }
    return true;
  };
  const auto t0 = std::chrono::steady_clock::now();
  auto since = [&](std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
  };
  {  // 320 KiB at 40 KiB/s
    std::string body(320u << 10, 'y');
    std::memcpy(body.data(), "\x89HDF\r\n\x1a\n", 8);
    const int fd = tcp_connect(s.port());
    ASSERT_GE(fd, 0);
    const std::string h = put_header(body.size());
    ASSERT_TRUE(send_all(fd, h.data(), h.size()));
    bool sent = true;
    for (std::size_t at = 0; at < body.size() && sent; at += 4096) {
      sent = send_all(fd, body.data() + at, std::min<std::size_t>(4096, body.size() - at));
      std::this_thread::sleep_for(100ms);
    }
    const std::string got = read_until_closed(fd);
    close(fd);
    EXPECT_TRUE(sent) << "the slow upload was cut after " << since(t0) << " s";
    EXPECT_EQ(got.rfind("HTTP/1.1 200", 0), 0u) << got.substr(0, 300);
    EXPECT_GT(since(t0), 6.0);
  }
  {  // a byte every 0.5 s: inside every gap, far below the rate
    const auto t1 = std::chrono::steady_clock::now();
    const int fd = tcp_connect(s.port());
    ASSERT_GE(fd, 0);
    const std::string h = put_header(100000);
    ASSERT_TRUE(send_all(fd, h.data(), h.size()));
    bool open = true;
    while (open && since(t1) < 15) {
      std::this_thread::sleep_for(500ms);
      open = send_all(fd, "z", 1);
      char b;
      if (open && recv(fd, &b, 1, MSG_DONTWAIT) == 0) open = false;  // closed by the server
    }
    close(fd);
    EXPECT_FALSE(open) << "a trickle held the connection for 15 s";
    EXPECT_LT(since(t1), 8.0);
  }
  {  // an 8 MiB file (twice what the kernel's socket buffers hold) read at about 1.3 MB/s
    const fs::path file = s.results().parent_path() / "web" / "big.bin";
    fs::create_directories(file.parent_path());
    std::ofstream(file, std::ios::binary) << std::string(8u << 20, 'b');
    const int fd = socket(AF_INET, SOCK_STREAM, 0);
    const int window = 64 << 10;
    setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &window, sizeof window);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<unsigned short>(s.port()));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ASSERT_EQ(connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    const std::string req = "GET /big.bin HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
    ASSERT_TRUE(send_all(fd, req.data(), req.size()));
    const auto t2 = std::chrono::steady_clock::now();
    std::string got;
    std::vector<char> b(64 << 10);
    for (;;) {
      const ssize_t n = recv(fd, b.data(), b.size(), 0);
      if (n <= 0) break;
      got.append(b.data(), static_cast<std::size_t>(n));
      std::this_thread::sleep_for(50ms);
    }
    close(fd);
    const auto body_at = got.find("\r\n\r\n");
    ASSERT_NE(body_at, std::string::npos);
    EXPECT_EQ(got.size() - body_at - 4, 8u << 20)
        << "the download ended after " << since(t2) << " s: " << got.substr(0, 200);
    EXPECT_GT(since(t2), 3.0) << "the reader was not slow enough to test the timer";
  }
  EXPECT_EQ(c.get("/api/v1/health").status, 200);
}
