// The service tests' fixture: a real `regimemap serve` process on a temporary directory (its
// SQLite file, results and log), worker processes of its own, and HTTP and SQL helpers.
// Included by test_service.cpp and test_slurm.cpp.
#pragma once
#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sqlite3.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <set>
#include <sstream>
#include <thread>

#include "engine/run.hpp"
#include "io/run_file.hpp"
#include "io/summary_json.hpp"
#include "schema/canonical.hpp"
#include "server/requests.hpp"
#include "worker/http_client.hpp"

extern char** environ;

namespace fs = std::filesystem;
using nlohmann::json;
using regimemap::worker::HttpClient;
using regimemap::worker::HttpResponse;
using regimemap::worker::parse_url;
using namespace std::chrono_literals;

namespace service_fixture {

// The regimes a classified point may report (regime::regime_name, not failed).
inline const std::set<std::string> kRegimes = {"elastic_quasistatic", "elastic_inertial",
                                               "inertial_collisional", "inertial_noncollisional",
                                               "uncertain"};

// Orphaned workers of a killed server are re-parented to this process, which reaps them.
inline const bool kSubreaper = [] {
  prctl(PR_SET_CHILD_SUBREAPER, 1);
  return true;
}();

inline void reap_orphans() {
  while (waitpid(-1, nullptr, WNOHANG) > 0) {
  }
}

inline bool process_alive(pid_t pid) {
  reap_orphans();
  std::ifstream f("/proc/" + std::to_string(pid) + "/stat");
  std::string line;
  if (!std::getline(f, line)) return false;
  const auto close = line.rfind(')');
  return close != std::string::npos && close + 2 < line.size() && line[close + 2] != 'Z';
}

inline std::vector<pid_t> children_of(pid_t parent) {
  std::vector<pid_t> out;
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string name = e.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream f(e.path() / "stat");
    std::string line;
    if (!std::getline(f, line)) continue;
    const auto close = line.rfind(')');
    if (close == std::string::npos) continue;
    std::istringstream rest(line.substr(close + 2));
    char state;
    int ppid;
    rest >> state >> ppid;
    if (ppid == parent && state != 'Z') out.push_back(std::stoi(name));
  }
  return out;
}

inline bool eventually(const std::function<bool()>& f, double seconds) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (f()) return true;
    std::this_thread::sleep_for(50ms);
  }
  return f();
}

// One replica (the service's default is 2: EndToEnd and the map tests without "replicas" use it).
inline json tiny_point(double nu, double kstar = 1000, double max_strain = 2) {
  return {
      {"mode", "volume"}, {"nu", nu},         {"kstar", kstar},           {"mu", 0.5},
      {"eps", 0.7},       {"particles", 100}, {"max_strain", max_strain}, {"growth_strain", 0.5},
      {"min_blocks", 4},  {"replicas", 1}};
}

// A measured-data file of two rows of a soft material, for calibrations that only need to run.
inline std::string two_row_calibration_csv() {
  return "material.name,soft\nmaterial.diameter_m,0.001\nmaterial.density_kg_m3,1000\n"
         "material.exponent,1\nmaterial.k_n,1\nmaterial.mu,0.5\nmaterial.eps,0.7\n"
         "mode,nu,shear_rate_s,tau_yy_pa,tau_yy_u_pa,tau_xy_pa,tau_xy_u_pa\n"
         "volume,0.59,10,0.2,0.01,0.07,0.004\nvolume,0.62,10,1.0,0.05,0.35,0.02\n";
}

