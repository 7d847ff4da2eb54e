// Binary collisions against analytic results: restitution and contact duration (head-on),
// the Coulomb impulse limit (sliding) and the tangential spring (sticking).
#include <gtest/gtest.h>

#include <cmath>

#include "test_support.hpp"

using namespace regimemap::test;

namespace {

struct Outcome {
  Vec3 vrel_before, vrel_after;          // relative centre velocity, i minus j
  Vec3 vcontact_before, vcontact_after;  // relative contact-point velocity
  double duration = 0;                   // from interpolated overlap sign changes
  double engine_ratio = 0;               // engine's t_c / T_bc for the event
  long events = 0;
  double tbc = 0;
};

Vec3 contact_velocity(const Particles& p) {
  const Vec3 d = p.pos[0] - p.pos[1];
  const Vec3 n = (1.0 / std::sqrt(norm2(d))) * d;
  return p.vel[0] - p.vel[1] - cross(p.radius[0] * p.omega[0] + p.radius[1] * p.omega[1], n);
}

// Sphere i approaches j along x at relative speed v0 with relative tangential speed vt (y),
// offset in y so that the centres are aligned along x at the moment of touch.
// speed_floor is the engine's floor on the impact speed of a contact's T_bc (0.1 gamma d in a run).
Outcome collide(const contact::ContactSpec& spec, double v0, double vt, double phase = 0,
                double speed_floor = 0) {
  // phase shifts the moment of touch within a time step
  const double gap = 0.002 * v0 * (1.0 + phase), t_touch = 2 * gap / v0;
  const double y0 = 0.5 * vt * t_touch;
  Particles p = spheres({{-0.5 - gap, -y0, 0}, {0.5 + gap, y0, 0}},
                        {{0.5 * v0, 0.5 * vt, 0}, {-0.5 * v0, -0.5 * vt, 0}});
  Outcome o;
  o.vrel_before = p.vel[0] - p.vel[1];
  o.vcontact_before = contact_velocity(p);
  return contact::with_contact_model(spec, [&](const auto& model) {
    const double m_eff = 0.5 * p.mass[0];
    SimulationSettings set;
    set.collision_time_dimensionless = dimensionless_collision(spec.alpha, spec.exponent).duration;
    o.tbc = binary_collision_time(spec.k, spec.exponent, spec.alpha, m_eff, v0);
    set.dt = o.tbc / 50.0;
    set.skin = 0.1;
    set.contact_time_speed_floor = speed_floor;
    ShearSimulation sim(model, p, still_box(10.0), set);
    auto overlap = [&] {
      return sim.p.radius[0] + sim.p.radius[1] - std::sqrt(norm2(sim.p.pos[0] - sim.p.pos[1]));
    };
    double prev = overlap(), t_in = -1, t_out = -1;
    for (int s = 0; s < 100000 && t_out < 0; ++s) {
      Sample smp;
      sim.step_measured(smp);
      const double now = overlap();
      if (prev <= 0 && now > 0) t_in = sim.time - set.dt * now / (now - prev);
      if (prev > 0 && now <= 0) t_out = sim.time - set.dt * (-now) / (prev - now);
      o.events += smp.contact_events;
      o.engine_ratio += smp.contact_time_ratio_sum;
      prev = now;
    }
    for (int s = 0; s < 3; ++s) {  // the engine notices the end one step later
      Sample smp;
      sim.step_measured(smp);
      o.events += smp.contact_events;
      o.engine_ratio += smp.contact_time_ratio_sum;
    }
    o.duration = t_out - t_in;
    o.vrel_after = sim.p.vel[0] - sim.p.vel[1];
    o.vcontact_after = contact_velocity(sim.p);
    return o;
  });
}

// A normal law: linear, hertz, or power with exponent n (Tsuji damping, Mindlin spring).
struct Law {
  std::string name;
  double exponent;
};

contact::ContactSpec law_spec(const Law& law, double k, double eps, double mu) {
  if (law.name != "power") return spec_for(law.name, k, eps, mu);
  contact::ContactSpec s = spec_for("hertz", k, eps, mu);
  s.normal = "power";
  s.exponent = law.exponent;
  s.alpha = damping_alpha_for_restitution(eps, law.exponent);
  return s;
}

}  // namespace

class HeadOn : public ::testing::TestWithParam<Law> {};

