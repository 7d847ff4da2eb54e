// Particle state as arrays per quantity (vectors of Vec3 for the hot kinematic data).
#pragma once
#include <cstddef>
#include <vector>

#include "engine/vec3.hpp"

namespace regimemap::engine {

struct Particles {
  std::vector<Vec3> pos, vel, omega, force, torque;
  std::vector<Vec3> accel;         // F/m of the last force evaluation
  std::vector<double> radius;      // current radius (grows during start-up)
  std::vector<double> cut_radius;  // radius used for neighbour search (final radius)
  std::vector<double> mass, inv_mass, inv_inertia;
  std::vector<int> id;

  std::size_t size() const { return pos.size(); }
  void resize(std::size_t n) {
    pos.assign(n, {});
    vel.assign(n, {});
    omega.assign(n, {});
    force.assign(n, {});
    torque.assign(n, {});
    accel.assign(n, {});
    radius.assign(n, 0.5);
    cut_radius.assign(n, 0.5);
    mass.assign(n, 0);
    inv_mass.assign(n, 0);
    inv_inertia.assign(n, 0);
    id.assign(n, 0);
  }
  // Reorders every per-particle array: new slot k holds old particle order[k].
  void permute(const std::vector<int>& order) {
    auto apply = [&](auto& v) {
      auto old = v;
      for (std::size_t k = 0; k < order.size(); ++k) v[k] = old[order[k]];
    };
    apply(pos), apply(vel), apply(omega), apply(force), apply(torque), apply(accel);
    apply(radius), apply(cut_radius), apply(mass), apply(inv_mass), apply(inv_inertia), apply(id);
  }
  // Solid spheres of density rho: m = rho pi d^3 / 6, I = m d^2 / 10.
  void set_sphere(std::size_t i, double r, double rho = 1.0) {
    radius[i] = cut_radius[i] = r;
    mass[i] = rho * 4.0 / 3.0 * 3.14159265358979323846 * r * r * r;
    inv_mass[i] = 1.0 / mass[i];
    inv_inertia[i] = 1.0 / (0.4 * mass[i] * r * r);
  }
};

}  // namespace regimemap::engine
