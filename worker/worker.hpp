// `regimemap worker`: leases runs from a regimemap server over HTTP, runs the engine, heartbeats
// progress, uploads the summary JSON and the HDF5 run file, reports failures with their reason.
// It never opens the SQLite database, so it can run on any machine that reaches the server.
#pragma once
#include <string>

namespace regimemap::worker {

struct WorkerOptions {
  std::string server;             // http://host:port
  std::string token;              // bearer token; default: $REGIMEMAP_TOKEN
  bool once = false;              // one run (or none if the queue is empty), then exit
  std::string id;                 // lease owner; default host:pid
  int threads = 1;                // engine (OpenMP) threads
  std::string scratch;            // where run files are written before upload; default: $TMPDIR
  double max_poll_seconds = 2.0;  // longest wait between lease attempts when idle
  // A running run's checkpoint is uploaded this often (wall time; 0: never); a worker that
  // leases a run with a checkpoint resumes from it.
  double checkpoint_seconds = 300;
};

// Returns the exit status: 0 after SIGTERM/SIGINT or --once, 1 on a configuration error
// (bad URL, refused token, engine version the server does not queue).
int run_worker(const WorkerOptions& o);

}  // namespace regimemap::worker
