// Damping calibrated to a restitution coefficient, and binary collision times, for the
// normal law F = k delta^n with a dashpot F_d = alpha sqrt(m_eff k) delta^((n-1)/2) d(delta)/dt.
// With that exponent on delta the collision is self-similar in impact speed, so the restitution
// depends on alpha and n only; alpha(eps, n) is found by integrating the dimensionless collision
// x'' = -x^n - alpha x^((n-1)/2) x', x(0) = 0, x'(0) = 1 (exact closed form for n = 1).
#pragma once

namespace regimemap::engine {

struct DimensionlessCollision {
  double restitution;  // -x'(t_end)
  double duration;     // t_end in units of tau = (m v^(1-n) / k)^(1/(n+1))
  double max_overlap;  // in units of v tau
};

// Integrates the dimensionless collision for given alpha and n.
DimensionlessCollision dimensionless_collision(double alpha, double exponent);

// alpha such that the restitution equals eps (0 < eps <= 1). Throws std::invalid_argument.
double damping_alpha_for_restitution(double eps, double exponent);

// Duration of a binary collision at normal impact speed v between two bodies of reduced
// mass m_eff (simulation units). Exact for n = 1 (then independent of v).
double binary_collision_time(double k, double exponent, double alpha, double m_eff,
                             double impact_speed);

}  // namespace regimemap::engine