TEST_P(HeadOn, RestitutionAndDurationOverHundredfoldSpeedRange) {
  const std::string law = GetParam().name;
  for (double eps : {0.3, 0.7, 0.9, 0.99}) {
    const contact::ContactSpec spec = law_spec(GetParam(), 1e5, eps, 0.0);
    for (double v0 : {0.1, 1.0, 10.0})
      // touch phases over more than a whole step (a phase of 0.025 moves the touch by about a
      // step): the steps where the contact opens and closes are where integration errors live
      // (the old weighting of those steps erred by up to -2.7% (linear) and -4.1% (n = 0.8) at
      // eps = 0.3 at some phases; now 0.3% at every phase measured)
      for (double phase : {0.0, 0.0025, 0.005, 0.0075, 0.01, 0.0125, 0.015, 0.0175, 0.02, 0.0225,
                           0.025, 0.0275, 0.031}) {
        const Outcome o = collide(spec, v0, 0.0, phase);
        const double e = -o.vrel_after.x / o.vrel_before.x;
        EXPECT_NEAR(e, eps, 0.01 * eps)
            << law << " eps " << eps << " v0 " << v0 << " phase " << phase;
        const double m_eff = 0.5 * (M_PI / 6.0);
        double analytic;
        if (law == "linear") {
          // damped oscillator: t_c = pi / sqrt(k/m - (c/2m)^2), c = alpha sqrt(m k)
          const double w0 = std::sqrt(spec.k / m_eff), zeta = 0.5 * spec.alpha;
          analytic = M_PI / (w0 * std::sqrt(1.0 - zeta * zeta));
        } else if (law == "hertz" && eps == 0.99) {
          // Hertz: t_c = 2.87 (m*^2/(R* E*^2 v))^(1/5), k = (4/3) E* sqrt(R*), R* = 1/4
          const double rstar = 0.25, estar = 0.75 * spec.k / std::sqrt(rstar);
          analytic = 2.87 * std::pow(m_eff * m_eff / (rstar * estar * estar * v0), 0.2);
        } else {
          analytic = o.tbc;  // damped Hertz, power law: the integrated self-similar collision
        }
        EXPECT_NEAR(o.duration, analytic, 0.02 * analytic) << law << " eps " << eps << " v0 " << v0;
        ASSERT_EQ(o.events, 1);
        EXPECT_NEAR(o.engine_ratio, 1.0, 0.02) << "engine contact_time_ratio";
      }
  }
}

// n = 1.15 is the measured law of the 0.3 g plastic spheres (material preset plastic-6mm-0.3g);
// n = 0.8 < 1 has a dashpot coefficient delta^(-0.1) that is infinite at touch (integrable).
INSTANTIATE_TEST_SUITE_P(Laws, HeadOn,
                         ::testing::Values(Law{"linear", 1.0}, Law{"hertz", 1.5},
                                           Law{"power", 1.15}, Law{"power", 0.8}),
                         [](const ::testing::TestParamInfo<Law>& i) {
                           std::string s = i.param.name;
                           if (s == "power") s += i.param.exponent < 1 ? "_0p8" : "_1p15";
                           return s;
                         });

// Campbell's t_c/T_bc: 1 for binary collisions, >> 1 for enduring contacts. A contact's T_bc is
// the binary collision time at its own impact speed, floored at 0.1 gamma d (docs/REGIMES.md).
TEST(ContactTimeRatio, BinaryHertzCollisionIsOneFarFromShearSpeed) {
  // floor 0.1 as in a run at gamma d = 1; impact speeds from 3x the floor to 10 gamma d
  const contact::ContactSpec spec = spec_for("hertz", 1e5, 0.7, 0.0);
  for (double v0 : {0.3, 3.0, 10.0}) {
    const Outcome o = collide(spec, v0, 0.0, 0.0, 0.1);
    ASSERT_EQ(o.events, 1);
    EXPECT_NEAR(o.engine_ratio, 1.0, 0.02) << "v0 " << v0;
  }
  // below the floor a binary collision reads longer: T_bc(v) / T_bc(0.1) = (0.1/v)^(1/5)
  const Outcome slow = collide(spec, 0.02, 0.0, 0.0, 0.1);
  ASSERT_EQ(slow.events, 1);
  EXPECT_NEAR(slow.engine_ratio, std::pow(5.0, 0.2), 0.02 * std::pow(5.0, 0.2));
}

TEST(ContactTimeRatio, EnduringAdhesiveContactIsLongAgainstFlooredCollisionTime) {
  // Two Hertz spheres resting in adhesive contact at the equilibrium overlap (F_c = k delta^n),
  // touched at zero approach speed, held for about 50 collision times, then pulled apart. The
  // ratio is the hold time over T_bc at the floor speed; normalised by T_bc at the recorded
  // approach speed (~0) it would come out ~160x smaller and read like a collision.
  contact::ContactSpec spec = spec_for("hertz", 1e5, 0.7, 0.5);
  spec.cohesion = "constant";
  spec.coefficients["cohesion_force"] = 10.0;
  const double delta_eq = std::pow(spec.coefficients["cohesion_force"] / spec.k, 1.0 / 1.5);
  const double x0 = 0.5 - 0.5 * delta_eq;
  Particles p = spheres({{-x0, 0, 0}, {x0, 0, 0}}, {{0, 0, 0}, {0, 0, 0}});
  contact::with_contact_model(spec, [&](const auto& model) {
    const double m_eff = 0.5 * p.mass[0];
    SimulationSettings set;
    set.collision_time_dimensionless = dimensionless_collision(spec.alpha, 1.5).duration;
    set.dt = binary_collision_time(spec.k, 1.5, spec.alpha, m_eff, 1.0) / 50.0;
    set.contact_time_speed_floor = 0.1;
    ShearSimulation sim(model, p, still_box(10.0), set);
    const double tbc_floor = sim.collision_time(m_eff, 0.1);
    const double hold = 50.0 * tbc_floor;
    auto overlap = [&] { return 1.0 - std::sqrt(norm2(sim.p.pos[0] - sim.p.pos[1])); };
    double ratio = 0, t_out = -1, prev = overlap();
    long events = 0;
    for (long s = 0; s < 200000 && (t_out < 0 || sim.time < t_out + 5 * set.dt); ++s) {
      if (sim.time < hold && sim.time + set.dt >= hold) {  // pull apart at 1 (escape needs 0.3)
        sim.p.vel[0] = {-0.5, 0, 0};
        sim.p.vel[1] = {0.5, 0, 0};
      }
      Sample smp;
      sim.step_measured(smp);
      const double now = overlap();
      if (t_out < 0 && prev > 0 && now <= 0) t_out = sim.time - set.dt * (-now) / (prev - now);
      EXPECT_TRUE(t_out > 0 || now > 0) << "the adhesive contact opened early at " << sim.time;
      ratio += smp.contact_time_ratio_sum;
      events += smp.contact_events;
      prev = now;
    }
    ASSERT_GT(t_out, hold);
    ASSERT_EQ(events, 1);
    EXPECT_NEAR(ratio, t_out / tbc_floor, 0.01 * t_out / tbc_floor);
    EXPECT_GT(ratio, 40.0);
  });
}

