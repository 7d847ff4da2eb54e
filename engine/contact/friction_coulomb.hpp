// Coulomb slider |F_t| <= mu F_n, F_n the total (elastic + dashpot) normal force, floored at 0
// so a contact pulled apart by its dashpot at the end of a collision carries no friction.
#pragma once
#include "engine/contact/normal_state.hpp"

namespace regimemap::engine::contact {

struct FrictionCoulomb {
  static constexpr const char* name = "coulomb";
  double mu = 0;
  double limit(double fn_total, const NormalState&) const {
    return fn_total > 0 ? mu * fn_total : 0.0;
  }
};

}  // namespace regimemap::engine::contact
