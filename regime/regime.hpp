// The flow regimes of Campbell's elastic theory of granular shear flow (Campbell 2002, J. Fluid
// Mech. 465; Campbell 2005, J. Fluid Mech. 539) and their names on the wire.
#pragma once
#include <optional>
#include <string>

namespace regimemap::regime {

enum class Regime {
  elastic_quasistatic,      // stress set by the contact stiffness: tau d^(2-n)/k independent of k*
  elastic_inertial,         // both stiffness and inertia matter: tau^ ~ K^^(-1/2)
  inertial_collisional,     // Bagnold scaling, binary collisions (t_c/T_bc ~ 1)
  inertial_noncollisional,  // Bagnold scaling, but contacts last longer than a binary collision
  uncertain,                // the evidence lies inside the error band of a threshold
  failed,                   // the runs needed could not be used (see the reason)
};

// "elastic_quasistatic", ..., "uncertain", "failed".
const char* regime_name(Regime r);
std::optional<Regime> regime_from_name(const std::string& name);

// Three-class view for clients that do not split the inertial regime: both inertial regimes map
// to "inertial"; the others keep their names.
const char* regime_family(Regime r);

// True for the four physical regimes (not uncertain, not failed).
inline bool is_physical(Regime r) {
  return r != Regime::uncertain && r != Regime::failed;
}
inline bool is_inertial(Regime r) {
  return r == Regime::inertial_collisional || r == Regime::inertial_noncollisional;
}

}  // namespace regimemap::regime
