// Slurm as the executor (serve --workers 0 --slurm) on a real single-node Slurm cluster that
// scripts/slurm-local.sh starts for this binary (munged, slurmctld, slurmd from Debian's
// packages; as root). Label "slurm". The runs are the service tests' tiny ones.
#include "service_fixture.hpp"

namespace {

const fs::path kCluster =
    fs::temp_directory_path() / ("regimemap-slurm-" + std::to_string(getpid()));

class SlurmCluster : public ::testing::Environment {
 public:
  void SetUp() override {
    const std::string script = std::string(REGIMEMAP_SOURCE_DIR) + "/scripts/slurm-local.sh";
    const int rc = std::system((script + " start " + kCluster.string() + " > /dev/null").c_str());
    ASSERT_EQ(rc, 0) << "slurm-local.sh start failed; logs in " << kCluster / "log";
    setenv("SLURM_CONF", (kCluster / "slurm.conf").c_str(), 1);  // inherited by the servers
  }
  void TearDown() override {
    std::system("scancel --name=regimemap-worker > /dev/null 2>&1");
    const std::string script = std::string(REGIMEMAP_SOURCE_DIR) + "/scripts/slurm-local.sh";
    std::system((script + " stop " + kCluster.string()).c_str());
    if (!::testing::UnitTest::GetInstance()->Failed()) fs::remove_all(kCluster);
  }
};
[[maybe_unused]] ::testing::Environment* const kEnv =
    ::testing::AddGlobalTestEnvironment(new SlurmCluster);

// squeue's view of the server's tasks: "<job>_<task> STATE" lines
std::string squeue_tasks() {
  std::string out;
  FILE* f = popen("squeue -h -r --states=all --name=regimemap-worker -o '%F_%K %T'", "r");
  if (!f) return out;
  char buf[256];
  while (fgets(buf, sizeof buf, f)) out += buf;
  pclose(f);
  return out;
}

std::vector<std::string> slurm_flags(const std::vector<std::string>& more = {}) {
  std::vector<std::string> f = {"--workers",       "0", "--slurm",         "--slurm-poll", "0.5",
                                "--lease-seconds", "2", "--retry-backoff", "0.2"};
  f.insert(f.end(), more.begin(), more.end());
  return f;
}

}  // namespace

TEST(Slurm, MapRunsInSlurmTasksEachRunDoneOnceByANamedTask) {
  Server s("slurm-map");
  s.start(slurm_flags({"--slurm-max-jobs", "4"}));
  HttpClient c = s.client();
  const HttpResponse r = c.post("/api/v1/maps", tiny_map());
  ASSERT_EQ(r.status, 202) << r.body;
  const json done = wait_status(c, "/api/v1/maps/1", {"done", "failed"}, 120);
  ASSERT_EQ(done["status"], "done") << done.dump() << read_text(s.log());
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM runs WHERE status = 'done'"), 4);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM run_events WHERE event = 'completed'"), 4);
  // every run names the task that ran it, a task the server submitted and squeue knows
  const std::string tasks = squeue_tasks();
  const long submitted = sql_int(s.db(), "SELECT count(*) FROM slurm_tasks");
  EXPECT_GE(submitted, 4);
  EXPECT_LE(submitted, 4 + 4);  // never more than needed, beyond tasks that ended unused
  const long named = sql_int(s.db(),
                             "SELECT count(*) FROM runs r JOIN slurm_tasks t ON r.lease_owner = "
                             "'slurm:' || t.job_id || '_' || t.task WHERE r.status = 'done'");
  EXPECT_EQ(named, 4);
  const std::string key = [&] {
    sqlite3* d = nullptr;
    sqlite3_open(s.db().c_str(), &d);
    sqlite3_stmt* st = nullptr;
    sqlite3_prepare_v2(d, "SELECT key FROM runs LIMIT 1", -1, &st, nullptr);
    std::string k;
    if (sqlite3_step(st) == SQLITE_ROW)
      k = reinterpret_cast<const char*>(sqlite3_column_text(st, 0));
    sqlite3_finalize(st);
    sqlite3_close(d);
    return k;
  }();
  const json run = get_json(c, "/api/v1/runs/" + key);
  ASSERT_TRUE(run.contains("slurm_task")) << run.dump();
  EXPECT_NE(tasks.find(run["slurm_task"].get<std::string>() + " COMPLETED"), std::string::npos)
      << tasks;
  // health and metrics show the tasks by state
  ASSERT_TRUE(eventually(
      [&] { return get_json(c, "/api/v1/health")["slurm_tasks"].value("COMPLETED", 0) >= 4; }, 20));
  EXPECT_NE(c.get("/metrics").body.find("regimemap_slurm_tasks{state=\"COMPLETED\"}"),
            std::string::npos);
  EXPECT_EQ(s.stop(), 0);
}

