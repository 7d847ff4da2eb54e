// The SQLite queue's promises (issue 5), checked against a real database file on disk with a
// controllable clock: keyed enqueue, exclusive leases with tokens, stale results refused,
// expiry, retries with back-off, poison runs, priorities, map cancellation, classification.
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <set>
#include <thread>

#include "schema/canonical.hpp"
#include "server/store/store.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace regimemap::schema;

// The migrations compiled into the server (server/embed.cmake), as (file name, SQL).
namespace regimemap::embedded {
std::vector<std::pair<std::string, std::string>> migration_files();
}

namespace {

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() /
           ("regimemap-store-" + std::to_string(getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

std::string fake_key(const std::string& s) {
  return sha256_hex(s);
}

// "w" + std::to_string(i) without GCC 12's false -Wrestrict warning (PR 105329)
std::string cat(const char* prefix, int i) {
  std::string s(prefix);
  s += std::to_string(i);
  return s;
}

RunSpec run(const std::string& name, double kstar, const std::string& role) {
  return {fake_key(name), json({{"name", name}, {"kstar", kstar}}).dump(), kstar, role};
}

// A map of one point whose only run is `name`.
MapSpec one_run_map(const std::string& name) {
  MapSpec m;
  m.request_json = "{}";
  m.mode = "volume";
  m.axis = "nu";
  m.axis_values = {0.5};
  m.kstar_values = {1};
  PointSpec mp;
  mp.runs = {run(name, 1, "center")};
  mp.key = point_key(mp.runs);
  mp.mode = "volume";
  mp.params_json = "{}";
  m.points = {mp};
  return m;
}

PointSpec point(const std::string& a, const std::string& b, const std::string& c) {
  PointSpec p;
  p.runs = {run(a, 1, "lower"), run(b, 10, "center"), run(c, 100, "upper")};
  p.key = point_key(p.runs);
  p.mode = "volume";
  p.params_json = "{}";
  p.kstar = 10;
  return p;
}

json summary_for(const std::string& key, double tau_hat) {
  return {{"key", key},
          {"status", "converged"},
          {"stress", {{"yy", 1.0}}},
          {"stress_se", {{"yy", 0.01}}},
          {"stress_elastic_scaled", {{"yy", tau_hat}}},
          {"params", {{"exponent", 1.0}}}};
}

struct Fixture : ::testing::Test {
  TempDir dir;
  double t = 1000.0;
  std::atomic<int> classified{0};

  Store::Options options() {
    Store::Options o;
    o.path = (dir.path / "q.sqlite").string();
    o.lease_seconds = 10;
    o.backoff_seconds = 5;
    o.clock = [this]() { return t; };
    o.engine_version = "test";
    o.classify = [this](const std::string&, const std::vector<ClassifyRun>& runs) {
      ++classified;
      Classification c;
      c.regime = "test_regime";
      c.confidence = 0.9;
      c.evidence = {{"runs", runs.size()}};
      return c;
    };
    return o;
  }
};

using StoreTest = Fixture;

long long count(const std::string& db, const std::string& sql) {
  sqlite3* d = nullptr;
  sqlite3_open_v2(db.c_str(), &d, SQLITE_OPEN_READONLY, nullptr);
  sqlite3_stmt* s = nullptr;
  sqlite3_prepare_v2(d, sql.c_str(), -1, &s, nullptr);
  long long n = -1;
  if (s && sqlite3_step(s) == SQLITE_ROW) n = sqlite3_column_int64(s, 0);
  sqlite3_finalize(s);
  sqlite3_close(d);
  return n;
}

}  // namespace

TEST_F(StoreTest, MigrationsRunOnceInWalMode) {
  {
    Store s(options());
    EXPECT_EQ(s.schema_version(), 4);  // 001_init, 002_slurm_tasks, 003_refined_points, 004_...
    EXPECT_EQ(s.journal_mode(), "wal");
    s.submit_point(point("a", "b", "c"), Priority::point);
  }
  Store again(options());  // reopening does not re-apply (tables exist) and keeps the data
  EXPECT_EQ(again.schema_version(), 4);
  EXPECT_EQ(again.run_counts()["queued"], 3);
}

// A database of schema version 3 kept candidates and reason inside the evidence JSON; opening it
// moves them to their columns and leaves the rest of the evidence as it was.
TEST_F(StoreTest, MigrationMovesCandidatesAndReasonOutOfTheEvidence) {
  const std::string path = (dir.path / "q.sqlite").string();
  {
    sqlite3* d = nullptr;
    ASSERT_EQ(sqlite3_open(path.c_str(), &d), SQLITE_OK);
    auto files = regimemap::embedded::migration_files();
    std::sort(files.begin(), files.end());
    for (const auto& [name, sql] : files) {
      if (name < "004") {
        ASSERT_EQ(sqlite3_exec(d, sql.c_str(), nullptr, nullptr, nullptr), SQLITE_OK) << name;
      }
    }
    const std::string key = fake_key("old");
    const std::string rows =
        "PRAGMA user_version = 3;"
        "INSERT INTO runs (key, params, engine_version, created_at, updated_at) VALUES ('" +
        key +
        "', '{}', 'old', 0, 0);"
        "INSERT INTO points (key, mode, params, centre_run, kstar, regime, evidence, created_at) "
        "VALUES ('p-old', 'volume', '{}', '" +
        key +
        "', 10, 'uncertain', '{\"slope\": -0.15, \"candidates\": [\"elastic_inertial\", "
        "\"elastic_quasistatic\"], \"reason\": \"slope within 1 s.e.\"}', 0);"
        "INSERT INTO point_runs VALUES (1, '" +
        key + "', 10, 'center');";
    ASSERT_EQ(sqlite3_exec(d, rows.c_str(), nullptr, nullptr, nullptr), SQLITE_OK)
        << sqlite3_errmsg(d);
    sqlite3_close(d);
  }
  Store s(options());
  EXPECT_EQ(s.schema_version(), 4);
  const PointRecord p = *s.point_by_key("p-old");
  EXPECT_EQ(p.candidates, json::array({"elastic_inertial", "elastic_quasistatic"}));
  EXPECT_EQ(p.reason, "slope within 1 s.e.");
  EXPECT_EQ(p.evidence, json({{"slope", -0.15}}));
}

TEST_F(StoreTest, RefusesDatabaseFromNewerBuild) {
  { Store s(options()); }
  sqlite3* d = nullptr;
  sqlite3_open((dir.path / "q.sqlite").c_str(), &d);
  sqlite3_exec(d, "PRAGMA user_version = 99", nullptr, nullptr, nullptr);
  sqlite3_close(d);
  EXPECT_THROW(Store s(options()), StoreError);
}

TEST_F(StoreTest, EnqueueIsKeyedNeverDuplicated) {
  Store s(options());
  const SubmitResult a = s.submit_point(point("a", "b", "c"), Priority::point);
  EXPECT_TRUE(a.point_created);
  EXPECT_EQ(a.runs_created, 3);
  EXPECT_EQ(a.point.status, "queued");
  const SubmitResult b = s.submit_point(point("a", "b", "c"), Priority::point);
  EXPECT_FALSE(b.point_created);
  EXPECT_EQ(b.point.id, a.point.id);
  EXPECT_EQ(b.runs_created, 0);
  EXPECT_EQ(b.runs_joined, 3);
  // a neighbouring point shares two runs
  const SubmitResult c = s.submit_point(point("b", "c", "d"), Priority::point);
  EXPECT_EQ(c.runs_created, 1);
  EXPECT_EQ(c.runs_joined, 2);
  EXPECT_EQ(s.run_counts()["queued"], 4);
  const std::string db = (dir.path / "q.sqlite").string();
  EXPECT_EQ(count(db, "SELECT count(*) FROM runs"), 4);
  EXPECT_EQ(count(db, "SELECT count(*) FROM run_events WHERE event = 'enqueued'"), 4);
}

TEST_F(StoreTest, LeaseIsExclusiveAndCountsTheAttempt) {
  Store s(options());
  s.submit_point(point("a", "b", "c"), Priority::point);
  std::set<std::string> keys, tokens;
  for (int i = 0; i < 3; ++i) {
    auto l = s.lease(cat("w", i));
    ASSERT_TRUE(l);
    EXPECT_EQ(l->attempt, 1);
    EXPECT_EQ(l->expires, t + 10);
    keys.insert(l->key);
    tokens.insert(l->token);
  }
  EXPECT_EQ(keys.size(), 3u);
  EXPECT_EQ(tokens.size(), 3u);
  EXPECT_FALSE(s.lease("w9"));
  EXPECT_EQ(s.run_counts()["running"], 3);
  EXPECT_EQ(s.active_lease_owners(), 3);
}

TEST_F(StoreTest, InteractivePointsLeaseBeforeMapRuns) {
  Store s(options());
  const MapSpec m = one_run_map("m1");
  s.create_map(m);  // queued first, lower priority
  s.submit_point(point("a", "b", "c"), Priority::point);
  std::set<std::string> first;
  for (int i = 0; i < 3; ++i) first.insert(s.lease("w")->key);
  EXPECT_FALSE(first.count(fake_key("m1")));
  EXPECT_EQ(s.lease("w")->key, fake_key("m1"));
  // a point joining a queued map run raises its priority
  Store::Options o = options();
  TempDir other;
  o.path = (other.path / "q2.sqlite").string();
  Store s2(o);
  s2.create_map(m);
  PointSpec later;
  later.runs = {run("x", 1, "lower"), run("m1", 10, "center")};
  later.key = point_key(later.runs);
  later.mode = "volume";
  later.params_json = "{}";
  s2.submit_point(later, Priority::point);
  EXPECT_EQ(s2.run(fake_key("m1"))->priority, 10);
}

TEST_F(StoreTest, StaleTokenCannotHeartbeatCompleteOrFail) {
  Store s(options());
  s.submit_point(point("a", "b", "c"), Priority::point);
  const Lease a = *s.lease("A");
  EXPECT_EQ(s.heartbeat(a.key, a.token, {{"strain", 1}}), Outcome::ok);
  t += 11;  // A goes silent past its lease
  EXPECT_EQ(s.reap(), 1);
  EXPECT_EQ(s.run(a.key)->status, "queued");
  t += 5;  // past the back-off
  std::optional<Lease> b;
  while (!b || b->key != a.key) b = s.lease("B");
  EXPECT_EQ(b->attempt, 2);
  EXPECT_NE(b->token, a.token);
  EXPECT_EQ(s.heartbeat(a.key, a.token, {}), Outcome::stale);
  EXPECT_EQ(s.complete(a.key, a.token, summary_for(a.key, 1), "a.h5"), Outcome::stale);
  EXPECT_EQ(s.fail(a.key, a.token, "late").outcome, Outcome::stale);
  EXPECT_EQ(s.release(a.key, a.token), Outcome::stale);
  EXPECT_EQ(s.run(a.key)->status, "running");  // untouched: B still holds it
  EXPECT_EQ(s.complete(a.key, b->token, summary_for(a.key, 1), "b.h5"), Outcome::ok);
  EXPECT_EQ(s.run(a.key)->h5_path, "b.h5");
  // completing again with the same token is a no-op success; the stale token stays refused
  EXPECT_EQ(s.complete(a.key, b->token, summary_for(a.key, 2), "other.h5"), Outcome::duplicate);
  EXPECT_EQ(s.complete(a.key, a.token, summary_for(a.key, 3), "a.h5"), Outcome::stale);
  EXPECT_EQ(s.run(a.key)->h5_path, "b.h5");
  EXPECT_EQ(s.count_events(a.key, "completed"), 1);
  EXPECT_EQ(s.complete(fake_key("nope"), b->token, summary_for("x", 1), "x"), Outcome::not_found);
}

TEST_F(StoreTest, PoisonRunFailsAfterThreeAttemptsWithBackoffAndDoesNotBlock) {
  Store s(options());
  PointSpec p;
  p.runs = {run("poison", 1, "center")};
  p.key = point_key(p.runs);
  p.mode = "volume";
  p.params_json = "{}";
  s.submit_point(p, Priority::point);
  PointSpec q;
  q.runs = {run("good", 1, "center")};
  q.key = point_key(q.runs);
  q.mode = "volume";
  q.params_json = "{}";
  const double backoffs[] = {5, 10};
  for (int attempt = 1; attempt <= 3; ++attempt) {
    auto l = s.lease("w");
    ASSERT_TRUE(l);
    ASSERT_EQ(l->key, fake_key("poison"));
    EXPECT_EQ(l->attempt, attempt);
    const FailResult f = s.fail(l->key, l->token, "blew up #" + std::to_string(attempt));
    EXPECT_EQ(f.outcome, Outcome::ok);
    if (attempt < 3) {
      EXPECT_EQ(f.status, "queued");
      EXPECT_DOUBLE_EQ(f.retry_at, t + backoffs[attempt - 1]);
      if (attempt == 1) {
        // during the back-off other work goes ahead
        s.submit_point(q, Priority::point);
        auto g = s.lease("w2");
        ASSERT_TRUE(g);
        EXPECT_EQ(g->key, fake_key("good"));
        EXPECT_EQ(s.complete(g->key, g->token, summary_for(g->key, 1), "g.h5"), Outcome::ok);
      }
      EXPECT_FALSE(s.lease("w"));  // not before the back-off
      t += backoffs[attempt - 1];
    } else {
      EXPECT_EQ(f.status, "failed");
    }
  }
  const RunRecord r = *s.run(fake_key("poison"));
  EXPECT_EQ(r.status, "failed");
  EXPECT_EQ(r.attempts, 3);
  EXPECT_EQ(r.error, "blew up #3");
  EXPECT_EQ(s.point_by_key(p.key)->status, "failed");
  EXPECT_EQ(s.point_by_key(p.key)->error, "blew up #3");
  EXPECT_FALSE(s.lease("w"));
}

TEST_F(StoreTest, ExpiredLeasesCountAsAttempts) {
  Store s(options());
  PointSpec p;
  p.runs = {run("lost", 1, "center")};
  p.key = point_key(p.runs);
  p.mode = "volume";
  p.params_json = "{}";
  s.submit_point(p, Priority::point);
  for (int i = 0; i < 3; ++i) {
    auto l = s.lease("crashy");
    ASSERT_TRUE(l) << i;
    t += 10.5;  // no heartbeat: the lease expires
    EXPECT_EQ(s.reap(), 1);
    t += 5 * (1 << i);  // wait out the back-off
  }
  const RunRecord r = *s.run(fake_key("lost"));
  EXPECT_EQ(r.status, "failed");
  EXPECT_EQ(r.attempts, 3);
  EXPECT_NE(r.error.find("lease expired"), std::string::npos);
  EXPECT_EQ(s.count_events(r.key, "expired"), 3);
}

TEST_F(StoreTest, ReleaseReturnsTheRunWithoutCountingTheAttempt) {
  Store s(options());
  s.submit_point(point("a", "b", "c"), Priority::point);
  const Lease l = *s.lease("local/h/1/0");
  EXPECT_EQ(s.release(l.key, l.token), Outcome::ok);
  EXPECT_EQ(s.run(l.key)->attempts, 0);
  EXPECT_EQ(s.run(l.key)->status, "queued");
  s.lease("local/h/1/0");
  s.lease("local/h/1/1");
  s.lease("remote:7");
  EXPECT_EQ(s.release_owned_by("local/h/"), 2);
  EXPECT_EQ(s.run_counts()["running"], 1);
  EXPECT_EQ(s.run_counts()["queued"], 2);
}

TEST_F(StoreTest, PointIsClassifiedOnceWhenItsLastRunCompletes) {
  Store s(options());
  const SubmitResult sub = s.submit_point(point("a", "b", "c"), Priority::point);
  for (int i = 0; i < 3; ++i) {
    auto l = s.lease("w");
    EXPECT_EQ(s.point(sub.point.id)->status, "running");
    s.complete(l->key, l->token, summary_for(l->key, 1), l->key + ".h5");
    EXPECT_EQ(classified.load(), i == 2 ? 1 : 0);
  }
  const PointRecord p = *s.point(sub.point.id);
  EXPECT_EQ(p.status, "done");
  EXPECT_EQ(p.regime, "test_regime");
  EXPECT_DOUBLE_EQ(*p.confidence, 0.9);
  EXPECT_EQ(p.evidence["runs"], 3);
  // asking again is answered from the cache
  EXPECT_TRUE(s.classified_point(p.key));
  const SubmitResult again = s.submit_point(point("a", "b", "c"), Priority::point);
  EXPECT_EQ(again.runs_cached, 3);
  EXPECT_EQ(classified.load(), 1);
  // a new point whose runs are all cached is classified at submission
  PointSpec two;
  two.runs = {run("a", 1, "lower"), run("b", 10, "center")};
  two.key = point_key(two.runs);
  two.mode = "volume";
  two.params_json = "{}";
  EXPECT_EQ(s.submit_point(two, Priority::point).point.status, "done");
  EXPECT_EQ(classified.load(), 2);
}

TEST_F(StoreTest, CancelMapCancelsOnlyRunsNoOneElseNeeds) {
  Store s(options());
  auto make_map = [&](std::vector<std::string> names) {
    MapSpec m;
    m.request_json = "{}";
    m.mode = "volume";
    m.axis = "nu";
    m.axis_values = {0.5};
    for (std::size_t c = 0; c < names.size(); ++c) m.kstar_values.push_back(double(c + 1));
    for (std::size_t c = 0; c < names.size(); ++c) {
      PointSpec p;
      if (c > 0) p.runs.push_back(run(names[c - 1], double(c), "lower"));
      p.runs.push_back(run(names[c], double(c + 1), "center"));
      if (c + 1 < names.size()) p.runs.push_back(run(names[c + 1], double(c + 2), "upper"));
      p.key = point_key(p.runs);
      p.mode = "volume";
      p.params_json = "{}";
      m.points.push_back(p);
    }
    return m;
  };
  const long long a = s.create_map(make_map({"r1", "r2", "r3", "r4"}));
  const long long b = s.create_map(make_map({"r4", "r5"}));
  s.submit_point(point("r0", "r1", "r9"), Priority::point);  // interactive, needs r1
  const Lease running = *s.lease("w");                       // an interactive run (priority)
  (void)running;
  EXPECT_EQ(s.map(a)->status, "running");  // r1 is running
  const CancelResult c = s.cancel_map(a);
  EXPECT_TRUE(c.found);
  EXPECT_EQ(c.runs_cancelled, 2);  // r2, r3 (r1: the point; r4: map b)
  EXPECT_EQ(s.run(fake_key("r2"))->status, "cancelled");
  EXPECT_EQ(s.run(fake_key("r3"))->status, "cancelled");
  EXPECT_NE(s.run(fake_key("r1"))->status, "cancelled");
  EXPECT_EQ(s.run(fake_key("r4"))->status, "queued");
  EXPECT_EQ(s.map(a)->status, "cancelled");
  EXPECT_NE(s.map(b)->status, "cancelled");
  EXPECT_TRUE(s.cancel_map(a).already);
  EXPECT_FALSE(s.cancel_map(999).found);
  // a cancelled run is revived by a request that needs it
  PointSpec p;
  p.runs = {run("r2", 2, "center")};
  p.key = point_key(p.runs);
  p.mode = "volume";
  p.params_json = "{}";
  EXPECT_EQ(s.submit_point(p, Priority::point).runs_created, 1);
  EXPECT_EQ(s.run(fake_key("r2"))->status, "queued");
  // leases of cancelled runs are gone
  const CancelResult cb = s.cancel_map(b);
  EXPECT_EQ(cb.runs_cancelled, 2);
}

// A map that asked for refinement: Options::refine is asked for midpoints in the transaction
// that classified one of its points; what it returns joins the map (once, however often it is
// returned), its runs queued at map priority, and the map is done only when they are.
TEST_F(StoreTest, RefinedMapsAddMidpointsAsTheirPointsAreClassified) {
  Store::Options o = options();
  int asked = 0;
  // the "regime library": after the grid, one midpoint between columns 0 and 1 (level 1); once
  // it is classified, one more between it and column 1 (level 2), whose runs are all cached
  o.refine = [&](const MapRecord& m) {
    ++asked;
    std::vector<RefinedPointSpec> out;
    bool grid_done = true;
    for (const auto& p : m.points) grid_done = grid_done && p.status == "done";
    if (!grid_done) return out;
    RefinedPointSpec r;
    r.along = "kstar";
    r.value = 0.5;
    if (m.refined.empty() || m.refined.size() == 1) {
      r.kstar = 1.5;
      r.level = 1;
      r.point.runs = {run("g0", 1, "lower"), run("mid1", 1.5, "center"), run("g1", 2, "upper")};
      r.point.key = point_key(r.point.runs);
      r.point.mode = "volume";
      r.point.params_json = "{}";
      r.point.kstar = 1.5;
      out.push_back(r);  // returned again while pending: must not duplicate
    }
    if (m.refined.size() == 1 && m.refined[0].status == "done") {
      r.kstar = 1.75;
      r.level = 2;
      r.point.runs = {run("mid1", 1.5, "lower"), run("g1", 2, "center")};  // all cached
      r.point.key = point_key(r.point.runs);
      out.push_back(r);
    }
    return out;
  };
  Store s(o);
  MapSpec m;
  m.request_json = R"({"refine": {"levels": 2, "along": "kstar"}})";
  m.mode = "volume";
  m.axis = "nu";
  m.axis_values = {0.5};
  m.kstar_values = {1, 2};
  for (int c = 0; c < 2; ++c) {
    PointSpec p;
    p.runs = {run(c ? "g0" : "g1", c ? 1 : 2, c ? "lower" : "upper"),
              run(c ? "g1" : "g0", c ? 2 : 1, "center")};
    p.key = point_key(p.runs);
    p.mode = "volume";
    p.params_json = "{}";
    m.points.push_back(p);
  }
  const long long id = s.create_map(m);
  // an interactive point queued first still leases first: midpoints run at map priority
  s.submit_point(point("x", "y", "z"), Priority::point);
  EXPECT_EQ(asked, 1);  // once at creation
  auto finish = [&](const std::string& name) {
    auto l = s.lease("w");
    ASSERT_TRUE(l);
    EXPECT_EQ(l->key, fake_key(name));
    s.complete(l->key, l->token, summary_for(l->key, 1), l->key + ".h5");
  };
  for (const char* n : {"x", "y", "z", "g1"}) finish(n);  // queue order: the first point's g1
  EXPECT_TRUE(s.map(id)->refined.empty());
  finish("g0");  // the grid is classified: the level-1 midpoint joins the map
  MapRecord r = *s.map(id);
  ASSERT_EQ(r.refined.size(), 1u);
  EXPECT_EQ(r.refined[0].along, "kstar");
  EXPECT_DOUBLE_EQ(r.refined[0].kstar, 1.5);
  EXPECT_EQ(r.refined[0].level, 1);
  EXPECT_EQ(r.refined[0].status, "running");  // its bracket's runs are done, its own is not
  EXPECT_EQ(r.status, "running");             // not done while a midpoint is pending
  EXPECT_EQ(r.runs_total, 3);
  finish("mid1");  // classified: level 2, whose runs are cached, is added and classified at once
  r = *s.map(id);
  ASSERT_EQ(r.refined.size(), 2u);
  EXPECT_EQ(r.refined[1].level, 2);
  EXPECT_EQ(r.refined[1].status, "done");
  EXPECT_EQ(r.refined[1].regime, "test_regime");
  EXPECT_EQ(r.status, "done");
  EXPECT_EQ(r.runs_done, 3);
  EXPECT_EQ(count(o.path, "SELECT count(*) FROM map_refined_points"), 2)
      << count(o.path, "SELECT count(DISTINCT point_id) FROM map_refined_points");
  EXPECT_FALSE(s.lease("w"));  // nothing else was queued
  // a map without refinement never asks
  const int before = asked;
  MapSpec plain = m;
  plain.request_json = "{}";
  s.create_map(plain);
  EXPECT_EQ(asked, before);
}

TEST_F(StoreTest, CancellingARefinedMapCancelsItsMidpointsRuns) {
  Store::Options o = options();
  o.refine = [&](const MapRecord& m) {
    std::vector<RefinedPointSpec> out;
    if (!m.refined.empty() || m.points[0].status != "done") return out;
    RefinedPointSpec r;
    r.along = "axis";
    r.value = 0.55;
    r.kstar = 1;
    r.point.runs = {run("only-mid", 1, "center")};
    r.point.key = point_key(r.point.runs);
    r.point.mode = "volume";
    r.point.params_json = "{}";
    out.push_back(r);
    return out;
  };
  Store s(o);
  MapSpec m;
  m.request_json = R"({"refine": {"levels": 1}})";
  m.mode = "volume";
  m.axis = "nu";
  m.axis_values = {0.5};
  m.kstar_values = {1};
  PointSpec p;
  p.runs = {run("grid", 1, "center")};
  p.key = point_key(p.runs);
  p.mode = "volume";
  p.params_json = "{}";
  m.points.push_back(p);
  const long long id = s.create_map(m);
  auto l = s.lease("w");
  s.complete(l->key, l->token, summary_for(l->key, 1), "g.h5");
  ASSERT_EQ(s.map(id)->refined.size(), 1u);
  EXPECT_EQ(s.cancel_map(id).runs_cancelled, 1);
  EXPECT_EQ(s.run(fake_key("only-mid"))->status, "cancelled");
  EXPECT_EQ(s.map(id)->status, "cancelled");
}

TEST_F(StoreTest, QueueLimitRejectsWholeRequests) {
  Store::Options o = options();
  o.max_queued = 4;
  Store s(o);
  s.submit_point(point("a", "b", "c"), Priority::point);
  EXPECT_THROW(s.submit_point(point("d", "e", "f"), Priority::point), QueueFull);
  EXPECT_EQ(s.run_counts()["queued"], 3);  // nothing of the refused request was kept
  EXPECT_NO_THROW(s.submit_point(point("b", "c", "d"), Priority::point));  // one new run fits
}

// A client's own runs (POST /api/v1/runs): keyed like a point's, queued at calibration
// priority between points and maps, answered from the cache when done, revived when a map's
// cancellation took them, and refused whole when the queue is full.
TEST_F(StoreTest, SubmittedRunsShareKeysCacheAndQueueWithPointsAndMaps) {
  Store::Options o = options();
  o.max_queued = 6;
  Store s(o);
  const MapSpec m = one_run_map("m1");
  const long long map_id = s.create_map(m);
  Store::SubmittedRuns sub =
      s.submit_runs({run("c1", 1, "run"), run("c2", 2, "run")}, Priority::calibration);
  EXPECT_EQ(sub.created, 2);
  std::vector<RunRecord> got = sub.runs;
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].key, fake_key("c1"));
  EXPECT_EQ(got[0].status, "queued");
  EXPECT_EQ(got[0].priority, 5);
  s.submit_point(point("p1", "p2", "p3"), Priority::point);
  // points, then the calibration's runs in the order asked, then the map's
  std::vector<std::string> order;
  std::vector<Lease> leases;
  while (auto l = s.lease("w")) {
    order.push_back(l->key);
    leases.push_back(*l);
  }
  const std::vector<std::string> want = {fake_key("p1"), fake_key("p2"), fake_key("p3"),
                                         fake_key("c1"), fake_key("c2"), fake_key("m1")};
  EXPECT_EQ(order, want);
  // done: the next request is answered from the cache with the summary, not queued again
  ASSERT_EQ(leases.size(), 6u);
  ASSERT_EQ(s.complete(leases[3].key, leases[3].token, summary_for(leases[3].key, 2.0), ""),
            Outcome::ok);
  sub = s.submit_runs({run("c1", 1, "run"), run("c2", 2, "run")}, Priority::calibration);
  EXPECT_EQ(sub.created, 0);  // one cached, one joined
  got = sub.runs;
  EXPECT_EQ(got[0].status, "done");
  EXPECT_EQ(got[0].summary["stress_elastic_scaled"]["yy"], 2.0);
  EXPECT_EQ(s.count_events(fake_key("c1"), "enqueued"), 1);
  // a map's run that a calibration asks for after the map was cancelled runs again
  s.cancel_map(map_id);
  EXPECT_EQ(s.run(fake_key("m1"))->status, "cancelled");
  sub = s.submit_runs({run("m1", 1, "run")}, Priority::calibration);
  EXPECT_EQ(sub.created, 1);  // revived
  got = sub.runs;
  EXPECT_EQ(got[0].status, "queued");
  EXPECT_EQ(got[0].priority, 5);
  // over the queue limit: nothing of the request is kept
  const auto before = s.run_counts();
  std::vector<RunSpec> many;
  for (int i = 0; i < 6; ++i) many.push_back(run(cat("x", i + 1), 1, "run"));
  EXPECT_THROW(s.submit_runs(many, Priority::calibration), QueueFull);
  EXPECT_EQ(s.run_counts(), before);
  EXPECT_FALSE(s.run(fake_key("x1")).has_value());
}

TEST_F(StoreTest, ConcurrentConnectionsNeverLeaseTheSameRun) {
  {
    Store s(options());
    for (int i = 0; i < 20; ++i)
      s.submit_point(point(cat("a", i), cat("b", i), cat("c", i)), Priority::point);
  }
  std::mutex mu;
  std::vector<std::string> leased;
  std::vector<std::thread> th;
  for (int w = 0; w < 4; ++w)
    th.emplace_back([&, w]() {
      Store::Options o = options();
      o.clock = {};  // real time: four connections on one file
      Store s(o);
      while (auto l = s.lease(cat("w", w))) {
        std::lock_guard<std::mutex> g(mu);
        leased.push_back(l->key);
      }
    });
  for (auto& x : th) x.join();
  std::set<std::string> distinct(leased.begin(), leased.end());
  EXPECT_EQ(leased.size(), 60u);
  EXPECT_EQ(distinct.size(), 60u);
}
