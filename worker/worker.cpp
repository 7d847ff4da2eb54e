#include "worker/worker.hpp"

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <condition_variable>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>

#include "engine/run.hpp"
#include "io/checkpoint.hpp"
#include "io/run_file.hpp"
#include "io/summary_json.hpp"
#include "schema/canonical.hpp"
#include "worker/http_client.hpp"

namespace regimemap::worker {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace std::chrono_literals;

namespace {

std::atomic<bool> g_stop{false};

extern "C" void on_stop_signal(int) {
  g_stop.store(true);
}

void install_signals() {
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  signal(SIGPIPE, SIG_IGN);
}

// Sleeps up to d, waking early on SIGTERM/SIGINT.
void nap(std::chrono::milliseconds d) {
  const auto end = std::chrono::steady_clock::now() + d;
  while (!g_stop && std::chrono::steady_clock::now() < end) std::this_thread::sleep_for(20ms);
}

std::string short_key(const std::string& k) {
  return k.substr(0, 12);
}

void write_file(const fs::path& p, const std::string& bytes) {
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  f << bytes;
  f.close();
  if (!f) throw std::runtime_error("cannot write " + p.string());
}

std::string read_file(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  if (!f) throw std::runtime_error("cannot read " + p.string());
  std::ostringstream o;
  o << f.rdbuf();
  return o.str();
}

struct Leased {
  std::string key, token;
  std::string checkpoint;  // where the run's checkpoint can be fetched, if it has one
  json params;
  int attempt = 0;
  double lease_seconds = 30, heartbeat_seconds = 5;
};

class Worker {
 public:
  explicit Worker(const WorkerOptions& o)
      : o_(o), url_(parse_url(o.server)), client_(url_, token(), 30s) {
    id_ = o.id;
    if (id_.empty()) {
      char h[256] = {0};
      gethostname(h, sizeof h - 1);
      id_ = std::string(h) + ":" + std::to_string(getpid());
    }
    scratch_ = o.scratch.empty()
                   ? fs::temp_directory_path() / ("regimemap-worker-" + std::to_string(getpid()))
                   : fs::path(o.scratch);
    fs::create_directories(scratch_);
    if (const char* d = std::getenv("REGIMEMAP_TEST_PROGRESS_DELAY_MS")) delay_ms_ = std::atoi(d);
  }

  ~Worker() {
    std::error_code ec;
    if (o_.scratch.empty()) fs::remove_all(scratch_, ec);
  }

  int run() {
    auto idle = 100ms;
    auto down = 500ms;
    bool said_down = false;
    while (!g_stop) {
      HttpResponse r;
      try {
        r = client_.post("/api/v1/worker/lease",
                         {{"worker", id_}, {"engine_version", engine::engine_version()}});
        said_down = false;
        down = 500ms;
      } catch (const HttpError& e) {
        if (!said_down) log("server unreachable (%s); retrying", e.what());
        said_down = true;
        nap(down);
        down = std::min<std::chrono::milliseconds>(down * 2, 5s);
        continue;
      }
      if (r.status == 204) {
        if (o_.once) {
          log("no run to do");
          return 0;
        }
        nap(idle);
        idle = std::min<std::chrono::milliseconds>(
            idle * 2, std::chrono::milliseconds(static_cast<long>(o_.max_poll_seconds * 1000)));
        continue;
      }
      if (r.status == 401 || r.status == 409) {
        log("lease refused (%d): %s", r.status, r.body.c_str());
        return 1;
      }
      if (r.status != 200) {
        log("lease answered %d: %s", r.status, r.body.c_str());
        nap(1s);
        continue;
      }
      idle = 100ms;
      const json j = r.json();
      Leased l;
      try {
        l.key = j.at("key").get<std::string>();
        l.token = j.at("token").get<std::string>();
        l.params = j.at("params");
        l.attempt = j.value("attempt", 1);
        l.lease_seconds = j.value("lease_seconds", 30.0);
        l.heartbeat_seconds = j.value("heartbeat_seconds", 5.0);
        if (j.contains("checkpoint") && j["checkpoint"].is_string())
          l.checkpoint = j["checkpoint"].get<std::string>();
      } catch (const std::exception& e) {
        log("malformed lease answer: %s", e.what());
        nap(1s);
        continue;
      }
      work(l);
      if (o_.once) return 0;
    }
    return 0;
  }

 private:
  std::string token() const { return token_or_env(o_.token); }

  __attribute__((format(printf, 2, 3))) void log(const char* fmt, ...) {
    char msg[2048];
    va_list ap;
    va_start(ap, fmt);
    std::vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    std::fprintf(stderr, "regimemap worker %s: %s\n", id_.c_str(), msg);
  }

  // A request that survives short outages: transport errors are retried (1, 2, 4, 8 s).
  HttpResponse persistent(const std::function<HttpResponse(HttpClient&)>& f) {
    auto wait = 1s;
    for (int i = 0;; ++i) {
      try {
        return f(client_);
      } catch (const HttpError& e) {
        if (i >= 4 || g_stop) throw;
        log("%s; retrying", e.what());
        nap(wait);
        wait *= 2;
      }
    }
  }

