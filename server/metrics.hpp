// Counters and the request latency histogram behind GET /metrics (Prometheus text format 0.0.4).
#pragma once
#include <array>
#include <atomic>
#include <map>
#include <mutex>
#include <string>

namespace regimemap::server {

class Metrics {
 public:
  void observe_request(int status, double seconds);

  std::atomic<long> point_cache_hits{0};  // POST /points answered 200 from the cache
  std::atomic<long> run_cache_hits{0};    // runs a request needed that were already done
  std::atomic<long> runs_joined{0};       // runs a request needed that were already queued
  std::atomic<long> runs_enqueued{0};
  std::atomic<long> leases{0}, completions{0}, failures{0}, stale_results{0};
  std::atomic<long> worker_restarts{0};
  std::atomic<long> connections_open{0};     // HTTP connections being served now
  std::atomic<long> connections_refused{0};  // answered 503 and closed: over the cap
  std::atomic<long> connections_evicted{0};  // idle ones closed to make room at the cap
  std::atomic<long> handler_exceptions{0};   // connections ended by an exception out of run()

  struct Gauges {
    std::map<std::string, long> runs_by_state;
    long workers = 0;       // supervised local worker processes alive
    long lease_owners = 0;  // distinct workers holding a lease (local or remote)
    std::map<std::string, long> slurm_tasks_by_state;  // serve --slurm's tasks
    double uptime_seconds = 0;
  };
  std::string render(const Gauges& g) const;

 private:
  static constexpr std::array<double, 12> kBuckets = {0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025,
                                                      0.05,   0.1,   0.25,   0.5,   1.0,  5.0};
  std::array<std::atomic<long>, kBuckets.size() + 1> buckets_{};  // last: +Inf
  std::atomic<long> count_{0};
  std::atomic<long long> sum_ns_{0};
  mutable std::mutex codes_mu_;
  std::map<int, long> codes_;
};

}  // namespace regimemap::server
