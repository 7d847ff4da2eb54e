// POST/GET /api/v1/calibrations: each calibration runs as its own OS process (`regimemap
// calibrate`, this executable) in a directory of its own, <dir>/<id>/, holding the data,
// progress.json while it runs and report.json when done. The process is a client of this
// server: it sends its runs to the queue (`--server`, POST /api/v1/runs) at calibration
// priority, so the server's workers, local, remote or Slurm tasks, run them and its cache
// answers the ones run before. A crash of the calibration or a restart of the server loses
// nothing: the directory says what happened, the queue keeps the runs, and a resubmitted
// calibration finds them done. (Without set_service, before the server listens, the process
// runs its runs itself, `jobs` at a time, with a cache in its directory.)
// The process, its directory and its status are server/study_processes.hpp's.
#pragma once
#include <filesystem>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "server/study_processes.hpp"

namespace regimemap::server {

class Calibrations {
 public:
  explicit Calibrations(std::filesystem::path dir, std::string exe = "/proc/self/exe",
                        int max_running = 2);
  // (destroying it stops running calibrations: SIGTERM)
  void reap() { processes_.reap(); }  // collects finished processes; the server calls it often
  // Where calibrations send their runs: this server's URL and bearer token.
  void set_service(std::string url, std::string token);

  // Validates the request (throws ApiError naming the field), writes the data and starts the
  // process; returns {id, status, budget, cost, links}. estimate_only: validates and returns
  // {estimate: true, budget, cost} and starts nothing (POST ...?estimate=1).
  nlohmann::json start(const nlohmann::json& body, bool estimate_only = false);
  // {id, status: running|done|failed|interrupted|cancelled, progress, report (when done), error,
  // reason (failed, interrupted, cancelled)}
  std::optional<nlohmann::json> status(const std::string& id);

  // The process sends its runs to <server>/api/v1/calibrations/<id>/api/v1/runs (its --server
  // is this server's URL with that prefix), so the server knows which runs are whose.
  // accepting: the calibration runs and has not been cancelled (its runs are taken).
  bool accepting(const std::string& id) { return processes_.running(id); }
  // Adds keys to the calibration's runs (<dir>/<id>/runs.keys, one per line, each once).
  void record_runs(const std::string& id, const std::vector<std::string>& keys);
  // Cancels a running calibration: ends its process (SIGTERM, then SIGKILL) and returns the
  // keys of the runs it sent, for the caller to cancel in the queue. nullopt: no such id;
  // status: what it was before ("running" when cancelled now).
  struct Cancelled {
    std::string status;
    std::vector<std::string> run_keys;
  };
  std::optional<Cancelled> cancel(const std::string& id);

 private:
  StudyProcesses processes_;
  std::string service_url_, service_token_;  // guarded by mu_
  std::mutex mu_;
};

}  // namespace regimemap::server