// The first column of the first row of a query, read on a connection of its own (-1 / "" when
// there is none).
template <class T>
T sql_value(const fs::path& db, const std::string& sql, T none) {
  sqlite3* d = nullptr;
  if (sqlite3_open_v2(db.c_str(), &d, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) return none;
  sqlite3_busy_timeout(d, 5000);
  sqlite3_stmt* s = nullptr;
  T v = none;
  if (sqlite3_prepare_v2(d, sql.c_str(), -1, &s, nullptr) == SQLITE_OK &&
      sqlite3_step(s) == SQLITE_ROW) {
    if constexpr (std::is_same_v<T, std::string>) {
      const unsigned char* t = sqlite3_column_text(s, 0);
      v = t ? reinterpret_cast<const char*>(t) : "";
    } else {
      v = sqlite3_column_int64(s, 0);
    }
  }
  sqlite3_finalize(s);
  sqlite3_close(d);
  return v;
}
inline long long sql_int(const fs::path& db, const std::string& sql) {
  return sql_value<long long>(db, sql, -1);
}
inline std::string sql_text(const fs::path& db, const std::string& sql) {
  return sql_value<std::string>(db, sql, "");
}

inline std::string read_text(const fs::path& p) {
  std::ifstream f(p);
  std::ostringstream o;
  o << f.rdbuf();
  return o.str();
}

// One `regimemap serve` process in its own folder.
// argv and envp for posix_spawn: args, and this process's environment plus env.
struct ExecArgs {
  std::vector<std::string> args, envs;
  std::vector<char*> argv, envp;
  ExecArgs(std::vector<std::string> a, const std::vector<std::string>& env) : args(std::move(a)) {
    for (char** e = environ; *e; ++e) envs.emplace_back(*e);
    envs.insert(envs.end(), env.begin(), env.end());
    for (auto& x : args) argv.push_back(x.data());
    argv.push_back(nullptr);
    for (auto& x : envs) envp.push_back(x.data());
    envp.push_back(nullptr);
  }
};

// A map of 2 x count tiny runs.
inline json tiny_map(const std::vector<double>& nu = {0.5, 0.55}, int kstar_count = 2) {
  return {{"mode", "volume"},
          {"nu", nu},
          {"kstar", {{"min", 1000}, {"max", 10000}, {"count", kstar_count}}},
          {"mu", 0.5},
          {"eps", 0.7},
          {"particles", 100},
          {"max_strain", 2},
          {"growth_strain", 0.5},
          {"min_blocks", 4},
          {"replicas", 1}};
}

class Server {
 public:
  explicit Server(const std::string& name) {
    dir_ =
        fs::temp_directory_path() / ("regimemap-service-" + std::to_string(getpid()) + "-" + name);
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "web");
  }
  ~Server() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    if (out_ >= 0) close(out_);
    for (pid_t w : old_workers_) kill(w, SIGKILL);
    reap_orphans();
    if (!::testing::Test::HasFailure()) {
      std::error_code ec;
      fs::remove_all(dir_, ec);
    } else {
      std::fprintf(stderr, "server log (%s):\n%s\n", log().c_str(), read_text(log()).c_str());
    }
  }

  void start(const std::vector<std::string>& extra, const std::vector<std::string>& env = {}) {
    std::vector<std::string> args = {
        REGIMEMAP_EXE,      "serve",     "--port",           "0",     "--db",
        db().string(),      "--results", results().string(), "--web", (dir_ / "web").string(),
        "--shutdown-grace", "5"};
    args.insert(args.end(), extra.begin(), extra.end());
    ExecArgs ex(args, env);
    std::vector<char*>&argv = ex.argv, &envp = ex.envp;
    int fds[2];
    ASSERT_EQ(pipe(fds), 0);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, fds[1], 1);
    posix_spawn_file_actions_addclose(&fa, fds[0]);
    posix_spawn_file_actions_addclose(&fa, fds[1]);
    posix_spawn_file_actions_addopen(&fa, 2, log().c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    const int rc = posix_spawn(&pid_, argv[0], &fa, nullptr, argv.data(), envp.data());
    posix_spawn_file_actions_destroy(&fa);
    close(fds[1]);
    ASSERT_EQ(rc, 0) << "cannot start " << REGIMEMAP_EXE;
    out_ = fds[0];
    // wait for "listening on http://127.0.0.1:PORT"
    std::string text;
    const auto end = std::chrono::steady_clock::now() + 30s;
    while (text.find('\n') == std::string::npos && std::chrono::steady_clock::now() < end) {
      pollfd p{out_, POLLIN, 0};
      if (poll(&p, 1, 100) > 0) {
        char buf[512];
        const ssize_t n = read(out_, buf, sizeof buf);
        if (n <= 0) break;
        text.append(buf, static_cast<std::size_t>(n));
      }
    }
    const auto at = text.find("http://127.0.0.1:");
    ASSERT_NE(at, std::string::npos) << "server did not start: " << text << read_text(log());
    port_ = std::stoi(text.substr(at + 17));
    url_ = "http://127.0.0.1:" + std::to_string(port_);
  }

  pid_t pid() const { return pid_; }
  int port() const { return port_; }

  // SIGTERM and wait; returns the exit status (or -1 if it had to be killed).
  int stop(double seconds = 20) {
    if (pid_ <= 0) return -1;
    kill(pid_, SIGTERM);
    int st = 0;
    const bool exited = eventually([&] { return waitpid(pid_, &st, WNOHANG) == pid_; }, seconds);
    if (!exited) {
      kill(pid_, SIGKILL);
      waitpid(pid_, &st, 0);
    }
    pid_ = -1;
    close(out_);
    out_ = -1;
    return exited && WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  }

  void kill9() {
    old_workers_ = workers();
    kill(pid_, SIGKILL);
    waitpid(pid_, nullptr, 0);
    pid_ = -1;
    close(out_);
    out_ = -1;
  }

  std::vector<pid_t> workers() const { return pid_ > 0 ? children_of(pid_) : old_workers_; }
  const std::vector<pid_t>& old_workers() const { return old_workers_; }
  bool running() {
    int st;
    return pid_ > 0 && waitpid(pid_, &st, WNOHANG) == 0;
  }
  HttpClient client(const std::string& token = "") const {
    return HttpClient(parse_url(url_), token, 10s);
  }
  fs::path dir() const { return dir_; }
  fs::path db() const { return dir_ / "db.sqlite"; }
  fs::path results() const { return dir_ / "runs"; }
  fs::path log() const { return dir_ / "server.log"; }
  const std::string& url() const { return url_; }

 private:
  fs::path dir_;
  pid_t pid_ = -1;
  int out_ = -1;
  int port_ = 0;
  std::string url_;
  std::vector<pid_t> old_workers_;
};

