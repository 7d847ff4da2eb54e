// regimemap worker: leases runs from a regimemap server over HTTP and runs them.
#include <memory>

#include "cli/commands.hpp"
#include "worker/worker.hpp"

namespace regimemap::cli {

void add_worker_command(CLI::App& app) {
  auto o = std::make_shared<worker::WorkerOptions>();
  CLI::App* c = app.add_subcommand(
      "worker", "lease runs from a regimemap server, run them, upload the results");
  c->add_option("--server", o->server, "server URL, e.g. http://127.0.0.1:8080")->required();
  c->add_option("--token", o->token, "bearer token (default: $REGIMEMAP_TOKEN)");
  c->add_flag("--once", o->once, "do one run (none if the queue is empty), then exit");
  c->add_option("--id", o->id, "worker id shown in leases (default host:pid)");
  c->add_option("--threads", o->threads, "engine threads (default 1)")->check(CLI::Range(1, 1024));
  c->add_option("--scratch", o->scratch, "folder for run files before upload (default: $TMPDIR)");
  c->add_option("--max-poll", o->max_poll_seconds,
                "longest wait between lease attempts when the queue is empty (default 2 s)")
      ->check(CLI::Range(0.05, 600.0));
  c->add_option("--checkpoint-every", o->checkpoint_seconds,
                "upload a running run's checkpoint this often, in seconds of wall time (default "
                "300; 0: never); a run leased with a checkpoint resumes from it")
      ->check(CLI::Range(0.0, 1e7));
  c->callback([o]() {
    const int rc = worker::run_worker(*o);
    if (rc != 0) throw CLI::RuntimeError(rc);
  });
}

}  // namespace regimemap::cli
