#include "server/study_processes.hpp"

#include <signal.h>
#include <sys/wait.h>

#include <chrono>
#include <cstring>
#include <fstream>
#include <sstream>
#include <thread>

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

// Why a study's process failed, in one line: the last line it wrote to stderr, or what ended it.
std::string failure_reason(const std::string& err, int exit_code) {
  std::string last;
  std::istringstream in(err);
  for (std::string line; std::getline(in, line);)
    if (line.find_first_not_of(" \t\r") != std::string::npos) last = line;
  if (exit_code > 128) {
    const int sig = exit_code - 128;
    const char* name = strsignal(sig);
    std::string why = "the process was killed by signal " + std::to_string(sig) + " (" +
                      (name ? name : "unknown") + ")";
    if (sig == SIGKILL) why += ": out of memory, or killed by hand";
    return last.empty() ? why : why + "; its last message: " + last;
  }
  if (!last.empty()) return last;
  return "the process exited with status " + std::to_string(exit_code) + " without a message";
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
  const bool cancelled = fs::exists(d / "cancelled");
  if (fs::exists(d / "request.json"))
    j["request"] = json::parse(slurp(d / "request.json"), nullptr, false);
  if (fs::exists(d / "progress.json"))
    j["progress"] = json::parse(slurp(d / "progress.json"), nullptr, false);
  if (running_.count(id) && !cancelled) {
    j["status"] = "running";
  } else if (cancelled) {
    j["status"] = "cancelled";
    j["reason"] = slurp(d / "cancelled");
  } else if (fs::exists(d / kind_.result_file)) {  // written whole (renamed into place)
    j["status"] = "done";
    j[kind_.result_key] = json::parse(slurp(d / kind_.result_file), nullptr, false);
  } else if (exit_codes_.count(id)) {
    j["status"] = "failed";
    std::string err = slurp(d / "stderr.log");
    if (err.size() > 2000) err = err.substr(err.size() - 2000);
    j["error"] = err;
    j["exit_code"] = exit_codes_[id];
    j["reason"] = failure_reason(err, exit_codes_[id]);
  } else {
    j["status"] = "interrupted";  // started by an earlier server that stopped before it ended
    j["reason"] = "the server that started this " + kind_.singular +
                  " stopped before it ended; submit it again (its finished runs are cached)";
  }
  return j;
}

bool StudyProcesses::running(const std::string& id) {
  std::lock_guard<std::mutex> l(mu_);
  reap_locked();
  return running_.count(id) && !fs::exists(dir_ / id / "cancelled");
}

std::optional<std::string> StudyProcesses::cancel(const std::string& id, int grace_ms) {
  const std::optional<json> before = status(id);
  if (!before) return std::nullopt;
  const std::string was = before->value("status", "");
  if (was != "running") return was;
  std::lock_guard<std::mutex> l(mu_);
  const auto it = running_.find(id);
  if (it == running_.end()) return std::string("done");  // it ended meanwhile
  const pid_t pid = it->second;
  std::ofstream(dir_ / id / "cancelled") << "cancelled on request (DELETE) while it ran";
  kill(pid, SIGTERM);
  int st = 0;
  bool gone = false;
  for (int waited = 0; waited < grace_ms && !gone; waited += 20) {
    gone = waitpid(pid, &st, WNOHANG) == pid;
    if (!gone) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (!gone) {
    kill(pid, SIGKILL);
    waitpid(pid, &st, 0);
  }
  exit_codes_[id] = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  running_.erase(it);
  return was;
}

}  // namespace regimemap::server
