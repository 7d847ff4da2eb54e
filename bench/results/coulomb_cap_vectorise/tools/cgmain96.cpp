// callgrind driver for 96e031d (issue 34): time_steady_shear with 200 timed steps on one thread;
// the measurement tree collects only the timed block (CG_WARM_STEPS=200 warm-up steps).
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
  p.nu = 0.6;
  p.kstar = 1e5;
  p.mu = 0.5;
  p.eps = 0.7;
  p.threads = 1;
  e::TimingPlan plan;
  plan.steps = argc > 3 ? std::stol(argv[3]) : 200;
  plan.threads = {1};
  const auto t = e::time_steady_shear(p, plan);
  std::printf("%s N=%d steps=%ld pairs/particle=%.3f\n", p.law.c_str(), p.particles, t[0].steps,
              t[0].pairs_per_particle);
}
