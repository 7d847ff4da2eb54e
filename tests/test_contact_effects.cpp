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
  s.coefficients["friction_alpha"] = alpha;
  const double w = std::sqrt(k / kMeff), f0 = kMeff * v0 * w;
  s.coefficients["friction_fref"] =
      0.2 * f0;  // reference load inside the range the contact passes through
  const double jt = mu0 * std::pow(s.coefficients["friction_fref"], 1 - alpha) *
                    std::pow(f0, alpha) / w * std::sqrt(M_PI) * std::tgamma(0.5 * (alpha + 1)) /
                    std::tgamma(0.5 * alpha + 1);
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
  b.coefficients["friction_alpha"] = 1.0;
  b.coefficients["friction_fref"] = 3.7;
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
  s.coefficients["cohesion_force"] = std::sqrt(0.25 * kMeff * v0 * v0 * k);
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
  s.coefficients["cohesion_force"] = f_c;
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
  s.coefficients["cohesion_force"] = 100.0;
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
  s.coefficients["cohesion_force"] = f_c;
  s.rolling = "constant_torque";
  s.coefficients["rolling_mu"] = mu_r;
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

// ---- a new sub-model is its header and its name in its slot's list (issue 17) --------------

namespace {

// Written as a new effect's header would be, but not in the registry: a constant pull-off given
// as a fraction of the elastic force scale, with its own coefficient, range, check and make().
struct CohesionTestPullOff {
  static constexpr const char* name = "test_pull_off";
  static std::vector<ParamSpec> coefficients() {
    return {coefficient_param("test_pull_off_force", 0.0, "test cohesion: pull-off force")
                .unit_of("k_n d^n")
                .range(0, false, 1e-2, false)
                .why("a test bound")};
  }
  static void check(const contact::ContactSpec& s) {
    if (s.coefficient("test_pull_off_force") > 0.5 * s.k)
      throw ParamError("test_pull_off_force", "test_pull_off_force deeper than half of k_n");
  }
  static CohesionTestPullOff make(const contact::ContactSpec& s) {
    return {s.coefficient("test_pull_off_force")};
  }
  static constexpr bool active = true;
  double f_c = 0;
  double pull_off() const { return f_c; }
  void switch_off() { f_c = 0; }
};

using CohesionSlotWithTest =
    contact::SubModels<contact::CohesionNone, contact::CohesionConstant, CohesionTestPullOff>;

}  // namespace

TEST(ContactRegistry, ANewSubModelIsItsHeaderAndItsNameInItsSlotsList) {
  using Slot = CohesionSlotWithTest;
  EXPECT_EQ(Slot::names(), (std::vector<std::string>{"none", "constant", "test_pull_off"}));
  // its coefficients become table rows owned by it
  const std::vector<ParamSpec> rows = Slot::coefficients("cohesion");
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[1].name, "test_pull_off_force");
  EXPECT_EQ(rows[1].owner, "cohesion test_pull_off");
  EXPECT_TRUE(std::holds_alternative<StoredCoefficient>(rows[1].field));

  contact::ContactSpec s = spec_for("linear", 1e6, 0.7, 0.0);
  s.coefficients = {{"cohesion_force", 100.0}, {"test_pull_off_force", 100.0}};
  // its own check runs when it is chosen; an unknown name lists it among the known
  EXPECT_NO_THROW(Slot::check("cohesion", "test_pull_off", s));
  s.k = 150;
  try {
    Slot::check("cohesion", "test_pull_off", s);
    ADD_FAILURE() << "the sub-model's own check did not run";
  } catch (const ParamError& e) {
    EXPECT_EQ(e.field, "test_pull_off_force");
  }
  s.k = 1e6;
  try {
    Slot::check("cohesion", "jkr", s);
    ADD_FAILURE() << "an unknown name was accepted";
  } catch (const ParamError& e) {
    EXPECT_NE(std::string(e.what()).find("none, constant, test_pull_off"), std::string::npos);
  }

  // the dispatch makes the chosen one from its own coefficient; "none" among acting slots is
  // the first acting sub-model switched off
  auto made = [&](const std::string& chosen) {
    return Slot::with_acting<std::pair<std::string, double>>(chosen, s, [](auto m) {
      return std::pair<std::string, double>{decltype(m)::name, m.pull_off()};
    });
  };
  EXPECT_EQ(made("test_pull_off"), (std::pair<std::string, double>{"test_pull_off", 100.0}));
  EXPECT_EQ(made("constant"), (std::pair<std::string, double>{"constant", 100.0}));
  EXPECT_EQ(made("none"), (std::pair<std::string, double>{"constant", 0.0}));

  // and the force loop runs it: the same pull-off gives the same trajectory, to the last bit,
  // as the registered constant cohesion (a slow impact captured)
  auto final_overlap = [&](const std::string& chosen) {
    return Slot::with_acting<double>(chosen, s, [&](auto c) {
      const contact::ContactModel<contact::NormalLinear, contact::DampingLinear,
                                  contact::TangentialLinearHistory, contact::FrictionCoulomb,
                                  decltype(c), contact::RollingConstantTorque>
          model{contact::NormalLinear::make(s),
                contact::DampingLinear::make(s),
                contact::TangentialLinearHistory::make(s),
                contact::FrictionCoulomb::make(s),
                c,
                {}};
      const double w = std::sqrt(s.k / kMeff);
      auto sim = pair(model, 0.001, 0.05, 0, M_PI / w / 50.0);
      for (int n = 0; n < 20000; ++n) sim.step();
      return overlap(sim.p);
    });
  };
  const double captured = final_overlap("test_pull_off");
  EXPECT_GT(captured, 0.0);
  EXPECT_EQ(captured, final_overlap("constant"));
  EXPECT_LT(final_overlap("none"), 0.0);  // no adhesion: the pair rebounds
}

TEST(ContactRegistry, LawsDeclareTheirExponentAndTheDampersTheLawsTheyCompileWith) {
  EXPECT_EQ(contact::NormalModels::fixed_exponent("linear"), 1.0);
  EXPECT_EQ(contact::NormalModels::fixed_exponent("hertz"), 1.5);
  EXPECT_EQ(contact::NormalModels::fixed_exponent("power"), 0.0);  // a parameter of the run
  RunParams p;
  p.law = "hertz";
  EXPECT_EQ(law_exponent(p), 1.5);
  p.law = "power", p.exponent = 1.3;
  EXPECT_EQ(law_exponent(p), 1.3);
  // linear damping is compiled with the linear law only; Tsuji at n = 1 is compiled as linear
  const contact::ContactSpec s = spec_for("linear", 1e6, 0.7, 0.5);
  auto damper = [&](const std::string& name, auto law) {
    return contact::DampingModels::with_chosen<std::string, decltype(law)>(
        name, s, [](auto d) { return std::string(decltype(d)::name); });
  };
  EXPECT_EQ(damper("tsuji", contact::NormalLinear{}), "linear");
  EXPECT_EQ(damper("tsuji", contact::NormalHertz{}), "tsuji");
  EXPECT_EQ(damper("linear", contact::NormalLinear{}), "linear");
  EXPECT_THROW(damper("linear", contact::NormalHertz{}), std::logic_error);
}
