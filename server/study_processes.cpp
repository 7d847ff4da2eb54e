#include "server/study_processes.hpp"

#include <signal.h>
#include <sys/wait.h>

#include <fstream>
#include <sstream>

#include "server/requests.hpp"

namespace regimemap::server {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

}  // namespace

StudyProcesses::StudyProcesses(fs::path dir, std::string exe, int max_running, StudyKind kind)
    : dir_(std::move(dir)),
      exe_(std::move(exe)),
      max_running_(max_running),
      kind_(std::move(kind)) {
  fs::create_directories(dir_);
}

void StudyProcesses::reap() {
  std::lock_guard<std::mutex> l(mu_);
  reap_locked();
}

void StudyProcesses::reap_locked() {
  for (auto it = running_.begin(); it != running_.end();) {
    int st = 0;
    if (waitpid(it->second, &st, WNOHANG) == it->second) {
      exit_codes_[it->first] = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
      it = running_.erase(it);
    } else {
      ++it;
    }
  }
}

StudyProcesses::~StudyProcesses() {
  std::lock_guard<std::mutex> l(mu_);
  for (auto& [id, pid] : running_) {
    kill(pid, SIGTERM);
    waitpid(pid, nullptr, 0);
  }
}

std::string StudyProcesses::start(const json& request,
                                  const std::function<ChildSpec(const fs::path&)>& make_child) {
  std::lock_guard<std::mutex> l(mu_);
  reap_locked();
  // each study is a process running simulations of its own or sending them to the queue: a
  // cap keeps a burst of requests from taking the machine from the map's workers
  if (static_cast<int>(running_.size()) >= max_running_)
    throw ApiError(503, "busy", "",
                   std::to_string(running_.size()) + " " + kind_.plural +
                       " are running, the most this server runs at once; retry when one has "
                       "finished");
  // ids continue after the highest on disk, so a restarted server never reuses one
  int next = 1;
  for (const auto& e : fs::directory_iterator(dir_)) {
    try {
      next = std::max(next, std::stoi(e.path().filename().string()) + 1);
    } catch (const std::exception&) {
    }
  }
  const std::string id = std::to_string(next);
  const fs::path d = dir_ / id;
  fs::create_directories(d);
  ChildSpec spec = make_child(d);
  std::ofstream(d / "request.json") << request.dump(2);
  spec.exe = exe_;
  if (!spec.argv.empty()) spec.argv[0] = exe_;
  spec.stderr_path = (d / "stderr.log").string();
  if (spec.stdout_path.empty()) spec.stdout_path = (d / "stdout.log").string();
  const pid_t pid = spawn_child(spec);  // dies with the server (PR_SET_PDEATHSIG)
  if (pid < 0)
    throw ApiError(503, "unavailable", "", "could not start the " + kind_.singular + " process");
  running_[id] = pid;
  return id;
}

std::optional<json> StudyProcesses::status(const std::string& id) {
  if (id.empty() || id.find_first_not_of("0123456789") != std::string::npos) return std::nullopt;
  const fs::path d = dir_ / id;
  if (!fs::is_directory(d)) return std::nullopt;
  std::lock_guard<std::mutex> l(mu_);
  reap_locked();
  json j = {{"id", id}};
  if (fs::exists(d / "request.json"))
    j["request"] = json::parse(slurp(d / "request.json"), nullptr, false);
  if (fs::exists(d / "progress.json"))
    j["progress"] = json::parse(slurp(d / "progress.json"), nullptr, false);
  if (running_.count(id)) {
    j["status"] = "running";
  } else if (fs::exists(d / kind_.result_file)) {  // written whole (renamed into place)
    j["status"] = "done";
    j[kind_.result_key] = json::parse(slurp(d / kind_.result_file), nullptr, false);
  } else if (exit_codes_.count(id)) {
    j["status"] = "failed";
    std::string err = slurp(d / "stderr.log");
    if (err.size() > 2000) err = err.substr(err.size() - 2000);
    j["error"] = err;
    j["exit_code"] = exit_codes_[id];
  } else {
    j["status"] = "interrupted";  // started by an earlier server that stopped before it ended
  }
  return j;
}

}  // namespace regimemap::server
