// The calibration's candidate effects against analytic results: load-dependent friction
// (sliding impulse), constant adhesion (elastic rebound unchanged, bound-pair equilibrium,
// capture of slow impacts) and constant-torque rolling resistance (linear spin-down, then rest).
#include <gtest/gtest.h>

#include <cmath>

#include "test_support.hpp"

using namespace regimemap::test;

namespace {

const double kMass = M_PI / 6.0, kMeff = 0.5 * M_PI / 6.0;

// Two unit spheres along x, gap apart on each side; i moves at +v0/2 (x) and +vt/2 (y), j the
// opposite, with the y offset that aligns the centres along x at the moment of touch.
template <class Model>
ShearSimulation<Model> pair(const Model& model, double gap, double v0, double vt, double dt) {
  const double y0 = v0 > 0 ? vt * gap / v0 : 0.0;
  Particles p = spheres({{-0.5 - gap, -y0, 0}, {0.5 + gap, y0, 0}},
                        {{0.5 * v0, 0.5 * vt, 0}, {-0.5 * v0, -0.5 * vt, 0}});
  SimulationSettings set;
  set.dt = dt;
  set.skin = 0.1;
  return ShearSimulation<Model>(model, p, still_box(10.0), set);
}

double overlap(const Particles& p) {
  return p.radius[0] + p.radius[1] - std::sqrt(norm2(p.pos[0] - p.pos[1]));
}

}  // namespace

// Sliding throughout an elastic (eps = 1) linear collision: F_n = F0 sin(w t) over pi/w, so the
// tangential impulse of the limit mu0 F_ref (F_n/F_ref)^alpha is
// mu0 F_ref^(1-alpha) F0^alpha / w * sqrt(pi) Gamma((alpha+1)/2) / Gamma(alpha/2+1).
class LoadDependentFriction : public ::testing::TestWithParam<double> {};

TEST_P(LoadDependentFriction, SlidingImpulseFollowsPowerOfLoad) {
  const double alpha = GetParam(), k = 1e9, v0 = 1.0, vt = 5.0, mu0 = 0.3;
  contact::ContactSpec s = spec_for("linear", k, 1.0, mu0);
  s.friction = "load_dependent";
  s.friction_alpha = alpha;
  const double w = std::sqrt(k / kMeff), f0 = kMeff * v0 * w;
  s.friction_fref = 0.2 * f0;  // reference load inside the range the contact passes through
  const double jt = mu0 * std::pow(s.friction_fref, 1 - alpha) * std::pow(f0, alpha) / w *
                    std::sqrt(M_PI) * std::tgamma(0.5 * (alpha + 1)) / std::tgamma(0.5 * alpha + 1);
  contact::with_contact_model(s, [&](const auto& model) {
    const double dt = M_PI / w / 200.0;
    auto sim = pair(model, 0.001 * v0, v0, vt, dt);
    const double vy0 = sim.p.vel[0].y - sim.p.vel[1].y;
    bool touched = false;
    for (int n = 0; n < 100000; ++n) {
      sim.step();
      if (overlap(sim.p) > 0) touched = true;
      if (touched && overlap(sim.p) < -0.001) break;
    }
    const double dv = vy0 - (sim.p.vel[0].y - sim.p.vel[1].y);
    EXPECT_NEAR(dv, 2 * jt / kMass, 0.01 * 2 * jt / kMass) << "alpha " << alpha;
    return 0;
  });
}

INSTANTIATE_TEST_SUITE_P(Alpha, LoadDependentFriction, ::testing::Values(0.5, 0.7, 1.0));

TEST(LoadDependentFriction, AlphaOneIsCoulomb) {
  // same limit mu F_n: identical trajectories to rounding
  contact::ContactSpec a = spec_for("hertz", 1e7, 0.7, 0.4), b = a;
  b.friction = "load_dependent";
  b.friction_alpha = 1.0;
  b.friction_fref = 3.7;
  auto run = [](const contact::ContactSpec& s) {
    return contact::with_contact_model(s, [&](const auto& model) {
      auto sim = pair(model, 0.001, 1.0, 3.0, 1e-5);
      for (int n = 0; n < 3000; ++n) sim.step();
      return sim.p.vel[0];
    });
  };
  const Vec3 va = run(a), vb = run(b);
  EXPECT_NEAR(va.x, vb.x, 1e-9);
  EXPECT_NEAR(va.y, vb.y, 1e-9);
}