// kB of a /proc/PID/status field (VmRSS, VmHWM)
inline long proc_status_kb(pid_t pid, const std::string& field) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind(field + ":", 0) == 0) return std::stol(line.substr(field.size() + 1));
  return -1;
}

// A plain TCP connection to the server on loopback (blocking, with a receive timeout): for
// what HttpClient would never send.
inline int tcp_connect(int port, bool blocking = true) {
  const int fd = socket(AF_INET, SOCK_STREAM | (blocking ? 0 : SOCK_NONBLOCK), 0);
  if (fd < 0) return -1;
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<unsigned short>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  timeval tv{5, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 && errno != EINPROGRESS) {
    close(fd);
    return -1;
  }
  return fd;
}

// Everything the server sends until it closes the connection (or the receive timeout).
inline std::string read_until_closed(int fd) {
  std::string all;
  char buf[4096];
  for (;;) {
    const ssize_t n = recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    all.append(buf, static_cast<std::size_t>(n));
  }
  return all;
}

// A leased run's result as a worker makes it: the run at the lease's parameters, the bytes of
// its HDF5 file and its summary.
struct RealResult {
  std::string h5;
  json summary;
};
inline RealResult real_result(const json& lease, const fs::path& dir) {
  namespace rm = regimemap;
  const rm::engine::RunParams p = rm::schema::params_from_json(lease["params"]);
  const rm::engine::RunResult res = rm::engine::run_point(p);
  const std::string key = lease["key"];
  const json summary = rm::io::summary_to_json(res.summary, key);
  const fs::path f = dir / (key + ".h5");
  rm::io::write_run_file(f.string(), res, summary.dump(), rm::schema::canonical_params_string(p));
  return {read_text(f), summary};
}

inline json get_json(HttpClient& c, const std::string& target) {
  const HttpResponse r = c.get(target);
  EXPECT_EQ(r.status, 200) << target << ": " << r.body;
  return r.json();
}

// Polls GET target until its "status" is one of the given ones.
inline json wait_status(HttpClient& c, const std::string& target, std::set<std::string> want,
                        double seconds) {
  json j;
  eventually(
      [&] {
        j = c.get(target).json();
        return j.is_object() && want.count(j.value("status", ""));
      },
      seconds);
  return j;
}

// A worker process of its own (not the server's supervised ones), stderr to log.
inline pid_t start_worker(const Server& s, const fs::path& log,
                          const std::vector<std::string>& extra,
                          const std::vector<std::string>& env = {}) {
  std::vector<std::string> args = {REGIMEMAP_EXE, "worker",     "--server",
                                   s.url(),       "--max-poll", "0.2"};
  args.insert(args.end(), extra.begin(), extra.end());
  ExecArgs ex(args, env);
  std::vector<char*>&argv = ex.argv, &envp = ex.envp;
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&fa);
  return rc == 0 ? pid : -1;
}

// Kills the worker processes it holds when the test ends, however it ends.
struct Killer {
  std::vector<pid_t> pids;
  ~Killer() {
    for (pid_t p : pids)
      if (p > 0 && kill(p, SIGKILL) == 0) waitpid(p, nullptr, 0);
  }
};

}  // namespace service_fixture

using namespace service_fixture;
