// regimemap serve: the HTTP server with its SQLite queue and cache and its local workers.
#include <memory>

#include "cli/commands.hpp"
#include "server/serve.hpp"

namespace regimemap::cli {

void add_serve_command(CLI::App& app) {
  auto o = std::make_shared<server::ServeOptions>();
  CLI::App* c = app.add_subcommand(
      "serve", "HTTP server: queue and cache regime-map runs, run them in worker processes");
  // the last of a repeated option wins: scripts/run.sh passes defaults that its arguments
  // override (scripts/run.sh --port 9000)
  c->option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  c->add_option("--host", o->host, "address to bind (default 127.0.0.1: loopback only)");
  c->add_option("--port", o->port, "TCP port; 0 picks a free one (default 8080)")
      ->check(CLI::Range(0, 65535));
  c->add_option("--db", o->db, "SQLite database (default data/regimemap.sqlite)");
  c->add_option("--results", o->results, "folder for HDF5 run files (default data/runs)");
  c->add_option("--workers", o->workers, "local worker processes (default: one per core)")
      ->check(CLI::Range(0, 1024));
  c->add_option("--token-file", o->token_file,
                "file holding the bearer token that write and worker endpoints then require");
  c->add_option("--web", o->web, "folder served at / (default: the source tree's web/)");
  c->add_option("--lease-seconds", o->lease_seconds,
                "lease length; a worker silent this long loses its run (default 30)")
      ->check(CLI::Range(0.2, 86400.0));
  c->add_option("--retry-backoff", o->retry_backoff_seconds,
                "seconds before the first retry of a failed run, doubling after (default 5)")
      ->check(CLI::Range(0.0, 86400.0));
  c->add_option("--threads", o->threads, "network threads (default 2)")->check(CLI::Range(1, 64));
  c->add_option("--worker-threads", o->worker_threads, "engine threads per worker (default 1)")
      ->check(CLI::Range(1, 1024));
  c->add_option("--worker-checkpoint-every", o->worker_checkpoint_seconds,
                "local workers save and upload a running run's checkpoint this often, in seconds "
                "of wall time (default 300; 0: never)")
      ->check(CLI::Range(0.0, 1e7));
  c->add_flag("--slurm", o->slurm,
              "submit Slurm job arrays of `regimemap worker --once` tasks while runs are queued");
  c->add_option("--slurm-partition", o->slurm_partition, "sbatch --partition (default: none)");
  c->add_option("--slurm-max-jobs", o->slurm_max_jobs,
                "tasks pending or running at once (default 16)")
      ->check(CLI::Range(1, 100000));
  c->add_option("--slurm-time", o->slurm_time, "sbatch --time of each task (default 04:00:00)");
  c->add_option("--slurm-cpus", o->slurm_cpus,
                "sbatch --cpus-per-task, the worker's engine threads (default 1)")
      ->check(CLI::Range(1, 1024));
  c->add_option("--slurm-extra", o->slurm_extra, "more sbatch options, e.g. \"--account=A\"");
  c->add_option("--slurm-server-url", o->slurm_server_url,
                "the URL tasks reach this server at (default: the address it listens on)");
  c->add_option("--slurm-poll", o->slurm_poll_seconds, "seconds between squeue passes (default 2)")
      ->check(CLI::Range(0.2, 3600.0));
  c->add_option("--max-body-kib", o->max_body_kib, "largest JSON request body (default 64)")
      ->check(CLI::Range(1, 1 << 20));
  c->add_option("--max-upload-mib", o->max_upload_mib, "largest run file upload (default 1024)")
      ->check(CLI::Range(1, 1 << 20));
  c->add_option("--max-connections", o->max_connections,
                "HTTP connections served at once; beyond, 503 and close (default: the descriptor "
                "limit less 256, at most 16384)")
      ->check(CLI::Range(16, 1 << 20));
  c->add_option("--read-timeout", o->read_timeout_seconds,
                "seconds a request's header may take, and the longest gap between two pieces "
                "of a body or a response (a slow upload or download goes on while it moves at "
                "least 8 KiB/s on average)")
      ->capture_default_str()
      ->check(CLI::Range(0.1, 3600.0));
  c->add_option("--allowed-host", o->allowed_hosts,
                "a name clients may reach the server by, besides its addresses, localhost and "
                "this host's name (repeatable; \"*\": any name); other Host headers get 403 "
                "(DNS rebinding)");
  c->add_option("--max-run-cpu-hours", o->max_run_cpu_hours,
                "refuse a run whose estimated cost (up to its strain limit, at this build's "
                "measured ns per particle-step) is over this many CPU-hours (422 naming cost)")
      ->capture_default_str()
      ->check(CLI::Range(1e-6, 1e9));
  c->add_option("--max-calibrations", o->max_calibrations,
                "calibration processes run at once; beyond, 503 (default 2)")
      ->check(CLI::Range(1, 64));
  c->add_option("--max-yieldloci", o->max_yieldloci,
                "simulated yield-locus processes run at once; beyond, 503 (default 2)")
      ->check(CLI::Range(1, 64));
  c->add_option("--shutdown-grace", o->shutdown_grace_seconds,
                "seconds workers get to stop on SIGTERM before SIGKILL (default 10)")
      ->check(CLI::Range(0.0, 3600.0));
  c->callback([o]() {
    const int rc = server::run_serve(*o);
    if (rc != 0) throw CLI::RuntimeError(rc);
  });
}

}  // namespace regimemap::cli
