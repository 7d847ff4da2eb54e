// The dashpot calibration: alpha(eps, n) must give back eps for the self-similar collision,
// and the binary collision time must match the analytic results it reduces to.
#include <gtest/gtest.h>

#include <cmath>

#include "engine/restitution.hpp"
#include "engine/run.hpp"

using namespace regimemap::engine;

TEST(Restitution, LinearClosedFormMatchesIntegration) {
  // alpha = 2 zeta, eps = exp(-pi zeta / sqrt(1 - zeta^2)) for the damped linear oscillator
  for (double eps : {0.3, 0.7, 0.9, 0.99}) {
    const double a = damping_alpha_for_restitution(eps, 1.0);
    EXPECT_NEAR(dimensionless_collision(a, 1.0).restitution, eps, 1e-12);
    // the same alpha pushed through the generic integrator (n slightly off 1)
    EXPECT_NEAR(dimensionless_collision(a, 1.0 + 1e-9).restitution, eps, 1e-6);
    EXPECT_NEAR(dimensionless_collision(a, 1.0 + 1e-9).duration,
                dimensionless_collision(a, 1.0).duration, 1e-6);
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

// Elastic collision for F = x^n: energy x'^2/2 + x^(n+1)/(n+1) = 1/2 gives the turning point
// x_m = ((n+1)/2)^(1/(n+1)) and duration 2 x_m int_0^1 du/sqrt(1 - u^(n+1))
// = 2 x_m sqrt(pi) Gamma(1 + 1/(n+1)) / Gamma(1/2 + 1/(n+1)); pi for n = 1.
TEST(Restitution, ElasticPowerLawDurationMatchesClosedForm) {
  for (double n : {0.5, 0.8, 1.15, 1.5, 2.0}) {
    const double q = 1.0 / (n + 1.0);
    const double xm = std::pow(0.5 * (n + 1.0), q);
    const double t = 2.0 * xm * std::sqrt(M_PI) * std::tgamma(1.0 + q) / std::tgamma(0.5 + q);
    const DimensionlessCollision c = dimensionless_collision(0.0, n);
    EXPECT_NEAR(c.duration, t, 1e-6 * t) << "n " << n;
    EXPECT_NEAR(c.max_overlap, xm, 1e-6) << "n " << n;
    EXPECT_NEAR(c.restitution, 1.0, 1e-6) << "n " << n;
  }
}

TEST(Restitution, PowerLawAlphaGivesRequestedEpsAcrossOne) {
  // n < 1: the dashpot coefficient x^((n-1)/2) is infinite at touch (its impulse is finite); the
  // calibration must still reach eps, with alpha between its neighbours in n (eps rises with n
  // at fixed alpha: a stiffening spring pushes back harder near the end of the contact)
  for (double eps : {0.3, 0.7, 0.9}) {
    double previous = INFINITY;
    for (double n : {0.5, 0.8, 1.15, 1.5}) {
      const double a = damping_alpha_for_restitution(eps, n);
      const DimensionlessCollision c = dimensionless_collision(a, n);
      EXPECT_NEAR(c.restitution, eps, 1e-6) << "eps " << eps << " n " << n;
      EXPECT_TRUE(std::isfinite(c.duration) && c.duration > 1.0) << "n " << n;
      EXPECT_GT(a, 0.0);
      if (n > 0.5) {
        EXPECT_LT(previous, a) << "eps " << eps << " n " << n;
      }
      previous = a;
    }
  }
}

TEST(Restitution, PowerLawBelowOneRunsWithFiniteTimeStep) {
  // regimemap point --law power --exponent 0.8, short and small: the start-up takes T_bc and
  // dt from the calibration, which used to give eps = 0 and an infinite dt for n < 1
  RunParams p;
  p.nu = 0.5;
  p.kstar = 1e5;
  p.eps = 0.7;
  p.law = "power";
  p.exponent = 0.8;
  p.particles = 60;
  p.growth_strain = 0.5;
  p.max_strain = 1.0;
  p.block_strain = 0.25;
  p.min_blocks = 4;
  const RunSummary s = run_point(p).summary;
  EXPECT_NE(s.status, "failed") << s.reason;
  const double a = damping_alpha_for_restitution(0.7, 0.8);
  EXPECT_EQ(s.damping_alpha, a);
  EXPECT_NEAR(dimensionless_collision(s.damping_alpha, 0.8).restitution, 0.7, 1e-6);
  ASSERT_TRUE(std::isfinite(s.dt) && s.dt > 0);
  // T_bc at impact speed gamma d between two unit spheres (m_eff = pi/12), dt = T_bc/50
  const double tbc = binary_collision_time(1e5, 0.8, a, M_PI / 12.0, 1.0);
  EXPECT_NEAR(s.binary_collision_time, tbc, 1e-12 * tbc);
  EXPECT_NEAR(s.dt, 0.02 * tbc, 1e-12 * tbc);
  EXPECT_GT(s.steps, 0);
  EXPECT_TRUE(std::isfinite(s.stress.yy) && s.stress.yy > 0);
}

TEST(Restitution, RejectsOutOfRange) {
  EXPECT_THROW(damping_alpha_for_restitution(0.0, 1.0), std::invalid_argument);
  EXPECT_THROW(damping_alpha_for_restitution(1.1, 1.0), std::invalid_argument);
  EXPECT_THROW(damping_alpha_for_restitution(0.5, -1.0), std::invalid_argument);
}
