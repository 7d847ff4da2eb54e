// Coulomb slider |F_t| <= mu L, with the load L taken from the total (elastic + dashpot) normal
// force F_n. At the end of a collision the dashpot can pull (F_n < 0); what the slider does then
// is a convention (docs/PEER.md): "abs", L = |F_n| (LAMMPS's pair granular and gran/*, the
// default), or "positive", L = max(F_n, 0) (a contact pulled apart carries no friction).
#pragma once
#include <cmath>
#include <string>
#include <vector>

#include "engine/contact/contact_spec.hpp"
#include "engine/contact/normal_state.hpp"

namespace regimemap::engine::contact {

// The slider's load where the dashpot pulls: |F_n| ("abs", LAMMPS) or max(F_n, 0).
inline const std::vector<std::string> kCoulombCaps = {"abs", "positive"};
inline bool slider_load_is_magnitude(const ContactSpec& s) {
  return s.coulomb_cap == kCoulombCaps[0];
}

struct FrictionCoulomb {
  static constexpr const char* name = "coulomb";
  static FrictionCoulomb make(const ContactSpec& s) { return {s.mu, slider_load_is_magnitude(s)}; }
  double mu = 0;
  bool load_magnitude = true;  // coulomb_cap "abs"; false: "positive"
  // Both limits, then one select on the choice (no early return). With `if (load_magnitude)
  // return ...` GCC 12 threaded the zero limit (positive, F_n <= 0) into a copy of the slider
  // code of its own, whose comparison ft2 > 0 may trap and so cannot be if-converted: the
  // contact block loop kept its branches and stopped vectorising, 1.7x the time per step
  // (issue 34; bench/README.md).
  double limit(double fn_total, const NormalState&) const {
    const double positive = fn_total > 0 ? mu * fn_total : 0.0;
    const double magnitude = mu * std::abs(fn_total);
    return load_magnitude ? magnitude : positive;
  }
};

}  // namespace regimemap::engine::contact
