// Load generator for the service benchmark (issue 5; not a test): keep-alive clients issuing
// cached requests for a while, then requests/s and latency percentiles as one JSON line.
// Usage: regimemap_service_load URL POINT_JSON [seconds=5] [clients=4]
//   the point must be cached already (POST it once and wait until it is done)
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include "worker/http_client.hpp"

using namespace regimemap::worker;
using clk = std::chrono::steady_clock;

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s URL POINT_JSON [seconds] [clients]\n", argv[0]);
    return 2;
  }
  const std::string url = argv[1], point = argv[2];
  const double seconds = argc > 3 ? std::atof(argv[3]) : 5;
  const int clients = argc > 4 ? std::atoi(argv[4]) : 4;
  HttpClient probe(parse_url(url));
  const HttpResponse first = probe.request("POST", "/api/v1/points", point, "application/json");
  if (first.status != 200) {
    std::fprintf(stderr, "the point is not cached (POST answered %d)\n", first.status);
    return 1;
  }
  const std::string id = std::to_string(first.json()["id"].get<long long>());
  const std::string key = first.json()["runs"][1]["key"];
  std::vector<std::vector<double>> lat(clients);
  std::atomic<long> errors{0};
  const auto end = clk::now() + std::chrono::duration<double>(seconds);
  std::vector<std::thread> th;
  for (int c = 0; c < clients; ++c)
    th.emplace_back([&, c] {
      HttpClient h(parse_url(url));
      for (long i = 0; clk::now() < end; ++i) {
        const auto t0 = clk::now();
        HttpResponse r;
        try {
          switch (i % 3) {
            case 0:
              r = h.request("POST", "/api/v1/points", point, "application/json");
              break;
            case 1:
              r = h.get("/api/v1/points/" + id);
              break;
            default:
              r = h.get("/api/v1/runs/" + key);
          }
        } catch (const std::exception&) {
          ++errors;
          continue;
        }
        if (r.status != 200) ++errors;
        lat[c].push_back(std::chrono::duration<double, std::milli>(clk::now() - t0).count());
      }
    });
  for (auto& t : th) t.join();
  std::vector<double> all;
  for (auto& v : lat) all.insert(all.end(), v.begin(), v.end());
  std::sort(all.begin(), all.end());
  auto pct = [&](double p) {
    return all.empty() ? 0.0 : all[std::min(all.size() - 1, std::size_t(p * all.size()))];
  };
  std::printf(
      "{\"requests\": %zu, \"seconds\": %.2f, \"requests_per_second\": %.0f, \"p50_ms\": %.3f, "
      "\"p99_ms\": %.3f, \"max_ms\": %.3f, \"errors\": %ld, \"clients\": %d}\n",
      all.size(), seconds, all.size() / seconds, pct(0.5), pct(0.99), all.empty() ? 0 : all.back(),
      errors.load(), clients);
  return errors.load() ? 1 : 0;
}