  void report_failure(const Leased& l, const std::string& reason) {
    log("run %s failed: %s", short_key(l.key).c_str(), reason.c_str());
    try {
      auto r = persistent([&](HttpClient& c) {
        return c.post("/api/v1/worker/fail",
                      {{"key", l.key}, {"token", l.token}, {"reason", reason}});
      });
      if (r.status != 200) log("failure report answered %d: %s", r.status, r.body.c_str());
    } catch (const std::exception& e) {
      log("could not report the failure (%s); the lease will expire", e.what());
    }
  }

  void work(const Leased& l) {
    log("leased run %s (attempt %d)", short_key(l.key).c_str(), l.attempt);
    engine::RunParams p;
    try {
      p = schema::params_from_json(l.params);
    } catch (const std::exception& e) {
      report_failure(l, std::string("worker cannot read the run parameters: ") + e.what());
      return;
    }
    p.threads = o_.threads;
    const std::string version = engine::engine_version();
    if (schema::run_key(p, version) != l.key) {
      report_failure(l, "run key mismatch: worker engine " + version +
                            " computes another key for these parameters");
      return;
    }

    const std::vector<std::pair<std::string, std::string>> lease_header = {
        {"X-Lease-Token", l.token}};
    const std::string base = "/api/v1/worker/runs/" + l.key + "/";
    const fs::path checkpoint_file = scratch_ / (l.key + ".checkpoint.h5");
    std::optional<io::CheckpointFile> resume = fetch_checkpoint(l, checkpoint_file);

    // heartbeats run on their own thread so a long block cannot starve the lease
    std::mutex mu;
    std::condition_variable cv;
    bool finished = false;
    std::atomic<bool> lost{false};
    json progress = {{"phase", "leased"}, {"worker", id_}};
    json progress_extra = json::object();  // checkpoint facts, kept across progress updates
    if (resume) progress_extra["resumed_from_strain"] = resume->checkpoint.strain;
    std::thread hb([&]() {
      HttpClient c(url_, token(),
                   std::chrono::milliseconds(static_cast<long>(
                       std::max(1.0, std::min(10.0, l.lease_seconds / 2)) * 1000)));
      const auto every =
          std::chrono::milliseconds(static_cast<long>(std::max(0.1, l.heartbeat_seconds) * 1000));
      std::unique_lock<std::mutex> lk(mu);
      while (!finished) {
        cv.wait_for(lk, every, [&] { return finished; });
        if (finished) break;
        const json body = {{"key", l.key}, {"token", l.token}, {"progress", progress}};
        lk.unlock();
        try {
          const HttpResponse r = c.post("/api/v1/worker/heartbeat", body);
          if (r.status == 409 || r.status == 404) {
            lost = true;
            log("lease on run %s lost: %s", short_key(l.key).c_str(), r.body.c_str());
          }
        } catch (const HttpError& e) {
          log("heartbeat failed: %s", e.what());
        }
        lk.lock();
        if (lost) break;
      }
    });
    auto stop_heartbeats = [&]() {
      {
        std::lock_guard<std::mutex> g(mu);
        finished = true;
      }
      cv.notify_all();
      if (hb.joinable()) hb.join();
    };

    engine::RunHooks hooks;
    hooks.progress = [&](const engine::Progress& pr) {
      {
        std::lock_guard<std::mutex> g(mu);
        progress = {{"phase", pr.phase},           {"strain", pr.strain},
                    {"max_strain", pr.max_strain}, {"rel_se_yy", pr.rel_se_yy},
                    {"rel_se_xy", pr.rel_se_xy},   {"nu", pr.nu},
                    {"tau_yy", pr.tau_yy},         {"tau_xy", pr.tau_xy},
                    {"steps", pr.steps},           {"worker", id_}};
        progress.update(progress_extra);
      }
      if (delay_ms_ > 0) std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms_));
      return !lost && !g_stop;
    };
    // checkpoints: saved here, uploaded to the server, so any worker can resume the run
    auto last_checkpoint = std::chrono::steady_clock::now();
    if (o_.checkpoint_seconds > 0) {
      hooks.checkpoint_due = [&](const engine::Progress&) {
        return std::chrono::steady_clock::now() - last_checkpoint >=
               std::chrono::duration<double>(o_.checkpoint_seconds);
      };
      hooks.checkpoint = [&](const engine::RunCheckpoint& cp) {
        last_checkpoint = std::chrono::steady_clock::now();
        try {
          io::write_checkpoint(checkpoint_file.string(), cp);
          const std::string bytes = read_file(checkpoint_file);
          const HttpResponse r = persistent([&](HttpClient& c) {
            return c.request("PUT", base + "checkpoint", bytes, "application/x-hdf5", lease_header);
          });
          if (r.status == 409) lost = true;
          if (r.status != 200) {
            log("checkpoint upload of run %s answered %d: %s", short_key(l.key).c_str(), r.status,
                r.body.c_str());
            return;
          }
          std::lock_guard<std::mutex> g(mu);
          progress_extra["checkpoint_strain"] = cp.strain;
          progress["checkpoint_strain"] = cp.strain;
        } catch (const std::exception& e) {
          log("checkpoint of run %s not saved (%s); the run goes on", short_key(l.key).c_str(),
              e.what());
        }
      };
    }
    engine::RunResult result;
    std::string error;
    try {
      result = engine::run_point(p, hooks, resume ? &resume->checkpoint : nullptr);
    } catch (const std::exception& e) {
      error = std::string("engine error: ") + e.what();
    }
    if (lost) {
      stop_heartbeats();
      log("run %s abandoned: lease lost", short_key(l.key).c_str());
      return;
    }
    if (g_stop) {
      stop_heartbeats();
      client_.set_timeout(2s);
      try {
        client_.post("/api/v1/worker/release", {{"key", l.key}, {"token", l.token}});
        log("stopped; run %s returned to the queue", short_key(l.key).c_str());
      } catch (const std::exception&) {
        log("stopped; run %s will return to the queue when its lease expires",
            short_key(l.key).c_str());
      }
      return;
    }
    if (error.empty() && result.summary.status == "failed") error = result.summary.reason;
    if (!error.empty()) {
      stop_heartbeats();
      report_failure(l, error);
      return;
    }

