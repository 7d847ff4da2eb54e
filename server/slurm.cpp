#include "server/slurm.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "server/spawn.hpp"

namespace regimemap::server {

namespace fs = std::filesystem;

namespace {

std::string find_in_path(const std::string& name) {
  if (name.find('/') != std::string::npos) return name;
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path ? path : "/usr/bin:/bin");
  std::string d;
  while (std::getline(dirs, d, ':')) {
    const fs::path p = fs::path(d.empty() ? "." : d) / name;
    if (access(p.c_str(), X_OK) == 0) return p.string();
  }
  return name;
}

std::vector<std::string> split_words(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string w;
  while (in >> w) out.push_back(w);
  return out;
}

}  // namespace

CommandResult run_command(const std::vector<std::string>& argv,
                          const std::vector<std::string>& env) {
  CommandResult r;
  if (argv.empty()) return r;
  static std::atomic<unsigned long> serial{0};
  const fs::path out = fs::temp_directory_path() / ("regimemap-cmd-" + std::to_string(getpid()) +
                                                    "-" + std::to_string(++serial) + ".out");
  ChildSpec spec;
  spec.exe = find_in_path(argv[0]);
  spec.argv = argv;
  spec.env = env;
  spec.stdout_path = out.string();
  spec.stderr_path = out.string() + ".err";
  const pid_t pid = spawn_child(spec);
  if (pid < 0) return r;
  int st = 0;
  while (waitpid(pid, &st, 0) < 0 && errno == EINTR) {
  }
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
  for (const fs::path& p : {out, fs::path(out.string() + ".err")}) {
    std::ifstream f(p);
    std::ostringstream o;
    o << f.rdbuf();
    r.output += o.str();
    std::error_code ec;
    fs::remove(p, ec);
  }
  return r;
}

SlurmExecutor::SlurmExecutor(SlurmOptions o, schema::Store::Options store)
    : o_(std::move(o)), store_(std::make_unique<schema::Store>(store)) {
  thread_ = std::thread([this] { loop(); });
}