TEST(Slurm, ScancelledTaskRunIsLeasedAgainAndCompletesOnce) {
  Server s("slurm-scancel");
  // the tasks' workers inherit the server's environment (sbatch --export=ALL): slowed blocks
  s.start(slurm_flags({"--slurm-max-jobs", "1", "--worker-checkpoint-every", "0.01"}),
          {"REGIMEMAP_TEST_PROGRESS_DELAY_MS=200"});
  HttpClient c = s.client();
  json point = tiny_point(0.55, 1000, 8);
  point["target_se"] = 1e-4;
  HttpResponse r = c.post("/api/v1/points", point);
  ASSERT_EQ(r.status, 202) << r.body;
  const std::string target = "/api/v1/points/" + std::to_string(r.json()["id"].get<int>());
  std::string victim, task;
  ASSERT_TRUE(eventually(
      [&] {
        const json p = c.get(target).json();
        for (const json& run : p["runs"]) {
          if (run["status"] != "running") continue;
          const json d = get_json(c, "/api/v1/runs/" + run["key"].get<std::string>());
          if (d.contains("slurm_task") && d.contains("checkpoint") &&
              d["checkpoint"]["strain"].get<double>() >= 2) {
            victim = d["key"];
            task = d["slurm_task"];
          }
        }
        return !victim.empty();
      },
      120))
      << read_text(s.log());
  ASSERT_EQ(std::system(("scancel " + task).c_str()), 0);
  const json done = wait_status(c, target, {"done", "failed"}, 180);
  ASSERT_EQ(done["status"], "done") << done.dump() << read_text(s.log());
  const std::string q =
      "SELECT count(*) FROM run_events WHERE run_key = '" + victim + "' AND event = ";
  EXPECT_EQ(sql_int(s.db(), q + "'completed'"), 1);
  EXPECT_GE(sql_int(s.db(), q + "'leased'"), 2);
  const json run = get_json(c, "/api/v1/runs/" + victim);
  EXPECT_NE(run["slurm_task"], task) << "another task finished it";
  // ... from the checkpoint the cancelled task had uploaded
  std::string logs;
  for (const auto& e : fs::directory_iterator(s.dir() / "slurm")) logs += read_text(e.path());
  EXPECT_NE(logs.find("resuming run " + victim.substr(0, 12)), std::string::npos) << logs;
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM run_events WHERE event = 'completed'"), 3);
  EXPECT_EQ(s.stop(), 0);
}

