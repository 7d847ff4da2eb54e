// Small builders shared by the engine tests: a compiled contact model from names, and
// hand-placed particle systems.
#pragma once
#include <cmath>
#include <string>
#include <vector>

#include "engine/contact/registry.hpp"
#include "engine/particles.hpp"
#include "engine/restitution.hpp"
#include "engine/shear_box.hpp"
#include "engine/shear_simulation.hpp"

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

}  // namespace regimemap::test
