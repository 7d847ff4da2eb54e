// Runs through a regimemap server's queue instead of in this process: the client side of
// POST /api/v1/runs. A calibration (`regimemap calibrate --server URL`, and every calibration the
// server starts) hands its batches here, so the server's workers, local, remote or Slurm tasks,
// run them at calibration priority, and the server's cache answers what was run before.
#pragma once
#include <string>

#include "batch/run_batch.hpp"

namespace regimemap::worker {

struct ServiceRunsOptions {
  std::string server;                    // "http://host:port"
  std::string token;                     // bearer token; empty: none
  std::string priority = "calibration";  // map | calibration | point
  double poll_seconds = 0.25;            // the first wait for unfinished runs; grows by 1.5x to...
  double max_poll_seconds = 2.0;         // ...at most this while nothing finishes
  // A server that never answered is an error at once. One that answered may restart (the queue
  // is on disk and keeps the runs); it is given up on after this long without an answer.
  double unreachable_seconds = 300;
};

// A batch::RunElsewhere that submits the runs, follows them to the end and reports each one's
// summary as it finishes. It refuses (std::runtime_error) a server of another engine version: its
// results would be other runs than the ones named by this build's keys. A run the queue cancelled
// (a map that shared it was deleted) is asked for again; one that failed for good comes back as a
// failed summary with the queue's reason.
batch::RunElsewhere service_runs(ServiceRunsOptions options);

}  // namespace regimemap::worker
