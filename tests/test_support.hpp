// Small builders shared by the tests: a compiled contact model from names, hand-placed particle
// systems, and the soft material of the calibration tests.
#pragma once
#include <cmath>
#include <string>
#include <vector>

#include "engine/contact/registry.hpp"
#include "engine/particles.hpp"
#include "engine/restitution.hpp"
#include "engine/shear_box.hpp"
#include "engine/shear_simulation.hpp"
#include "engine/units.hpp"

namespace regimemap::test {

using namespace regimemap::engine;

inline contact::ContactSpec spec_for(const std::string& law, double k, double eps, double mu,
                                     double kappa = 2.0 / 7.0) {
  contact::ContactSpec s;
  s.normal = law;
  s.exponent = law == "hertz" ? 1.5 : 1.0;
  s.damping = law == "hertz" ? "tsuji" : "linear";
  s.tangential = law == "hertz" ? "mindlin" : "linear_history";
  s.k = k;
  s.alpha = damping_alpha_for_restitution(eps, s.exponent);
  s.kappa = kappa;
  s.mu = mu;
  return s;
}

inline Particles spheres(const std::vector<Vec3>& pos, const std::vector<Vec3>& vel,
                         double radius = 0.5) {
  Particles p;
  p.resize(pos.size());
  for (std::size_t i = 0; i < pos.size(); ++i) {
    p.set_sphere(i, radius);
    p.pos[i] = pos[i];
    p.vel[i] = vel[i];
    p.id[i] = static_cast<int>(i);
  }
  return p;
}

inline ShearBox still_box(double l) {
  ShearBox b;
  b.lx = b.ly = b.lz = l;
  b.shear_rate = 0.0;
  return b;
}

// The calibration tests' soft linear spheres: k* = 1e4 at 10/s and 2.5e3 at 20/s, so runs take
// about a second. Their default +-10% sizes: exactly equal spheres at nu 0.62 can order into
// sliding layers, and one such data row (tau_yy 6x below the disordered packings of every other
// seed) decided the fits.
inline Material soft_test_material(double polydispersity = 0.1) {
  Material m;
  m.name = "test-linear-1mm";
  m.diameter_m = 1e-3;
  m.density_kg_m3 = 1000;
  m.exponent = 1.0;
  m.k_n = 1.0;
  m.mu = 0.5;
  m.eps = 0.7;
  m.polydispersity = polydispersity;
  return m;
}

}  // namespace regimemap::test
