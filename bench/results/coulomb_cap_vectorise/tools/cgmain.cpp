// callgrind driver (issue 34): start-up and a short warm-up uncollected, then `steps` steps
// collected. Usage: cgmain LAW N WARM STEPS; run under valgrind --tool=callgrind --instr-atstart=no --collect-atstart=no
#include <valgrind/callgrind.h>

#include <cstdio>
#include <string>

#include "engine/params.hpp"
#include "engine/run.hpp"

int main(int argc, char** argv) {
  namespace e = regimemap::engine;
  e::RunParams p;
  p.law = argc > 1 ? argv[1] : "hertz";
  p.tangential = p.law == "linear" ? "linear_history" : "mindlin";
  p.particles = argc > 2 ? std::stoi(argv[2]) : 2000;
  const long warm = argc > 3 ? std::stol(argv[3]) : 200;
  const long steps = argc > 4 ? std::stol(argv[4]) : 200;
  p.nu = 0.6;
  p.kstar = 1e5;
  p.mu = 0.5;
  p.eps = 0.7;
  p.threads = 1;
  auto cell = e::start_shear_cell(p);
  cell->step(warm);
  CALLGRIND_START_INSTRUMENTATION;
  CALLGRIND_ZERO_STATS;
  CALLGRIND_TOGGLE_COLLECT;
  cell->step(steps);
  CALLGRIND_TOGGLE_COLLECT;
  std::printf("%s N=%d warm=%ld steps=%ld builds=%ld pairs/particle=%.3f\n", p.law.c_str(),
              p.particles, warm, steps, cell->neighbor_builds(), cell->pairs_per_particle());
}