TEST(Oblique, SlidingImpulseIsCoulombLimit) {
  // Sliding throughout: the tangential impulse is mu times the compressive normal impulse.
  // The Coulomb cap uses the total normal force floored at 0, so the compressive impulse is
  // m_eff (v0 + |min d(delta)/dt|): it ends where the dashpot makes the force tensile.
  // stiff, so the normal turns little while the spheres slide past each other
  const double v0 = 1.0, vt = 5.0, mu = 0.5, eps = 0.7, k = 1e9;
  const contact::ContactSpec spec = spec_for("linear", k, eps, mu);
  const Outcome o = collide(spec, v0, vt);
  const double m = M_PI / 6.0, m_eff = 0.5 * m;
  const double w0 = std::sqrt(k / m_eff), zeta = 0.5 * spec.alpha,
               wd = w0 * std::sqrt(1 - zeta * zeta);
  double min_rate = 0;
  for (int s = 0; s <= 100000; ++s) {
    const double t = M_PI / wd * s / 100000.0;
    const double rate =
        v0 * std::exp(-zeta * w0 * t) * (std::cos(wd * t) - zeta * w0 / wd * std::sin(wd * t));
    min_rate = std::min(min_rate, rate);
  }
  const double jt = mu * m_eff * (v0 - min_rate);
  // each sphere's centre changes tangential velocity by jt/m, the relative one by 2 jt/m
  const double dv = o.vrel_before.y - o.vrel_after.y;
  EXPECT_NEAR(dv, 2 * jt / m, 0.01 * (2 * jt / m));
  EXPECT_GT(o.vcontact_after.y, 0.0) << "must still be sliding forward at the end";
}

TEST(Oblique, StickingFollowsTangentialSpring) {
  // Sticking throughout (mu above kappa vt/v0): the contact point oscillates on the
  // tangential spring with omega_t^2 = k_t / m_t, m_t = (2/7) m_eff for solid spheres. With
  // kappa = 2/7 omega_t equals the normal frequency and for eps = 1 the tangential contact
  // velocity is exactly reversed when the contact ends (Walton 1993; Schafer et al. 1996).
  const double v0 = 1.0, vt = 0.1, k = 1e9;
  const contact::ContactSpec spec = spec_for("linear", k, 1.0, 0.5);
  const Outcome o = collide(spec, v0, vt);
  const double m_eff = 0.5 * M_PI / 6.0;
  const double wt = std::sqrt(spec.kappa * k / (2.0 / 7.0 * m_eff));
  const double expected = std::cos(wt * o.duration) * o.vcontact_before.y;
  EXPECT_NEAR(o.vcontact_after.y, expected, 0.01 * std::abs(o.vcontact_before.y));
  EXPECT_NEAR(o.vcontact_after.y / o.vcontact_before.y, -1.0, 0.01);
}

TEST(Oblique, HertzMindlinSlidingImpulse) {
  // Same Coulomb limit with Hertz + Mindlin + Tsuji damping, eps = 0.9: the compressive
  // impulse is bounded by m_eff v0 (1 + eps) from below; sliding keeps J_t <= mu of it.
  const double v0 = 1.0, vt = 5.0, mu = 0.3;
  const contact::ContactSpec spec = spec_for("hertz", 1e9, 0.9, mu);
  const Outcome o = collide(spec, v0, vt);
  const double m = M_PI / 6.0, m_eff = 0.5 * m;
  const double jn = m_eff * v0 * (1 + 0.9);
  const double dv = o.vrel_before.y - o.vrel_after.y;
  EXPECT_GE(dv, 2 * mu * jn / m * 0.99);
  EXPECT_LE(dv, 2 * mu * jn / m * 1.06);
}
