// What a normal sub-model tells the other slots about one contact at overlap delta.
#pragma once

namespace regimemap::engine::contact {

struct NormalState {
  double f_elastic;   // k_n delta^n
  double k_secant;    // f_elastic / delta = k_n delta^(n-1)
  double damp_scale;  // delta^((n-1)/2): makes restitution independent of impact speed
};

}  // namespace regimemap::engine::contact
