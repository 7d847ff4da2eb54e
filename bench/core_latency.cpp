#include "bench/core_latency.hpp"

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

namespace regimemap::bench {

namespace {

bool pin_to(int cpu) {
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu, &set);
  return pthread_setaffinity_np(pthread_self(), sizeof set, &set) == 0;
}

}  // namespace

double core_to_core_latency_ns() {
  cpu_set_t allowed;
  CPU_ZERO(&allowed);
  if (sched_getaffinity(0, sizeof allowed, &allowed) != 0) return 0;
  std::vector<int> cpus;
  for (int c = 0; c < CPU_SETSIZE && cpus.size() < 2; ++c)
    if (CPU_ISSET(c, &allowed)) cpus.push_back(c);
  if (cpus.size() < 2) return 0;

  // the counter alone on its line; the partner answers each odd value with the next even one,
  // so every round trip moves the line twice. -1 ends it.
  struct alignas(64) Line {
    std::atomic<long> value{0};
  };
  Line line;
  constexpr long trips = 20000;
  constexpr int repeats = 7;
  std::vector<double> round_trip_ns;
  std::thread partner([&] {
    pin_to(cpus[1]);
    for (;;) {
      const long v = line.value.load(std::memory_order_acquire);
      if (v == -1) break;
      if (v & 1) line.value.store(v + 1, std::memory_order_release);
    }
  });
  const bool pinned = pin_to(cpus[0]);
  // (a core taken by another process answers once per scheduler tick: stop after a second)
  const auto begin = std::chrono::steady_clock::now();
  long v = 0;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    long i = 0;
    bool late = false;
    while (i < trips && !late) {
      line.value.store(++v, std::memory_order_release);
      ++v;
      while (line.value.load(std::memory_order_acquire) != v) {
      }
      if ((++i & 127) == 0)
        late = std::chrono::steady_clock::now() - begin > std::chrono::seconds(1);
    }
    const auto t1 = std::chrono::steady_clock::now();
    round_trip_ns.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / i);
    if (late) break;
  }
  line.value.store(-1, std::memory_order_release);
  partner.join();
  if (pinned) {  // give the calling thread back all the CPUs it had
    pthread_setaffinity_np(pthread_self(), sizeof allowed, &allowed);
  }
  const auto mid = round_trip_ns.begin() + round_trip_ns.size() / 2;
  std::nth_element(round_trip_ns.begin(), mid, round_trip_ns.end());
  return 0.5 * *mid;
}

}  // namespace regimemap::bench