    const json summary = io::summary_to_json(result.summary, l.key);
    const fs::path h5 = scratch_ / (l.key + ".h5");
    const fs::path xdmf = h5.string() + ".xdmf";
    try {
      io::write_run_file(h5.string(), result, summary.dump(), schema::canonical_params_string(p));
    } catch (const std::exception& e) {
      stop_heartbeats();
      report_failure(l, std::string("cannot write the run file: ") + e.what());
      return;
    }
    auto cleanup = [&]() {
      std::error_code ec;
      fs::remove(h5, ec);
      fs::remove(xdmf, ec);
      fs::remove(checkpoint_file, ec);
    };
    try {
      const auto& hdr = lease_header;
      for (const auto& [kind, path] : {std::pair{"h5", h5}, std::pair{"xdmf", xdmf}}) {
        if (!fs::exists(path)) continue;
        const std::string bytes = read_file(path);
        const HttpResponse r = persistent([&](HttpClient& c) {
          return c.request("PUT", base + kind, bytes,
                           kind == std::string("h5") ? "application/x-hdf5" : "application/xml",
                           hdr);
        });
        if (r.status != 200)
          throw std::runtime_error(std::string("upload of the ") + kind + " file answered " +
                                   std::to_string(r.status) + ": " + r.body);
      }
      const HttpResponse r = persistent([&](HttpClient& c) {
        return c.post("/api/v1/worker/complete",
                      {{"key", l.key}, {"token", l.token}, {"summary", summary}});
      });
      if (r.status == 200)
        log("run %s done (%s, strain %.1f, %.1f s)", short_key(l.key).c_str(),
            result.summary.status.c_str(), result.summary.strain, result.summary.wall_seconds);
      else
        log("completion of run %s answered %d: %s", short_key(l.key).c_str(), r.status,
            r.body.c_str());
    } catch (const std::exception& e) {
      log("could not deliver run %s (%s); the lease will expire", short_key(l.key).c_str(),
          e.what());
    }
    stop_heartbeats();
    cleanup();
  }

  // The leased run's checkpoint, if the server has one that belongs to it; a checkpoint that
  // cannot be fetched or read only costs the time it saved (the run starts from the beginning).
  std::optional<io::CheckpointFile> fetch_checkpoint(const Leased& l, const fs::path& file) {
    if (l.checkpoint.empty()) return std::nullopt;
    try {
      const HttpResponse r = persistent([&](HttpClient& c) {
        return c.request("GET", l.checkpoint, "", "", {{"X-Lease-Token", l.token}});
      });
      if (r.status != 200)
        throw std::runtime_error("the server answered " + std::to_string(r.status));
      write_file(file, r.body);
      io::CheckpointFile cp = io::read_checkpoint(file.string());
      if (cp.key != l.key) throw std::runtime_error("it is of another run");
      log("resuming run %s from its checkpoint at strain %.2f", short_key(l.key).c_str(),
          cp.checkpoint.strain);
      return cp;
    } catch (const std::exception& e) {
      log("checkpoint of run %s not used (%s); starting from the beginning",
          short_key(l.key).c_str(), e.what());
      return std::nullopt;
    }
  }

  WorkerOptions o_;
  Url url_;
  HttpClient client_;
  std::string id_;
  fs::path scratch_;
  int delay_ms_ = 0;
};

}  // namespace

int run_worker(const WorkerOptions& o) {
  install_signals();
  Worker w(o);
  return w.run();
}

}  // namespace regimemap::worker
