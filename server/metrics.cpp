#include "server/metrics.hpp"

#include <cstdio>
#include <sstream>

namespace regimemap::server {

void Metrics::observe_request(int status, double seconds) {
  std::size_t b = 0;
  while (b < kBuckets.size() && seconds > kBuckets[b]) ++b;
  buckets_[b].fetch_add(1, std::memory_order_relaxed);
  count_.fetch_add(1, std::memory_order_relaxed);
  sum_ns_.fetch_add(static_cast<long long>(seconds * 1e9), std::memory_order_relaxed);
  std::lock_guard<std::mutex> l(codes_mu_);
  ++codes_[status];
}

std::string Metrics::render(const Gauges& g) const {
  std::ostringstream o;
  auto counter = [&](const char* name, const char* help, long v) {
    o << "# HELP " << name << ' ' << help << "\n# TYPE " << name << " counter\n"
      << name << ' ' << v << '\n';
  };
  auto gauge = [&](const char* name, const char* help, double v) {
    o << "# HELP " << name << ' ' << help << "\n# TYPE " << name << " gauge\n"
      << name << ' ' << v << '\n';
  };
  o << "# HELP regimemap_runs Runs in the database by state (queue depth: state=\"queued\").\n"
       "# TYPE regimemap_runs gauge\n";
  for (const auto& [state, n] : g.runs_by_state)
    o << "regimemap_runs{state=\"" << state << "\"} " << n << '\n';
  o << "# HELP regimemap_slurm_tasks Slurm array tasks the server submitted, by squeue state.\n"
       "# TYPE regimemap_slurm_tasks gauge\n";
  for (const auto& [state, n] : g.slurm_tasks_by_state)
    o << "regimemap_slurm_tasks{state=\"" << state << "\"} " << n << '\n';
  gauge("regimemap_workers", "Supervised local worker processes alive.", double(g.workers));
  gauge("regimemap_lease_owners", "Distinct workers holding a lease now.", double(g.lease_owners));
  gauge("regimemap_uptime_seconds", "Seconds since the server started.", g.uptime_seconds);
  counter("regimemap_point_cache_hits_total", "Point requests answered from the cache.",
          point_cache_hits.load());
  counter("regimemap_run_cache_hits_total", "Runs requested that were already done.",
          run_cache_hits.load());
  counter("regimemap_runs_joined_total", "Runs requested that were already queued or running.",
          runs_joined.load());
  counter("regimemap_runs_enqueued_total", "Runs queued (new or revived).", runs_enqueued.load());
  counter("regimemap_leases_total", "Leases granted to workers.", leases.load());
  counter("regimemap_runs_completed_total", "Runs completed since start.", completions.load());
  counter("regimemap_run_failures_total", "Failed attempts reported by workers since start.",
          failures.load());
  counter("regimemap_stale_results_total", "Results refused because the lease was gone.",
          stale_results.load());
  counter("regimemap_worker_restarts_total", "Local worker processes restarted.",
          worker_restarts.load());
  gauge("regimemap_http_connections", "HTTP connections open now.",
        double(connections_open.load()));
  counter("regimemap_http_connections_refused_total",
          "Connections answered 503 and closed because the server was at its connection cap.",
          connections_refused.load());
  counter("regimemap_http_connections_evicted_total",
          "Connections waiting for a request, closed at the cap to make room for a new one.",
          connections_evicted.load());
  counter("regimemap_http_handler_exceptions_total",
          "Connections ended by an exception out of a network thread's handler (the server "
          "serves on).",
          handler_exceptions.load());
  {
    std::lock_guard<std::mutex> l(codes_mu_);
    o << "# HELP regimemap_http_requests_total HTTP requests by status code.\n"
         "# TYPE regimemap_http_requests_total counter\n";
    for (const auto& [code, n] : codes_)
      o << "regimemap_http_requests_total{code=\"" << code << "\"} " << n << '\n';
  }
  o << "# HELP regimemap_http_request_duration_seconds Request latency (read to written).\n"
       "# TYPE regimemap_http_request_duration_seconds histogram\n";
  long cum = 0;
  for (std::size_t b = 0; b < kBuckets.size(); ++b) {
    cum += buckets_[b].load();
    o << "regimemap_http_request_duration_seconds_bucket{le=\"" << kBuckets[b] << "\"} " << cum
      << '\n';
  }
  cum += buckets_[kBuckets.size()].load();
  o << "regimemap_http_request_duration_seconds_bucket{le=\"+Inf\"} " << cum << '\n';
  char sum[64];
  std::snprintf(sum, sizeof sum, "%.9f", double(sum_ns_.load()) * 1e-9);
  o << "regimemap_http_request_duration_seconds_sum " << sum << '\n';
  o << "regimemap_http_request_duration_seconds_count " << count_.load() << '\n';
  return o.str();
}

}  // namespace regimemap::server
