// Particle state as arrays per quantity (vectors of Vec3 for the hot kinematic data).
#pragma once
#include <cstddef>
#include <utility>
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
  // Reorders every per-particle array: new slot k holds old particle order[k]. The gathers run
  // on `threads` threads in even static chunks, so the reordered data lands in the cache of
  // the thread that owns it in the force loop; `spare` holds the other set of buffers (kept,
  // with their capacity, between calls).
  void permute(const std::vector<int>& order, Particles& spare, int threads) {
    const long n = static_cast<long>(order.size());
    spare.resize_like(*this);
    auto gather = [&](const auto& v, auto& out) {
#pragma omp for schedule(static) nowait
      for (long k = 0; k < n; ++k) out[k] = v[order[k]];
    };
#pragma omp parallel num_threads(threads)
    {
      gather(pos, spare.pos), gather(vel, spare.vel), gather(omega, spare.omega);
      gather(force, spare.force), gather(torque, spare.torque), gather(accel, spare.accel);
      gather(radius, spare.radius), gather(cut_radius, spare.cut_radius);
      gather(mass, spare.mass), gather(inv_mass, spare.inv_mass);
      gather(inv_inertia, spare.inv_inertia), gather(id, spare.id);
    }
    std::swap(*this, spare);
  }
  // Sizes every array as in o without writing the elements it keeps.
  void resize_like(const Particles& o) {
    const std::size_t n = o.size();
    pos.resize(n), vel.resize(n), omega.resize(n), force.resize(n), torque.resize(n);
    accel.resize(n), radius.resize(n), cut_radius.resize(n), mass.resize(n), inv_mass.resize(n);
    inv_inertia.resize(n), id.resize(n);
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
