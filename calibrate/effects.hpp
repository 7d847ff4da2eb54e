// The candidate effects as run parameters: one place that knows which engine sub-model and
// parameter each calibration candidate switches on (used by the calibration and by the
// synthetic data that hides one).
#pragma once
#include <string>

#include "engine/params.hpp"
#include "engine/units.hpp"

namespace regimemap::calibrate {

// candidate: load_dependent_friction (value = alpha), cohesion (F_c/(k_n d^n)),
// rolling_resistance (mu_r), polydispersity (half-width of the uniform diameter distribution
// over d); other names change nothing here. friction_fref: F_ref/(k_n d^n).
inline void switch_on_effect(engine::RunParams& p, const std::string& candidate, double value,
                             double friction_fref) {
  if (candidate == "load_dependent_friction") {
    p.friction = "load_dependent";
    p.set_coefficient("friction_alpha", value);
    p.set_coefficient("friction_fref", friction_fref);
  } else if (candidate == "cohesion") {
    p.cohesion = "constant";
    p.set_coefficient("cohesion_force", value);
  } else if (candidate == "rolling_resistance") {
    p.rolling = "constant_torque";
    p.set_coefficient("rolling_mu", value);
  } else if (candidate == "polydispersity") {
    p.polydispersity = value;
  }
}

// One measured condition as run parameters: the material at the shear rate, and nu (volume
// mode) or t* from tau0 [Pa] (stress mode).
inline void set_condition(engine::RunParams& p, const engine::Material& m, engine::Mode mode,
                          double nu, double tau0_pa, double shear_rate) {
  engine::apply_material(p, m, shear_rate);
  p.mode = mode;
  if (mode == engine::Mode::volume)
    p.nu = nu;
  else
    p.tstar = engine::tstar_of(m, tau0_pa);
}

}  // namespace regimemap::calibrate
