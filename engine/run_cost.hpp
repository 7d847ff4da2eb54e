// What a run costs before it starts (issue 35): its time step, its steps (the start-up's growth,
// then the shear phase up to its strain limit), particle-steps and CPU-hours at a given speed.
// The CLI prints it and refuses a run over --max-cpu-hours; the server answers it in every 202
// and refuses a run over --max-run-cpu-hours (422 naming cost).
#pragma once
#include <map>
#include <string>
#include <utility>

#include "engine/params.hpp"

namespace regimemap::engine {

// This build's speed, one thread: `regimemap bench --nu 0.6 --threads 1 --steps 2000` measured
// 76-81 ns per particle-step at N = 2000-8000 and 85-98 ns at N = 250-500 (linear and Hertz,
// 2026-12-24, bench/README.md "The divider does not bound the contact loop"), on the project's
// 2-vCPU AMD EPYC VM with g++ 12 -O3. Small runs are the slower ones per particle-step, and the
// calibration's are small: the estimate takes the upper end.
inline constexpr double kNsPerParticleStep = 100;
// The most steps any run may need (start-up and shear phase together): far beyond any run one
// can wait for (1e15 steps of 50 spheres at 100 ns are 160 years), and well inside a long, so no
// step count of the engine can overflow whatever the parameters.
inline constexpr double kMaxRunSteps = 1e15;
// A day of one core: the default of `--max-cpu-hours` (CLI) and `--max-run-cpu-hours` (serve).
inline constexpr double kDefaultMaxRunCpuHours = 24;

struct RunCost {
  double dt = 0;                // the run's time step (simulation units, gamma = 1)
  double steps_per_strain = 0;  // 1 / (gamma dt)
  double strain = 0;            // at most: growth_strain (volume mode) + max_strain
  double steps = 0;             // at most, start-up included
  double particle_steps = 0;    // steps x particles
  double cpu_hours = 0;         // particle_steps at ns_per_particle_step, one core
  double ns_per_particle_step = kNsPerParticleStep;
};

// Estimates runs' costs; keeps the collision integrals it needs (one per restitution and law
// exponent), so a map's thousands of runs cost one integration each.
class RunCostEstimator {
 public:
  explicit RunCostEstimator(double ns_per_particle_step = kNsPerParticleStep)
      : ns_(ns_per_particle_step) {}
  // p must be valid (engine::validate); the dt is the engine's (engine/run_impl.hpp) for the
  // lightest sphere the diameter distribution allows.
  RunCost operator()(const RunParams& p);

 private:
  double ns_;
  std::map<std::pair<double, double>, double> duration_;  // (eps, n) -> collision duration
};

// "2.1e+09 particle-steps, 0.058 CPU-hours (at 100 ns per particle-step)"
std::string cost_text(const RunCost& c);

// Throws ParamError naming "cost" when the run needs more than kMaxRunSteps steps (or its step
// count is not a finite number): no limit lets such a run start.
void check_step_count(const RunCost& c);

}  // namespace regimemap::engine
