// The candidate effects as run parameters: one place that knows which engine sub-model and
// parameter each calibration candidate switches on (used by the calibration and by the
// synthetic data that hides one).
#pragma once
#include <string>

#include "engine/params.hpp"

namespace regimemap::calibrate {

// candidate: load_dependent_friction (value = alpha), cohesion (F_c/(k_n d^n)),
// rolling_resistance (mu_r); other names change nothing here. friction_fref: F_ref/(k_n d^n).
inline void switch_on_effect(engine::RunParams& p, const std::string& candidate, double value,
                             double friction_fref) {
  if (candidate == "load_dependent_friction") {
    p.friction = "load_dependent";
    p.friction_alpha = value;
    p.friction_fref = friction_fref;
  } else if (candidate == "cohesion") {
    p.cohesion = "constant";
    p.cohesion_force = value;
  } else if (candidate == "rolling_resistance") {
    p.rolling = "constant_torque";
    p.rolling_mu = value;
  }
}

}  // namespace regimemap::calibrate
