// Slurm as an executor of the queue (serve --slurm): while runs are queued, job arrays whose
// tasks each run `regimemap worker --server URL --once` are submitted with sbatch, never more
// than max_jobs tasks pending or running. Tasks are recorded in SQLite (slurm_tasks), so a
// restarted server adopts the tasks it finds there instead of submitting again; their states
// follow squeue. Tasks nothing needs any more (surplus pending ones, running ones whose run was
// cancelled) are scancelled. A task Slurm kills stops heartbeating: its lease expires and the
// run is leased again (and resumes from its checkpoint). The token reaches the tasks in the
// environment (sbatch --export=ALL), never on a command line. Tasks submitted for another URL
// (a server restarted on another port or host) cannot reach this one and are scancelled.
#pragma once
#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "server/store/store.hpp"

namespace regimemap::server {

struct SlurmOptions {
  std::string server_url;         // what the tasks' workers connect to
  std::string token;              // passed in the environment
  std::string partition;          // --partition (empty: the cluster's default)
  int max_jobs = 16;              // tasks pending or running at once
  std::string time = "04:00:00";  // --time of each task
  int cpus = 1;                   // --cpus-per-task, and the worker's engine threads
  std::string extra;              // more sbatch options, split on spaces
  std::string worker_exe;         // the regimemap executable the tasks run
  std::string log_dir;            // task output (slurm-%A_%a.out)
  double poll_seconds = 2;
  double checkpoint_seconds = 300;
};

// What one pass saw (for the log and tests).
struct SlurmPass {
  long queued = 0, pending = 0, running = 0, submitted = 0, cancelled = 0;
};

class SlurmExecutor {
 public:
  SlurmExecutor(SlurmOptions o, schema::Store::Options store);
  ~SlurmExecutor();  // stops the loop; submitted tasks keep running (they are Slurm's now)
  SlurmExecutor(const SlurmExecutor&) = delete;
  SlurmExecutor& operator=(const SlurmExecutor&) = delete;

  // One pass: read squeue, update the records, scancel what is not needed, submit what is.
  SlurmPass pass();

 private:
  void loop();
  SlurmOptions o_;
  std::unique_ptr<schema::Store> store_;  // a connection of its own (WAL)
  std::mutex mu_;
  std::condition_variable cv_;
  bool stop_ = false;
  std::thread thread_;
};

// The command's exit status and stdout (stderr appended), run without a shell; -1 if it could
// not be started. Exposed for tests.
struct CommandResult {
  int status = -1;
  std::string output;
};
CommandResult run_command(const std::vector<std::string>& argv,
                          const std::vector<std::string>& env = {});

}  // namespace regimemap::server
