// No rolling resistance: the default rolling slot; compiles to nothing in the force loop.
#pragma once
#include "engine/vec3.hpp"

namespace regimemap::engine::contact {

struct RollingNone {
  static constexpr const char* name = "none";
  static constexpr bool active = false;
  Vec3 torque(Vec3, Vec3, double, double, double) const { return {}; }
  void switch_off() {}
  bool resists() const { return false; }
};

}  // namespace regimemap::engine::contact