TEST(Slurm, RestartedServerAdoptsItsPendingTasksAndSubmitsNoMore) {
  Server s("slurm-restart");
  // tasks held pending (--begin) so they are still waiting when the server comes back; the URL
  // the tasks get is fixed, as a head node's would be (the test server's port changes)
  auto flags = slurm_flags({"--slurm-max-jobs", "8", "--slurm-extra", "--begin=now+120",
                            "--slurm-server-url", "http://127.0.0.1:9"});
  s.start(flags);
  HttpClient c = s.client();
  ASSERT_EQ(c.post("/api/v1/points", tiny_point(0.55)).status, 202);  // 3 runs
  ASSERT_TRUE(
      eventually([&] { return sql_int(s.db(), "SELECT count(*) FROM slurm_tasks") == 3; }, 20))
      << read_text(s.log());
  const std::string job = std::to_string(sql_int(s.db(), "SELECT min(job_id) FROM slurm_tasks"));
  auto pending_in_squeue = [&] {
    const std::string t = squeue_tasks();
    long n = 0;
    for (std::size_t at = t.find(job + "_"); at != std::string::npos;
         at = t.find(job + "_", at + 1))
      n += t.compare(t.find(' ', at) + 1, 7, "PENDING") == 0;
    return n;
  };
  EXPECT_EQ(pending_in_squeue(), 3);
  s.kill9();
  s.start(flags);
  std::this_thread::sleep_for(4s);  // several passes
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM slurm_tasks"), 3) << read_text(s.log());
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM slurm_tasks WHERE state = 'PENDING'"), 3);
  EXPECT_EQ(pending_in_squeue(), 3);
  // a restart that gives tasks another URL drops the old ones (they cannot reach it) and
  // submits anew
  EXPECT_EQ(s.stop(), 0);
  flags.back() = "http://127.0.0.1:10";
  s.start(flags);
  ASSERT_TRUE(eventually(
      [&] {
        return sql_int(s.db(), "SELECT count(*) FROM slurm_tasks WHERE state = 'CANCELLED'") == 3 &&
               sql_int(s.db(), "SELECT count(*) FROM slurm_tasks WHERE state = 'PENDING'") == 3;
      },
      20))
      << read_text(s.log());
  EXPECT_EQ(pending_in_squeue(), 0);
  std::system("scancel --name=regimemap-worker");
  EXPECT_EQ(s.stop(), 0);
}

TEST(Slurm, CancellingAMapCancelsItsTasks) {
  Server s("slurm-cancel");
  s.start(slurm_flags({"--slurm-max-jobs", "8", "--slurm-extra", "--begin=now+120"}));
  HttpClient c = s.client();
  ASSERT_EQ(c.post("/api/v1/maps", tiny_map()).status, 202);
  ASSERT_TRUE(
      eventually([&] { return sql_int(s.db(), "SELECT count(*) FROM slurm_tasks") == 4; }, 20))
      << read_text(s.log());
  ASSERT_EQ(c.request("DELETE", "/api/v1/maps/1").status, 200);
  ASSERT_TRUE(eventually(
      [&] {
        return sql_int(s.db(), "SELECT count(*) FROM slurm_tasks WHERE state = 'CANCELLED'") == 4;
      },
      20))
      << read_text(s.log());
  ASSERT_TRUE(eventually(
      [&] {
        const std::string t = squeue_tasks();
        return t.find("PENDING") == std::string::npos;
      },
      20))
      << squeue_tasks();
  EXPECT_EQ(s.stop(), 0);
}

// A calibration is a client of the queue: on a server whose only workers are Slurm tasks, the
// tasks run its runs (at calibration priority), each once.
TEST(Slurm, CalibrationRunsAreRunBySlurmTasks) {
  Server s("slurm-calibration");
  s.start(slurm_flags({"--slurm-max-jobs", "2"}));
  HttpClient c = s.client();
  const std::string csv = two_row_calibration_csv();
  const HttpResponse r = c.post("/api/v1/calibrations", json{{"data_csv", csv},
                                                             {"particles", 60},
                                                             {"max_strain", 2},
                                                             {"candidates", {"cohesion"}},
                                                             {"run_budget", 12},
                                                             // two rows at N 60 and strain 2
                                                             // scatter by ~0.2: kept here
                                                             {"max_row_noise", 1.0}});
  ASSERT_EQ(r.status, 202) << r.body;
  const std::string id = r.json()["id"];
  const json done = wait_status(c, "/api/v1/calibrations/" + id, {"done", "failed"}, 300);
  ASSERT_EQ(done.value("status", ""), "done") << done.dump() << read_text(s.log());
  const long long executed = done["report"]["runs_executed"].get<long long>();
  EXPECT_GT(executed, 3);
  EXPECT_EQ(sql_int(s.db(),
                    "SELECT count(*) FROM runs WHERE priority = 5 AND status = 'done' "
                    "AND lease_owner LIKE 'slurm:%'"),
            executed);
  EXPECT_EQ(sql_int(s.db(), "SELECT count(*) FROM run_events WHERE event = 'completed'"), executed);
  EXPECT_EQ(s.stop(), 0);
}
