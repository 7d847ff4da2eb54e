#include "worker/service_runs.hpp"

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <thread>

#include "engine/run.hpp"
#include "io/summary_json.hpp"
#include "schema/canonical.hpp"
#include "worker/http_client.hpp"

namespace regimemap::worker {

namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

// Runs per POST: 25 canonical parameter sets are about 20 KiB, well inside the server's 64 KiB
// JSON body limit.
constexpr std::size_t kRunsPerPost = 25;

engine::RunSummary failed_summary(const engine::RunParams& p, const std::string& why) {
  engine::RunSummary s;
  s.params = p;
  s.engine_version = engine::engine_version();
  s.status = "failed";
  s.reason = why;
  return s;
}

class Follower {
 public:
  Follower(const ServiceRunsOptions& o, const std::vector<engine::RunParams>& runs,
           const batch::FinishedRun& finished)
      : o_(o),
        runs_(runs),
        finished_(finished),
        client_(parse_url(o.server), o.token, std::chrono::seconds(30)),
        version_(engine::engine_version()) {
    for (const engine::RunParams& p : runs) keys_.push_back(schema::run_key(p, version_));
  }

  // Returns when every run has been reported to finished_, each once.
  void follow() {
    std::vector<std::size_t> pending(runs_.size());
    for (std::size_t i = 0; i < pending.size(); ++i) pending[i] = i;
    pending = submit(pending, true);
    double wait = o_.poll_seconds;
    while (!pending.empty()) {
      std::this_thread::sleep_for(std::chrono::duration<double>(wait));
      const std::size_t before = pending.size();
      std::vector<std::size_t> again, still;
      for (std::size_t i : pending) {
        const HttpResponse r = call([&] { return client_.get("/api/v1/runs/" + keys_[i]); });
        if (r.status == 404) {  // not there (a new database behind the same address): ask again
          again.push_back(i);
          continue;
        }
        if (r.status != 200) throw refused("GET /api/v1/runs/" + keys_[i], r);
        const json j = r.json();
        const std::string st = j.value("status", "");
        if (st == "cancelled")
          again.push_back(i);
        else if (!settle(i, j, false))
          still.push_back(i);
      }
      if (!again.empty()) {
        std::vector<std::size_t> left = submit(again, false);
        still.insert(still.end(), left.begin(), left.end());
      }
      pending = std::move(still);
      wait = pending.size() < before ? o_.poll_seconds : std::min(wait * 1.5, o_.max_poll_seconds);
    }
  }

 private:
  const ServiceRunsOptions& o_;
  const std::vector<engine::RunParams>& runs_;
  const batch::FinishedRun& finished_;
  HttpClient client_;
  std::string version_;
  std::vector<std::string> keys_;
  bool contacted_ = false;

  std::runtime_error refused(const std::string& what, const HttpResponse& r) const {
    return std::runtime_error("the server at " + o_.server + " answered " + what + " with " +
                              std::to_string(r.status) + ": " + r.body.substr(0, 500));
  }

  // A request, retried while the server cannot be reached (it may be restarting: its queue is
  // on disk), up to unreachable_seconds.
  template <class F>
  HttpResponse call(F&& f) {
    const auto start = Clock::now();
    double pause = 0.2;
    for (;;) {
      try {
        const HttpResponse r = f();
        contacted_ = true;
        if (r.status != 503 && r.status != 429) return r;  // busy or full: wait like unreachable
      } catch (const HttpError& e) {
        // a server never reached is a wrong address, said at once; one that answered before
        // is waited for
        if (!contacted_)
          throw std::runtime_error("cannot reach the server at " + o_.server + ": " + e.what());
      }
      if (std::chrono::duration<double>(Clock::now() - start).count() > o_.unreachable_seconds)
        throw std::runtime_error("the server at " + o_.server + " has not answered for " +
                                 std::to_string(static_cast<int>(o_.unreachable_seconds)) +
                                 " s; its queue keeps the runs, ask again later");
      std::this_thread::sleep_for(std::chrono::duration<double>(pause));
      pause = std::min(pause * 2, 5.0);
    }
  }

  // Reports run i from the server's view of it; false while it is still queued or running.
  // A run leaves the pending list when this is true, so it is reported once.
  bool settle(std::size_t i, const json& j, bool at_submit) {
    const std::string st = j.value("status", "");
    if (st == "done") {
      engine::RunSummary s = io::summary_from_json(j.at("summary"));
      s.params = runs_[i];  // the same run-key fields; the local-only ones (threads) as asked
      finished_(i, s, at_submit);
      return true;
    }
    if (st == "failed") {
      const std::string why = j.contains("error") && j["error"].is_string()
                                  ? j["error"].get<std::string>()
                                  : std::string("failed in the queue");
      finished_(i, failed_summary(runs_[i], why), at_submit);
      return true;
    }
    return false;
  }

  // POSTs runs `which` (in chunks); returns those still unfinished.
  std::vector<std::size_t> submit(const std::vector<std::size_t>& which, bool first) {
    std::vector<std::size_t> left;
    for (std::size_t b = 0; b < which.size(); b += kRunsPerPost) {
      const std::size_t e = std::min(which.size(), b + kRunsPerPost);
      json body = {{"priority", o_.priority}, {"runs", json::array()}};
      for (std::size_t k = b; k < e; ++k)
        body["runs"].push_back(schema::canonical_params(runs_[which[k]]));
      const HttpResponse r = call([&] { return client_.post("/api/v1/runs", body); });
      if (r.status != 200 && r.status != 202) throw refused("POST /api/v1/runs", r);
      const json j = r.json();
      const std::string theirs = j.value("engine_version", "");
      if (theirs != version_)
        throw std::runtime_error("the server at " + o_.server + " runs engine " + theirs +
                                 ", this build is " + version_ +
                                 ": its runs would not be the runs this build's keys name; use a "
                                 "server of this build, or calibrate without --server");
      const json& got = j.at("runs");
      if (!got.is_array() || got.size() != e - b)
        throw std::runtime_error("the server at " + o_.server + " answered " +
                                 std::to_string(got.size()) + " runs for " + std::to_string(e - b));
      for (std::size_t k = b; k < e; ++k) {
        const std::size_t i = which[k];
        const json& g = got[k - b];
        if (g.value("key", "") != keys_[i])
          throw std::runtime_error("the server at " + o_.server + " named run " +
                                   g.value("key", "?") + " for this build's " + keys_[i]);
        if (!settle(i, g, first)) left.push_back(i);
      }
    }
    return left;
  }
};

}  // namespace

batch::RunElsewhere service_runs(ServiceRunsOptions options) {
  parse_url(options.server);  // a bad URL is refused here, before any run
  return [o = std::move(options)](const std::vector<engine::RunParams>& runs,
                                  const batch::FinishedRun& finished) {
    Follower(o, runs, finished).follow();
  };
}

}  // namespace regimemap::worker
