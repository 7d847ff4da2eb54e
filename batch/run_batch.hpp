// Runs the runs a classification or map needs, J at a time on a thread pool (each run with its
// own thread count, normally 1), reusing a local cache directory of run summaries:
// <cache>/<key>.json with key = schema::run_key(params, engine_version), the same key the server's
// cache uses. Finished runs are cached, failed ones too (the engine is deterministic, so a rerun
// fails the same way) unless they were cancelled or the engine threw.
// Batch execution has a layer of its own (batch/, library regimemap_batch): the regime layer's
// maps, the rheology sweeps, calibrations and the worker's service_runs all hand their runs here,
// and the classifier and map assembly in regimemap_regime stay pure.
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "engine/run.hpp"

namespace regimemap::batch {

struct BatchProgress {
  std::size_t done = 0, total = 0;  // distinct runs
  std::size_t executed = 0, cached = 0, failed = 0;
  double elapsed_seconds = 0;
  double eta_seconds = -1;    // < 0 until estimable
  bool run_finished = false;  // this report follows a finished (or cache-read) run
};

using Runner = std::function<engine::RunSummary(const engine::RunParams&, const engine::RunHooks&)>;

// Runs the runs somewhere else: the service's queue, so its workers (local, remote, Slurm) run
// them and its cache serves them (worker/service_runs.hpp). Given the runs the local cache did
// not have, it calls finished(i, summary, from_cache) once for each run i as it ends, before it
// returns (calls serialised; from_cache: it was done there before it was asked for); it throws
// when they cannot be had (the service gone for good, or running another engine version).
// A failed run from there is not kept in the local cache: its failure may be the queue's
// (workers that died), not the run's.
using FinishedRun = std::function<void(std::size_t, const engine::RunSummary&, bool)>;
using RunElsewhere = std::function<void(const std::vector<engine::RunParams>&, const FinishedRun&)>;

struct BatchOptions {
  std::string cache_dir;  // empty: no cache
  int jobs = 1;           // concurrent runs
  // Called after every finished run and about twice a second while runs progress; calls are
  // serialised (never concurrent) but come from the worker threads.
  std::function<void(const BatchProgress&)> progress;
  Runner runner;           // empty: engine::run_point
  RunElsewhere elsewhere;  // set: the runs go there, not to this process (jobs, runner unused)
};

struct BatchResult {
  std::vector<engine::RunSummary> summaries;  // one per requested run, in order
  std::vector<std::string> keys;
  std::size_t distinct = 0, executed = 0, cached = 0, failed = 0;
  double wall_seconds = 0;
};

// Throws engine::ParamError for an invalid run (all are validated before any starts) and
// std::runtime_error when the cache directory cannot be created.
BatchResult run_batch(const std::vector<engine::RunParams>& runs, const BatchOptions& options);

// The cache file of a key, and reading one (nullopt-like: false when absent or unreadable).
std::string cache_path(const std::string& cache_dir, const std::string& key);
bool read_cached(const std::string& cache_dir, const std::string& key, engine::RunSummary& out);

}  // namespace regimemap::batch
