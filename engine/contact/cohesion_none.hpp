// No adhesion: the default cohesion slot; compiles to nothing in the force loop.
#pragma once

namespace regimemap::engine::contact {

struct CohesionNone {
  static constexpr const char* name = "none";
  static constexpr bool active = false;
  double pull_off() const { return 0.0; }
  void switch_off() {}
};

}  // namespace regimemap::engine::contact
