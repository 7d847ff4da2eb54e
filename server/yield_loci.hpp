// POST/GET /api/v1/yieldloci: a powder shear tester's yield loci (issue 33 §2). A tester's text
// export is evaluated at once (calibrate/yield_locus.hpp, as `yieldlocus --export`); a simulated
// test runs as its own process, `regimemap yieldlocus --simulate` with the request's settings as
// its flags, in <dir>/<id>/ (request.json, progress.json, result.json when done; see
// server/study_processes.hpp). The request is parsed, planned and costed by the command's own
// code (cli/yieldlocus_simulate.hpp) before the process starts, so what the server accepts is
// what the command runs.
#pragma once
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>

#include "server/study_processes.hpp"

namespace regimemap::server {

class YieldLoci {
 public:
  YieldLoci(std::filesystem::path dir, std::string exe, int max_running, double max_run_cpu_hours,
            std::string engine_version);
  void reap() { processes_.reap(); }

  // {"export": text} -> 200 {levels: [...]}; {"simulate": {...}} -> 202 {id, status, cost,
  // links}. ApiError 400 naming the field (export's line), 422 over the cost limit, 503 busy.
  std::pair<int, nlohmann::json> post(const nlohmann::json& body);
  // {id, status: running|done|failed|interrupted, request, progress, result (done), error}
  std::optional<nlohmann::json> status(const std::string& id) { return processes_.status(id); }

  // The request body's OpenAPI schema, from the settings' table and the run parameters'.
  static nlohmann::json simulate_openapi();

 private:
  StudyProcesses processes_;
  double max_run_cpu_hours_;
  std::string engine_version_;
};

}  // namespace regimemap::server
