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
  // process; returns {id, status, links}.
  nlohmann::json start(const nlohmann::json& body);
  // {id, status: running|done|failed|interrupted, progress, report (when done), error}
  std::optional<nlohmann::json> status(const std::string& id);

 private:
  StudyProcesses processes_;
  std::string service_url_, service_token_;  // guarded by mu_
  std::mutex mu_;
};

}  // namespace regimemap::server
