// `regimemap serve`: the HTTP server, its DB thread and its supervised local workers.
#pragma once
#include <string>
#include <vector>

namespace regimemap::server {

struct ServeOptions {
  std::string host = "127.0.0.1";
  int port = 8080;  // 0: any free port (printed on stdout)
  std::string db = "data/regimemap.sqlite";
  std::string results = "data/runs";
  int workers = -1;  // -1: one per core
  std::string token_file;
  std::string web;  // static files at /; default: the source tree's web/
  double lease_seconds = 30;
  double retry_backoff_seconds = 5;
  int threads = 2;         // network threads
  int worker_threads = 1;  // engine threads per local worker
  double worker_checkpoint_seconds = 300;
  // Slurm as an executor (server/slurm.hpp)
  bool slurm = false;
  std::string slurm_partition, slurm_extra;
  std::string slurm_server_url;  // what tasks connect to (default: the server's own URL)
  int slurm_max_jobs = 16;
  std::string slurm_time = "04:00:00";
  int slurm_cpus = 1;
  double slurm_poll_seconds = 2;  // local workers' checkpoint interval (wall time)
  std::size_t max_body_kib = 64;
  std::size_t max_upload_mib = 1024;
  double shutdown_grace_seconds = 10;
  int max_connections = 0;           // 0: from the descriptor limit (HttpLimits)
  double read_timeout_seconds = 30;  // a header, and the longest gap in a body (HttpLimits)
  int max_calibrations = 2;          // calibration processes at once
  int max_yieldloci = 2;             // simulated yield-locus processes at once
  // a run estimated over this many CPU-hours is refused (engine/run_cost.hpp)
  double max_run_cpu_hours = 24;
  // --allowed-host: names clients may reach the server by (besides addresses, localhost and
  // this host's own name); "*" allows any
  std::vector<std::string> allowed_hosts;
};

// Runs until SIGTERM or SIGINT; returns the process exit status.
int run_serve(const ServeOptions& o);

// The web/ folder of the source tree this build came from.
std::string default_web_dir();

// Reads a token file: the first line, trimmed; throws std::runtime_error if missing or empty.
std::string read_token_file(const std::string& path);

}  // namespace regimemap::server