// A step potential -F_c delta inside the contact is conservative: with eps = 1 the rebound speed
// equals the impact speed, whatever F_c.
TEST(Cohesion, ElasticReboundSpeedUnchanged) {
  const double k = 1e6, v0 = 1.0;
  contact::ContactSpec s = spec_for("linear", k, 1.0, 0.0);
  s.cohesion = "constant";
  const double w = std::sqrt(k / kMeff);
  // well depth F_c^2/(2k) a quarter of the impact energy m_eff v0^2 / 2
  s.cohesion_force = std::sqrt(0.25 * kMeff * v0 * v0 * k);
  contact::with_contact_model(s, [&](const auto& model) {
    auto sim = pair(model, 0.001, v0, 0, M_PI / w / 50.0);
    bool touched = false;
    for (int n = 0; n < 100000; ++n) {
      sim.step();
      if (overlap(sim.p) > 0) touched = true;
      if (touched && overlap(sim.p) < -0.001) break;
    }
    const double v_out = sim.p.vel[1].x - sim.p.vel[0].x;
    EXPECT_NEAR(v_out, v0, 0.01 * v0);
    return 0;
  });
}

// A damped pair released at touch is drawn in and settles where k delta^n = F_c.
class CohesionEquilibrium : public ::testing::TestWithParam<std::string> {};
TEST_P(CohesionEquilibrium, BoundPairSettlesAtPullOffOverlap) {
  const std::string law = GetParam();
  const double k = 1e6, f_c = 50.0;
  contact::ContactSpec s = spec_for(law, k, 0.3, 0.5);
  s.cohesion = "constant";
  s.cohesion_force = f_c;
  const double delta_eq = std::pow(f_c / k, 1.0 / s.exponent);
  contact::with_contact_model(s, [&](const auto& model) {
    auto sim = pair(model, -1e-6, 0, 0, 1e-5);  // touching, at rest
    for (int n = 0; n < 200000; ++n) sim.step();
    EXPECT_NEAR(overlap(sim.p), delta_eq, 0.005 * delta_eq) << law;
    return 0;
  });
}
INSTANTIATE_TEST_SUITE_P(Laws, CohesionEquilibrium, ::testing::Values("linear", "hertz"));

// Inelastic impacts slower than the capture speed end bound; fast ones still separate.
TEST(Cohesion, SlowImpactsAreCapturedFastOnesRebound) {
  const double k = 1e6;
  contact::ContactSpec s = spec_for("linear", k, 0.7, 0.0);
  s.cohesion = "constant";
  s.cohesion_force = 100.0;
  const double w = std::sqrt(k / kMeff);
  auto bound_after = [&](double v0) {
    return contact::with_contact_model(s, [&](const auto& model) {
      auto sim = pair(model, 0.001, v0, 0, M_PI / w / 50.0);
      for (int n = 0; n < 20000; ++n) sim.step();
      return overlap(sim.p) > 0;
    });
  };
  // well depth F_c^2/(2k) = 5e-3 vs impact energy m_eff v^2/2: capture near v ~ 0.3
  EXPECT_TRUE(bound_after(0.05));
  EXPECT_FALSE(bound_after(3.0));
}

// A pair held by adhesion (load F_c) spinning in opposite senses rolls without slip; the rolling
// torque mu_r R* F_c brakes the relative spin at the constant rate mu_r R* F_c / I_eff, and once
// stopped the pair stays at rest instead of chattering about zero.
TEST(RollingResistance, ConstantTorqueStopsRollingLinearlyThenHolds) {
  const double k = 1e6, f_c = 50.0, mu_r = 0.1, w0 = 2.0;
  contact::ContactSpec s = spec_for("linear", k, 0.3, 0.5);
  s.cohesion = "constant";
  s.cohesion_force = f_c;
  s.rolling = "constant_torque";
  s.rolling_mu = mu_r;
  contact::with_contact_model(s, [&](const auto& model) {
    const double delta_eq = f_c / k;
    auto sim = pair(model, -0.5 * delta_eq, 0, 0, 1e-5);
    for (int n = 0; n < 100000; ++n) sim.step();  // settle at the adhesive equilibrium
    sim.p.omega[0] = {0, 0, 0.5 * w0};
    sim.p.omega[1] = {0, 0, -0.5 * w0};
    const double inertia = 0.1 * kMass, i_eff = 0.5 * inertia;
    const double rate = mu_r * 0.25 * f_c / i_eff;  // R* = 1/4 for two unit spheres
    const double t_stop = w0 / rate;
    const double t0 = sim.time;
    double w_half = 0;
    while (sim.time - t0 < 2.0 * t_stop) {
      sim.step();
      if (w_half == 0 && sim.time - t0 >= 0.5 * t_stop)
        w_half = sim.p.omega[0].z - sim.p.omega[1].z;
    }
    EXPECT_NEAR(w_half, 0.5 * w0, 0.02 * w0);  // linear decay: half way at half the stop time
    EXPECT_LT(std::abs(sim.p.omega[0].z - sim.p.omega[1].z), 1e-6 * w0);
    return 0;
  });
}
