// Tangential spring with history, constant stiffness k_t = kappa k_n (Cundall & Strack 1979).
#pragma once
#include "engine/contact/contact_spec.hpp"
#include "engine/contact/normal_state.hpp"

namespace regimemap::engine::contact {

struct TangentialLinearHistory {
  static constexpr const char* name = "linear_history";
  static TangentialLinearHistory make(const ContactSpec& s) { return {s.kappa * s.k}; }
  double kt = 0;  // kappa * k_n
  double stiffness(const NormalState&) const { return kt; }
};

}  // namespace regimemap::engine::contact