SlurmExecutor::~SlurmExecutor() {
  {
    std::lock_guard<std::mutex> g(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void SlurmExecutor::loop() {
  std::unique_lock<std::mutex> lk(mu_);
  while (!stop_) {
    lk.unlock();
    try {
      pass();
    } catch (const std::exception& e) {
      std::fprintf(stderr, "regimemap serve: slurm: %s\n", e.what());
    }
    lk.lock();
    cv_.wait_for(lk, std::chrono::duration<double>(o_.poll_seconds), [&] { return stop_; });
  }
}

SlurmPass SlurmExecutor::pass() {
  SlurmPass p;
  schema::Store& st = *store_;
  // 1. states from squeue (array tasks one per line; ended ones while Slurm still holds them)
  const CommandResult q = run_command(
      {"squeue", "-h", "-r", "--states=all", "--name=regimemap-worker", "-o", "%F|%K|%T"});
  if (q.status != 0) throw std::runtime_error("squeue failed: " + q.output);
  std::map<std::pair<std::string, int>, std::string> seen;
  std::stringstream lines(q.output);
  std::string line;
  while (std::getline(lines, line)) {
    const auto a = line.find('|'), b = line.rfind('|');
    if (a == std::string::npos || a == b) continue;
    try {
      seen[{line.substr(0, a), std::stoi(line.substr(a + 1, b - a - 1))}] = line.substr(b + 1);
    } catch (const std::exception&) {
    }
  }
  const double now = st.now();
  for (const auto& t : st.slurm_live_tasks()) {
    const auto it = seen.find({t.job_id, t.task});
    if (it != seen.end())
      st.slurm_set_state(t.job_id, t.task, it->second);
    else if (now - t.submitted_at > 10)  // not in squeue's view any more: it has ended
      st.slurm_set_state(t.job_id, t.task, "ENDED");
  }
  // 2. cancel what nothing needs: tasks whose run was cancelled, and pending tasks beyond the
  // queued runs (each task does one run)
  std::vector<std::string> cancel = st.slurm_tasks_of_cancelled_runs();
  const auto counts = st.run_counts();
  p.queued = counts.count("queued") ? counts.at("queued") : 0;
  std::vector<schema::Store::SlurmTask> pending;
  for (const auto& t : st.slurm_live_tasks()) {
    if (t.server_url != o_.server_url) {  // a server elsewhere submitted it: it cannot reach us
      cancel.push_back(t.job_id + "_" + std::to_string(t.task));
      continue;
    }
    if (t.state == "PENDING")
      pending.push_back(t);
    else
      ++p.running;
  }
  // (the newest first: the oldest are nearest to starting)
  long surplus = static_cast<long>(pending.size()) - p.queued;
  for (long k = static_cast<long>(pending.size()) - 1; k >= 0 && surplus > 0; --k, --surplus)
    cancel.push_back(pending[k].job_id + "_" + std::to_string(pending[k].task));
  if (!cancel.empty()) {
    std::vector<std::string> argv = {"scancel"};
    argv.insert(argv.end(), cancel.begin(), cancel.end());
    const CommandResult c = run_command(argv);
    if (c.status != 0)
      std::fprintf(stderr, "regimemap serve: slurm: scancel: %s\n", c.output.c_str());
    for (const std::string& id : cancel) {
      const auto u = id.rfind('_');
      st.slurm_set_state(id.substr(0, u), std::stoi(id.substr(u + 1)), "CANCELLED");
    }
    p.cancelled = static_cast<long>(cancel.size());
  }
  p.pending = static_cast<long>(pending.size());
  for (const std::string& id : cancel)
    for (const auto& t : pending)
      if (id == t.job_id + "_" + std::to_string(t.task)) --p.pending;
  // 3. submit for the queued runs no pending task will take
  const long want = std::min<long>(p.queued - p.pending, o_.max_jobs - (p.pending + p.running));
  if (want <= 0) return p;
  std::vector<std::string> argv = {
      "sbatch",
      "--parsable",
      "--job-name=regimemap-worker",
      "--array=0-" + std::to_string(want - 1),
      "--time=" + o_.time,
      "--cpus-per-task=" + std::to_string(o_.cpus),
      "--export=ALL",
      "--output=" + (fs::path(o_.log_dir) / "slurm-%A_%a.out").string()};
  if (!o_.partition.empty()) argv.push_back("--partition=" + o_.partition);
  for (const std::string& w : split_words(o_.extra)) argv.push_back(w);
  // the id names the task in the run's lease (runs.lease_owner); sh expands it in the job
  argv.push_back("--wrap=exec '" + o_.worker_exe + "' worker --server '" + o_.server_url +
                 "' --once --threads " + std::to_string(o_.cpus) + " --checkpoint-every " +
                 std::to_string(o_.checkpoint_seconds) +
                 " --id \"slurm:${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}\"");
  std::vector<std::string> env;
  if (!o_.token.empty()) env.push_back("REGIMEMAP_TOKEN=" + o_.token);
  fs::create_directories(o_.log_dir);
  const CommandResult s = run_command(argv, env);
  if (s.status != 0) throw std::runtime_error("sbatch failed: " + s.output);
  std::string job = s.output.substr(0, s.output.find_first_of(";\n"));
  if (job.empty() || job.find_first_not_of("0123456789") != std::string::npos)
    throw std::runtime_error("sbatch answered no job id: " + s.output);
  st.slurm_submitted(job, static_cast<int>(want), o_.server_url);
  p.submitted = want;
  std::fprintf(stderr, "regimemap serve: slurm: submitted job %s (%ld tasks) for %ld queued runs\n",
               job.c_str(), want, p.queued);
  return p;
}

}  // namespace regimemap::server
