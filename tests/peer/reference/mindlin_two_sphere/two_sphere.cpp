// One oblique elastic (eps = 1) Hertz impact of two unit spheres in this engine, for
// tests/peer/reference/mindlin_two_sphere/run.sh: args tangential mu y-offset omega_z [F_c]
#include <cstdio>
#include <cstdlib>
#include <string>
#include "test_support.hpp"
using namespace regimemap::test;
int main(int argc, char** argv) {
  const std::string tang = argv[1];
  const double mu = atof(argv[2]), off = atof(argv[3]), w = atof(argv[4]);
  contact::ContactSpec s = spec_for("hertz", 1e5, 1.0, mu);
  s.tangential = tang;
  s.alpha = 0;
  if (argc > 5 && atof(argv[5]) > 0) {
    s.cohesion = "constant";
    s.coefficients["cohesion_force"] = atof(argv[5]);
  }
  contact::with_contact_model(s, [&](const auto& model) {
    using Model = std::decay_t<decltype(model)>;
    Particles two = spheres({{-0.52, -off, 0}, {0.52, off, 0}}, {{1.5, 0.2, 0}, {-1.5, -0.2, 0}});
    two.omega[1] = {0, 0, w};
    SimulationSettings set;
    set.dt = 2e-5;
    ShearSimulation<Model> pair(model, two, still_box(10.0), set);
    auto ke = [&] {
      double e = 0;
      for (int i = 0; i < 2; ++i)
        e += 0.5 * pair.p.mass[i] * norm2(pair.p.vel[i]) + 0.5 * norm2(pair.p.omega[i]) / pair.p.inv_inertia[i];
      return e;
    };
    const double e0 = ke();
    for (int n = 0; n < 20000; ++n) pair.step();
    std::printf("ours %s mu %g off %g w %g F_c %s: v0 %.9f %.9f w0z %.9f w1z %.9f dKE/KE %.6e\n", tang.c_str(), mu, off, w, argc > 5 ? argv[5] : "0",
                pair.p.vel[0].x, pair.p.vel[0].y, pair.p.omega[0].z, pair.p.omega[1].z, ke() / e0 - 1);
    return 0;
  });
}
