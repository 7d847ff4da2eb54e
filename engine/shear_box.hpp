// Periodic box with Lees-Edwards boundaries in y, held as a sheared (tilted) cell: lattice
// vectors a = (lx,0,0), b = (tilt,ly,0), c = (0,0,lz). The tilt grows at shear_rate * ly, so a
// particle moving with the mean flow u = shear_rate * y * x has fixed fractional coordinates;
// this is what lets neighbour lists live long under shear. Coordinates are centred on 0.
#pragma once
#include <cmath>

#include "engine/vec3.hpp"

namespace regimemap::engine {

struct ShearBox {
  double lx = 1, ly = 1, lz = 1;
  double tilt = 0;        // Lees-Edwards offset of the +y image in x
  double shear_rate = 1;  // gamma

  double volume() const { return lx * ly * lz; }
  Vec3 to_fractional(Vec3 r) const {
    const double sy = r.y / ly;
    return {(r.x - tilt * sy) / lx, sy, r.z / lz};
  }
  Vec3 from_fractional(Vec3 s) const { return {s.x * lx + s.y * tilt, s.y * ly, s.z * lz}; }
  Vec3 image_shift(int nx, int ny, int nz) const { return {nx * lx + ny * tilt, ny * ly, nz * lz}; }
  // Velocity of the ny-th image relative to the original (the Lees-Edwards velocity jump).
  double image_velocity_x(int ny) const { return ny * shear_rate * ly; }
  // Distance between opposite faces, the room a neighbour cell has along each lattice vector.
  double width_x() const { return lx * ly / std::sqrt(ly * ly + tilt * tilt); }
  double width_y() const { return ly; }
  double width_z() const { return lz; }
  // Mean streaming velocity at height y.
  double mean_flow_x(double y) const { return shear_rate * y; }
};

// Image offsets are coded 0..26 as (nx+1)*9 + (ny+1)*3 + (nz+1).
inline int image_code(int nx, int ny, int nz) {
  return (nx + 1) * 9 + (ny + 1) * 3 + (nz + 1);
}
inline int image_nx(int code) {
  return code / 9 - 1;
}
inline int image_ny(int code) {
  return (code / 3) % 3 - 1;
}
inline int image_nz(int code) {
  return code % 3 - 1;
}

}  // namespace regimemap::engine
