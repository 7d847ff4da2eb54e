// 96e031d has no ShearCell: CPU time of two whole time_steady_shear calls (start-up, warm-up,
// timed blocks) that differ only in their timed steps; start-up and warm-up are the same work in
// both (same seed), so the difference is the cost of the extra steps. Usage: cpu_96 LAW N S1 S2
#include <time.h>

#include <algorithm>
#include <cstdio>
#include <string>

#include "engine/params.hpp"
#include "engine/run.hpp"

static double cpu_now() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}
// steps a time_steady_shear call takes for a plan of s steps (rounds of settle + block)
static long stepped(long s) {
  const long rounds = std::clamp(s / 200, 1L, 5L), block = std::max(1L, s / rounds);
  return rounds * (std::max(1L, block / 10) + block);
}

int main(int argc, char** argv) {
  namespace e = regimemap::engine;
  e::RunParams p;
  p.law = argv[1];
  p.tangential = p.law == "linear" ? "linear_history" : "mindlin";
  p.particles = std::stoi(argv[2]);
  const long s1 = std::stol(argv[3]), s2 = std::stol(argv[4]);
  p.nu = 0.6, p.kstar = 1e5, p.mu = 0.5, p.eps = 0.7, p.threads = 1;
  double cpu[2];
  long st[2] = {s1, s2};
  for (int q = 0; q < 2; ++q) {
    e::TimingPlan plan;
    plan.steps = st[q];
    plan.threads = {1};
    const double c0 = cpu_now();
    e::time_steady_shear(p, plan);
    cpu[q] = cpu_now() - c0;
  }
  const double ns = (cpu[1] - cpu[0]) * 1e9 / (double(stepped(s2) - stepped(s1)) * p.particles);
  std::printf("{\"law\":\"%s\",\"particles\":%d,\"s1\":%ld,\"s2\":%ld,\"cpu_s\":[%.3f,%.3f],"
              "\"cpu_ns\":%.3f}\n", p.law.c_str(), p.particles, s1, s2, cpu[0], cpu[1], ns);
}
