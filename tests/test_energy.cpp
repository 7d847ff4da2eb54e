// Energy conservation: elastic (eps = 1), frictionless spheres without shear conserve
// kinetic + elastic energy; velocity Verlet at dt = T_bc/50 must keep the drift below 1e-4.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "engine/random.hpp"
#include "test_support.hpp"

using namespace regimemap::test;

namespace {

template <class Sim>
double total_energy(Sim& sim) {
  Sample s;
  sim.step_measured(s);
  return s.kinetic_energy + s.rotational_energy + s.elastic_energy;
}

void check_drift(const std::string& law) {
  // N = 1000 on a jittered cubic lattice at nu = 0.5, random velocities of unit scale
  const int side = 10, n = side * side * side;
  const double nu = 0.5;
  const double l = std::cbrt(n * M_PI / 6.0 / nu), a = l / side;
  Random rng(7);
  std::vector<Vec3> pos, vel;
  for (int i = 0; i < side; ++i)
    for (int j = 0; j < side; ++j)
      for (int k = 0; k < side; ++k) {
        pos.push_back({(i + 0.5) * a - 0.5 * l + 0.005 * (rng.uniform() - 0.5),
                       (j + 0.5) * a - 0.5 * l + 0.005 * (rng.uniform() - 0.5),
                       (k + 0.5) * a - 0.5 * l + 0.005 * (rng.uniform() - 0.5)});
        vel.push_back({rng.normal(), rng.normal(), rng.normal()});
      }
  const contact::ContactSpec spec = spec_for(law, 1e5, 1.0, 0.0);
  contact::with_contact_model(spec, [&](const auto& model) {
    SimulationSettings set;
    set.collision_time_dimensionless = dimensionless_collision(0.0, spec.exponent).duration;
    set.dt = binary_collision_time(spec.k, spec.exponent, 0.0, 0.5 * M_PI / 6.0, 1.0) / 50.0;
    set.threads = 2;
    ShearSimulation sim(model, spheres(pos, vel), still_box(l), set);
    for (int s = 0; s < 2000; ++s) sim.step();  // let the lattice melt into a liquid
    const double e0 = total_energy(sim);
    // drift: least-squares trend of E(t) over the run; fluctuation: largest excursion
    double worst = 0, st = 0, se = 0, stt = 0, ste = 0;
    const int samples = 100;
    for (int block = 1; block <= samples; ++block) {
      for (int s = 0; s < 1000; ++s) sim.step();
      const double rel = (total_energy(sim) - e0) / e0;
      worst = std::max(worst, std::abs(rel));
      st += block, se += rel, stt += double(block) * block, ste += block * rel;
    }
    const double slope = (samples * ste - st * se) / (samples * stt - st * st);
    const double drift = std::abs(slope * samples);
    std::printf("%s: drift %.2e (slope %+.2e), largest excursion %.2e\n", law.c_str(), drift,
                slope * samples, worst);
    EXPECT_LT(drift, 1e-4) << law << ": relative energy drift over 1e5 steps";
    EXPECT_LT(worst, 3e-4) << law << ": energy excursion";
    EXPECT_GT(sim.nl.builds, 10) << "the particles must actually move and collide";
    return 0;
  });
}

}  // namespace

TEST(Energy, LinearElasticFrictionlessConservesEnergy) {
  check_drift("linear");
}
TEST(Energy, HertzElasticFrictionlessConservesEnergy) {
  check_drift("hertz");
}
