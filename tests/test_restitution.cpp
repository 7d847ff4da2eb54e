// The dashpot calibration: alpha(eps, n) must give back eps for the self-similar collision,
// and the binary collision time must match the analytic results it reduces to.
#include <gtest/gtest.h>

#include <cmath>

#include "engine/restitution.hpp"

using namespace regimemap::engine;

TEST(Restitution, LinearClosedFormMatchesIntegration) {
  // alpha = 2 zeta, eps = exp(-pi zeta / sqrt(1 - zeta^2)) for the damped linear oscillator
  for (double eps : {0.3, 0.7, 0.9, 0.99}) {
    const double a = damping_alpha_for_restitution(eps, 1.0);
    EXPECT_NEAR(dimensionless_collision(a, 1.0).restitution, eps, 1e-12);
    // the same alpha pushed through the generic integrator (n slightly off 1)
    EXPECT_NEAR(dimensionless_collision(a, 1.0 + 1e-9).restitution, eps, 2e-4);
  }
}

TEST(Restitution, HertzTsujiAlphaGivesRequestedEps) {
  for (double eps : {0.3, 0.7, 0.9, 0.99}) {
    const double a = damping_alpha_for_restitution(eps, 1.5);
    EXPECT_NEAR(dimensionless_collision(a, 1.5).restitution, eps, 1e-6) << "eps " << eps;
  }
}

TEST(Restitution, CommonHertzFormsCompared) {
  // The widely used Hertz dashpot F_d = 2 sqrt(5/6) beta sqrt(S_n m*) v with
  // S_n = 2 E* sqrt(R* delta) = 1.5 k delta^(1/2), beta = -ln e / sqrt(ln^2 e + pi^2), is
  // alpha = sqrt(5) beta in our notation: the integration confirms it to 1e-4. Written with
  // S_n = E* sqrt(R* delta) (a slip seen in the literature) alpha is sqrt(2) too small and the
  // restitution far too high: that is the trap the calibration by integration avoids.
  for (double eps : {0.3, 0.7}) {
    const double l = std::log(eps);
    const double beta = -l / std::sqrt(l * l + M_PI * M_PI);
    const double a = damping_alpha_for_restitution(eps, 1.5);
    EXPECT_NEAR(a, std::sqrt(5.0) * beta, 1e-3 * a);
    const double off = dimensionless_collision(std::sqrt(5.0 / 2.0) * beta, 1.5).restitution;
    EXPECT_GT(off - eps, 0.05) << "eps " << eps << " with the sqrt(2) slip gives " << off;
  }
}

TEST(Restitution, HertzElasticDurationMatchesHertzTheory) {
  // t_c = 2.87 (m*^2 / (R* E*^2 v))^(1/5) with k = (4/3) E* sqrt(R*): in units of
  // tau = (m v^(-1/2) / k)^(2/5) that is 2.87 (16/9)^(1/5) = 3.2199 (Johnson 1985).
  EXPECT_NEAR(dimensionless_collision(0.0, 1.5).duration, 2.868 * std::pow(16.0 / 9.0, 0.2), 2e-3);
}

TEST(Restitution, RejectsOutOfRange) {
  EXPECT_THROW(damping_alpha_for_restitution(0.0, 1.0), std::invalid_argument);
  EXPECT_THROW(damping_alpha_for_restitution(1.1, 1.0), std::invalid_argument);
  EXPECT_THROW(damping_alpha_for_restitution(0.5, -1.0), std::invalid_argument);
}
