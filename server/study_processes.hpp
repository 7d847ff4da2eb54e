// A study that runs as its own OS process of this executable (`regimemap calibrate`,
// `regimemap yieldlocus --simulate`) in a directory of its own, <dir>/<id>/: its request and
// inputs written before it starts, its progress file while it runs, its result file when done.
// The directory is the record, not this object: a server restarted after a crash finds the
// finished results there, and a study whose process died with the old server reads as
// interrupted. Used by server/calibrations.cpp and server/yield_loci.cpp.
#pragma once
#include <sys/types.h>

#include <filesystem>
#include <functional>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "server/spawn.hpp"

namespace regimemap::server {

struct StudyKind {
  std::string singular, plural;  // "calibration", "calibrations": the messages' words
  std::string result_file;       // in the study's directory when it is done ("report.json")
  std::string result_key;        // its key in the status ("report")
};

class StudyProcesses {
 public:
  StudyProcesses(std::filesystem::path dir, std::string exe, int max_running, StudyKind kind);
  ~StudyProcesses();  // stops the running studies (SIGTERM) and waits for them
  void reap();        // collects finished processes (no zombies)

  // Refuses (ApiError 503) when max_running run already; else makes <dir>/<next id>/, writes
  // `request` there as request.json, asks make_child for the process (it writes the study's
  // inputs into the directory it is given; stderr goes to stderr.log) and starts it. The id.
  std::string start(const nlohmann::json& request,
                    const std::function<ChildSpec(const std::filesystem::path&)>& make_child);
  // {id, request, progress, status: running|done|failed|interrupted|cancelled, <result_key>
  // (done), error (stderr's tail), exit_code and reason (failed: the last line of stderr, or the
  // signal that ended the process), reason (interrupted, cancelled)}; nullopt for an id with no
  // directory.
  std::optional<nlohmann::json> status(const std::string& id);
  // Ends a running study: records the cancellation in its directory (so the status says
  // cancelled, also after a restart), sends SIGTERM, and SIGKILL after `grace_ms` if it has not
  // ended, and collects it. Returns the status before: "running" when it was cancelled now, or
  // done|failed|interrupted|cancelled (nothing done); nullopt for an unknown id.
  std::optional<std::string> cancel(const std::string& id, int grace_ms = 3000);
  // True while the study runs and has not been cancelled.
  bool running(const std::string& id);
  const std::filesystem::path& dir() const { return dir_; }
  const StudyKind& kind() const { return kind_; }

 private:
  std::filesystem::path dir_;
  std::string exe_;
  int max_running_;
  StudyKind kind_;
  std::mutex mu_;
  std::map<std::string, pid_t> running_;  // id -> process
  std::map<std::string, int> exit_codes_;
  void reap_locked();
};

}  // namespace regimemap::server
