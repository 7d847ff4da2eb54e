// Capillary cohesion (engine/contact/cohesion_capillary.hpp) against its closed forms, the
// registry's sub-models against the laws every contact model must keep, and the capillary
// model in a sheared packing.
//
// Willett, Adams, Johnson & Seville, Langmuir 16, 9396 (2000): F(s) = 2 pi R gamma cos(theta) /
// (1 + 2.1 S + 10 S^2), S = (s/2) sqrt(R/V); Lian, Thornton & Adams, J. Colloid Interface Sci.
// 161, 138 (1993): s_rup = (1 + theta/2) V^(1/3).
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <typeinfo>
#include <variant>
#include <vector>

#include "engine/param_table.hpp"
#include "engine/params.hpp"
#include "engine/random.hpp"
#include "engine/run.hpp"
#include "io/checkpoint.hpp"
#include "test_support.hpp"

using namespace regimemap::test;

namespace {

constexpr double kR = 0.5;  // unit spheres: the bridge's R = d/2

// Willett's closed form in simulation units, for a bridge of force scale f_cap at contact.
double willett(double f_cap, double v, double s) {
  const double big_s = 0.5 * s * std::sqrt(kR / v);
  return f_cap / (1.0 + 2.1 * big_s + 10.0 * big_s * big_s);
}
double lian_rupture(double v, double theta) {
  return (1.0 + 0.5 * theta) * std::cbrt(v);
}

contact::ContactSpec capillary_spec(double k, double eps, double f_cap, double v, double theta) {
  contact::ContactSpec s = spec_for("linear", k, eps, 0.0);
  s.cohesion = "capillary";
  s.coefficients["capillary_force"] = f_cap;
  s.coefficients["bridge_volume"] = v;
  s.coefficients["contact_angle"] = theta;
  return s;
}

template <class Model>
ShearSimulation<Model> two_spheres(const Model& model, double gap, double v0, double dt) {
  Particles p = spheres({{-0.5 - 0.5 * gap, 0, 0}, {0.5 + 0.5 * gap, 0, 0}},
                        {{0.5 * v0, 0, 0}, {-0.5 * v0, 0, 0}});
  SimulationSettings set;
  set.dt = dt;
  set.skin = 0.1;
  return ShearSimulation<Model>(model, p, still_box(10.0), set);
}

// Puts the pair at rest at surface gap s (overlap -s) and takes one step; returns the force on
// sphere 0 along +x (towards sphere 1: a pull is positive) and the gap the step saw.
template <class Model>
std::pair<double, double> pull_at(ShearSimulation<Model>& sim, double s) {
  for (int i = 0; i < 2; ++i) {
    sim.p.pos[i] = {(i ? 0.5 : -0.5) + (i ? 0.5 : -0.5) * s, 0, 0};
    sim.p.vel[i] = sim.p.force[i] = sim.p.accel[i] = sim.p.omega[i] = sim.p.torque[i] = {};
  }
  sim.step();
  const double gap = std::sqrt(norm2(sim.p.pos[0] - sim.p.pos[1])) - 1.0;
  return {sim.p.force[0].x, gap};
}

// the relative energy error an elastic collision at dt = T_bc/250 may carry (Verlet's shadow
// energy and the open/close step's first-order window; measured at most 6e-6, test below)
constexpr double kElasticTolerance = 2e-5;

double kinetic(const Particles& p) {
  double e = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    e += 0.5 * p.mass[i] * norm2(p.vel[i]) + 0.5 * norm2(p.omega[i]) / p.inv_inertia[i];
  return e;
}

}  // namespace

// A bridge formed at touch pulls with Willett's F(s) at every gap below Lian's rupture distance,
// with nothing beyond it, and, once ruptured, not again until the surfaces touch again.
TEST(Capillary, BridgeForceFollowsWillettAndRupturesAtLianDistance) {
  const double k = 1e5, f_cap = 5.0, v = 1e-3, theta = 0.3;
  const double s_rup = lian_rupture(v, theta);
  contact::with_contact_model(capillary_spec(k, 1.0, f_cap, v, theta), [&](const auto& model) {
    auto sim = two_spheres(model, -1e-4, 0.0, 1e-5);  // touching, at rest: the bridge forms
    EXPECT_NEAR(model.bond_reach(), s_rup, 1e-15);
    for (double s : {1e-4, 0.003, 0.01, 0.03, 0.06, 0.1, 0.9 * s_rup, 0.999 * s_rup}) {
      const auto [f, gap] = pull_at(sim, s);
      EXPECT_NEAR(f, willett(f_cap, v, gap), 1e-12 * f_cap) << "s = " << s;
      EXPECT_GT(f, 0.0) << "s = " << s;
    }
    // the force falls with the gap (Willett: to 6% of F(0) at 0.9 s_rup here, S = 1.16)
    EXPECT_LT(pull_at(sim, 0.9 * s_rup).first, 0.07 * f_cap);
    EXPECT_GT(pull_at(sim, 0.9 * s_rup).first, 0.05 * f_cap);
    EXPECT_EQ(pull_at(sim, 1.001 * s_rup).first, 0.0) << "ruptured";
    for (double s : {0.5 * s_rup, 0.05 * s_rup, 1e-4})
      EXPECT_EQ(pull_at(sim, s).first, 0.0) << "no bridge until the surfaces touch, s = " << s;
    // touching again (overlap 2e-5): elastic push k delta minus the bridge's F(0)
    const auto [f_touch, gap_touch] = pull_at(sim, -2e-5);
    EXPECT_NEAR(f_touch, f_cap - k * (-gap_touch), 1e-9 * f_cap);
    const auto [f_again, gap_again] = pull_at(sim, 0.5 * s_rup);
    EXPECT_NEAR(f_again, willett(f_cap, v, gap_again), 1e-12 * f_cap) << "formed again";
    return 0;
  });
}

// Approaching from apart, a pair feels nothing until it touches (the bridge forms at contact):
// its velocities are untouched to the last digit over the whole approach.
TEST(Capillary, ApproachFromApartFeelsNoForceUntilTouching) {
  contact::with_contact_model(capillary_spec(1e5, 0.7, 5.0, 1e-3, 0.0), [&](const auto& model) {
    const double v0 = 1.0, dt = 1e-5;
    auto sim = two_spheres(model, 0.08, v0, dt);  // inside the rupture distance (0.1)
    int steps = 0, pushed = 0;
    while (std::sqrt(norm2(sim.p.pos[0] - sim.p.pos[1])) > 1.0 + v0 * dt) {
      sim.step();
      ++steps;
      pushed += sim.p.vel[0].x != 0.5 * v0 || sim.p.vel[1].x != -0.5 * v0;
    }
    EXPECT_EQ(pushed, 0) << "steps with a force before touching";
    EXPECT_GT(steps, 7000);
    for (int n = 0; n < 10; ++n) sim.step();  // touching: the bridge has formed
    EXPECT_EQ(sim.nl.bond.size(), sim.nl.nbr.size());
    EXPECT_EQ(sim.nl.bond.at(0), 1.0);
    return 0;
  });
}

// An elastic (eps = 1) head-on collision that ends in rupture loses exactly the bridge's work,
// W = int_0^s_rup F(s) ds: the pull inside the contact is a step potential given back on the
// way out; the pull between the parted surfaces is not given back. Captured when slower.
TEST(Capillary, RuptureCostsTheBridgeWork) {
  const double k = 1e6, f_cap = 10.0, v = 1e-3, theta = 0.0;
  const double s_rup = lian_rupture(v, theta);
  double work = 0;  // Simpson's rule, 2000 intervals
  const int nint = 2000;
  for (int q = 0; q <= nint; ++q) {
    const double w = (q == 0 || q == nint) ? 1 : (q % 2 ? 4 : 2);
    work += w * willett(f_cap, v, s_rup * q / nint);
  }
  work *= s_rup / nint / 3.0;
  const double m_eff = 0.5 * M_PI / 6.0;
  contact::with_contact_model(capillary_spec(k, 1.0, f_cap, v, theta), [&](const auto& model) {
    const double dt = M_PI * std::sqrt(m_eff / k) / 50.0;
    const double v0 = std::sqrt(2.0 * 4.0 * work / m_eff);  // relative KE 4 W
    auto sim = two_spheres(model, 0.001, v0, dt);
    const double before = kinetic(sim.p);
    while (std::sqrt(norm2(sim.p.pos[0] - sim.p.pos[1])) < 1.0 + 1.5 * s_rup) sim.step();
    const double lost = before - kinetic(sim.p);
    EXPECT_NEAR(lost, work, 0.01 * work);
    EXPECT_EQ(sim.nl.bond.at(0), 0.0) << "ruptured";
    std::printf("bridge work %.6g, kinetic energy lost %.6g\n", work, lost);
    // half the escape speed: held by the bridge
    auto slow = two_spheres(model, 0.001, 0.5 * std::sqrt(2.0 * work / m_eff), dt);
    for (int n = 0; n < 20000; ++n) slow.step();
    EXPECT_LT(std::sqrt(norm2(slow.p.pos[0] - slow.p.pos[1])), 1.0 + s_rup);
    EXPECT_EQ(slow.nl.bond.at(0), 1.0);
    return 0;
  });
}

// ---- every registered sub-model keeps the laws of a contact model ---------------------------

namespace {

struct Combination {
  std::string law, damping, tangential, friction, cohesion, rolling;
  std::string name() const {
    return law + "/" + damping + "/" + tangential + "/" + friction + "/" + cohesion + "/" + rolling;
  }
};

// A run's parameters with every slot's sub-model named; coefficients at their declared
// defaults except where a default gives no effect (a zero force), set to a clear one. The
// power law gets n = 1.25 (n = 1 compiles as the linear law, NormalPower::pick).
RunParams params_with(const Combination& c) {
  RunParams p;
  p.law = c.law;
  p.exponent = c.law == "power" ? 1.25 : c.law == "hertz" ? 1.5 : 1.0;
  p.damping = c.damping;
  p.tangential = c.tangential;
  p.kstar = 1e5;
  p.mu = 0.5;
  p.friction = c.friction;
  p.cohesion = c.cohesion;
  p.rolling = c.rolling;
  p.set_coefficient("cohesion_force", 2e-4);
  p.set_coefficient("capillary_force", 2e-4);
  p.set_coefficient("bridge_volume", 2e-3);
  p.set_coefficient("contact_angle", 0.3);
  p.set_coefficient("rolling_mu", 0.05);
  p.set_coefficient("friction_alpha", 0.8);
  return p;
}

// Every combination of every slot's registered names that validate() accepts. At n = 1 the
// Tsuji dashpot and the Mindlin spring compile as the linear ones (their pick()), so the linear
// law runs with its own two names only; test AliasesAtLinearLawCompileAsTheLinearSubModels
// holds them to it (mindlin_rescale_force is refused at n = 1: its header). Linear damping with
// n != 1 is refused (restitution would depend on speed).
std::vector<Combination> every_combination() {
  std::vector<Combination> out;
  for (const std::string& n : contact::NormalModels::names())
    for (const std::string& d : contact::DampingModels::names())
      for (const std::string& t : contact::TangentialModels::names())
        for (const std::string& f : contact::FrictionModels::names())
          for (const std::string& c : contact::CohesionModels::names())
            for (const std::string& r : contact::RollingModels::names()) {
              const Combination combo{n, d, t, f, c, r};
              if (n == "linear" && (d != "linear" || t != "linear_history")) continue;
              try {
                validate(params_with(combo));
              } catch (const ParamError&) {
                continue;
              }
              out.push_back(combo);
            }
  return out;
}

// Calls fn(model, name, params) for every combination, its model made at restitution eps.
template <class Fn>
void for_every_model(double eps, Fn&& fn) {
  for (const Combination& c : every_combination()) {
    const RunParams p = params_with(c);
    const contact::ContactSpec s =
        resolve_contact(p, damping_alpha_for_restitution(eps, law_exponent(p)));
    contact::with_contact_model(s, [&](const auto& model) {
      fn(model, c.name(), p);
      return 0;
    });
  }
}

// A dense little gas in a periodic box, random velocities and spins (momentum zero).
Particles gas(int n, double l, std::uint64_t seed) {
  Random rng(seed);
  Particles p;
  p.resize(n);
  int placed = 0;
  while (placed < n) {
    const Vec3 x{l * (rng.uniform() - 0.5), l * (rng.uniform() - 0.5), l * (rng.uniform() - 0.5)};
    bool free = true;
    for (int j = 0; j < placed && free; ++j) {
      Vec3 d = x - p.pos[j];
      d.x -= l * std::round(d.x / l), d.y -= l * std::round(d.y / l),
          d.z -= l * std::round(d.z / l);
      free = norm2(d) > 1.0;
    }
    if (!free) continue;
    p.set_sphere(placed, 0.5);
    p.pos[placed] = x;
    p.vel[placed] = {rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5};
    p.omega[placed] = {rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5};
    p.id[placed] = placed;
    ++placed;
  }
  Vec3 mom{};
  for (int i = 0; i < n; ++i) mom += p.mass[i] * p.vel[i];
  for (int i = 0; i < n; ++i) p.vel[i] -= (1.0 / (n * p.mass[i])) * mom;
  return p;
}

template <class Model>
ShearSimulation<Model> gas_sim(const Model& model, int sort_min) {
  SimulationSettings set;
  set.dt = 2e-4;
  set.skin = 0.1;
  set.torque_arm_overlap_share = 0.5;
  ShearSimulation<Model> sim(model, gas(120, 6.0, 3), still_box(6.0), set);
  sim.nl.sort_min_particles = sort_min;
  return sim;
}

}  // namespace

TEST(EveryContactModel, PairForcesAreAntisymmetricAndConserveMomentum) {
  int models = 0;
  for_every_model(0.7, [&](const auto& model, const std::string& name, const RunParams&) {
    // two spheres, an oblique spinning impact: F_j = -F_i at every step
    Particles two = spheres({{-0.51, -0.2, 0}, {0.51, 0.2, 0}}, {{1.0, 0.3, 0}, {-1.0, -0.3, 0}});
    two.omega[0] = {0, 0, 3.0};
    SimulationSettings set;
    set.dt = 2e-5;
    using Model = std::decay_t<decltype(model)>;
    ShearSimulation<Model> pair(model, two, still_box(10.0), set);
    int touching = 0;
    for (int n = 0; n < 4000; ++n) {
      pair.step();
      ASSERT_EQ(pair.p.force[0].x, -pair.p.force[1].x) << name << " step " << n;
      ASSERT_EQ(pair.p.force[0].y, -pair.p.force[1].y) << name << " step " << n;
      ASSERT_EQ(pair.p.force[0].z, -pair.p.force[1].z) << name << " step " << n;
      touching += norm2(pair.p.force[0]) > 0;
    }
    EXPECT_GT(touching, 10) << name;
    // a periodic gas: total momentum stays zero (to rounding of the sums)
    auto sim = gas_sim(model, 0);
    double scale = 0;
    for (std::size_t i = 0; i < sim.p.size(); ++i)
      scale += sim.p.mass[i] * std::sqrt(norm2(sim.p.vel[i]));
    for (int n = 0; n < 3000; ++n) sim.step();
    Vec3 mom{};
    for (std::size_t i = 0; i < sim.p.size(); ++i) mom += sim.p.mass[i] * sim.p.vel[i];
    EXPECT_LT(std::sqrt(norm2(mom)), 1e-12 * scale) << name;
    ++models;
  });
  EXPECT_EQ(models, int(every_combination().size()));
  EXPECT_EQ(models, 84);  // linear 1 x 1 x 12, hertz and power 1 x 3 x 12 each
}

// The combinations are every registered name of every slot, and the only ones left out are
// refused for their physics (linear damping with n != 1, named in the error) or are the linear
// law's aliases (next test).
TEST(EveryContactModel, CoverEveryRegisteredName) {
  const std::vector<Combination> all = every_combination();
  auto covered = [&](std::string Combination::*slot, const std::vector<std::string>& names) {
    for (const std::string& n : names) {
      const bool found =
          std::any_of(all.begin(), all.end(), [&](const Combination& c) { return c.*slot == n; });
      EXPECT_TRUE(found) << n << " is never run";
    }
  };
  covered(&Combination::law, contact::NormalModels::names());
  covered(&Combination::damping, contact::DampingModels::names());
  covered(&Combination::tangential, contact::TangentialModels::names());
  covered(&Combination::friction, contact::FrictionModels::names());
  covered(&Combination::cohesion, contact::CohesionModels::names());
  covered(&Combination::rolling, contact::RollingModels::names());
  // every coefficient a chosen sub-model declares with a zero default (no effect: a force, a
  // torque coefficient) is given a value here, so no sub-model runs switched off
  int set_here = 0;
  for (const Combination& c : all) {
    const RunParams p = params_with(c);
    auto acts = [&](const std::vector<ParamSpec>& declared, const std::string& slot,
                    const std::string& chosen) {
      for (const ParamSpec& d : declared)
        if (d.owner == slot + " " + chosen && std::holds_alternative<StoredCoefficient>(d.field) &&
            d.default_value == 0.0) {
          EXPECT_NE(p.coefficient(d.name), 0.0) << c.name() << ": " << d.name << " left at 0";
          ++set_here;
        }
    };
    acts(contact::NormalModels::coefficients("normal"), "normal", c.law);
    acts(contact::DampingModels::coefficients("damping"), "damping", c.damping);
    acts(contact::TangentialModels::coefficients("tangential"), "tangential", c.tangential);
    acts(contact::FrictionModels::coefficients("friction"), "friction", c.friction);
    acts(contact::CohesionModels::coefficients("cohesion"), "cohesion", c.cohesion);
    acts(contact::RollingModels::coefficients("rolling"), "rolling", c.rolling);
  }
  EXPECT_GT(set_here, 0);
  // the incremental Mindlin spring is the linear one at n = 1, and refused there (its header)
  for (const double n : {1.0, 1.25}) {
    RunParams p =
        params_with({"power", "tsuji", "mindlin_rescale_force", "coulomb", "none", "none"});
    p.exponent = n;
    try {
      validate(p);
      EXPECT_NE(n, 1.0) << "mindlin_rescale_force at n = 1 was accepted";
    } catch (const ParamError& e) {
      EXPECT_EQ(n, 1.0) << e.what();
      EXPECT_EQ(e.field, "tangential") << e.what();
    }
  }
  for (const char* law : {"hertz", "power"}) {
    RunParams p = params_with({law, "linear", "mindlin", "coulomb", "none", "none"});
    try {
      validate(p);
      ADD_FAILURE() << law << " with linear damping was accepted";
    } catch (const ParamError& e) {
      EXPECT_EQ(e.field, "damping") << e.what();
    }
  }
}

// At n = 1 the Tsuji dashpot's delta^0 and Mindlin's kappa k_n delta^0 are the linear dashpot
// and spring: the registry compiles them as those types (the same force loop, not a copy).
TEST(EveryContactModel, AliasesAtLinearLawCompileAsTheLinearSubModels) {
  auto type_of = [](const Combination& c) {
    const RunParams p = params_with(c);
    return contact::with_contact_model(resolve_contact(p, 0.3), [](const auto& model) {
      return std::string(typeid(model).name());
    });
  };
  for (const char* f : {"coulomb", "load_dependent"}) {
    const std::string linear = type_of({"linear", "linear", "linear_history", f, "none", "none"});
    EXPECT_EQ(type_of({"linear", "tsuji", "linear_history", f, "none", "none"}), linear);
    EXPECT_EQ(type_of({"linear", "linear", "mindlin", f, "none", "none"}), linear);
    EXPECT_EQ(type_of({"linear", "tsuji", "mindlin", f, "none", "none"}), linear);
    EXPECT_NE(type_of({"hertz", "tsuji", "linear_history", f, "none", "none"}),
              type_of({"hertz", "tsuji", "mindlin", f, "none", "none"}));
  }
}

// A dissipative contact (eps = 0.7) cannot create energy: a head-on and an oblique collision of
// two spheres end with no more kinetic energy than they began with (capillary: less still, the
// bridge's work is lost at rupture).
TEST(EveryContactModel, DissipativeCollisionCreatesNoEnergy) {
  for_every_model(0.7, [&](const auto& model, const std::string& name, const RunParams&) {
    using Model = std::decay_t<decltype(model)>;
    for (double offset : {0.0, 0.3}) {
      Particles two =
          spheres({{-0.52, -offset, 0}, {0.52, offset, 0}}, {{1.5, 0.2, 0}, {-1.5, -0.2, 0}});
      two.omega[1] = {0, 0, -2.0};
      SimulationSettings set;
      set.dt = 2e-5;
      ShearSimulation<Model> pair(model, two, still_box(10.0), set);
      const double before = kinetic(pair.p);
      for (int n = 0; n < 20000; ++n) pair.step();
      const double after = kinetic(pair.p);
      EXPECT_LE(after, before) << name << " offset " << offset;
      EXPECT_LT(after, 0.95 * before) << name << " offset " << offset << ": dissipates";
    }
  });
}

// At eps = 1 the normal law stores and gives back: a head-on collision (no tangential motion,
// no spin) keeps its kinetic energy to the integrator's error, and a bridge's rupture only
// takes some away; an oblique spinning one may lose energy to the slider and rolling
// resistance, and must not gain any beyond the same error (both pairs have parted at the end,
// so the kinetic energy is all of it). Measured 2026-12-25 at dt = T_bc/250: head-on at most
// 1.6e-6 (power law), oblique gains at most 6.0e-6 (linear) for every model but one:
//
// Mindlin's total form (tangential "mindlin", F_t = -k_t(delta) xi; LAMMPS pair granular's
// mindlin is the same) gives a spring loaded at a small overlap back at a larger overlap's
// stiffness, and so creates energy: +1.69% (Hertz) and +0.58% (n = 1.25) with a constant
// pull-off, +1.7e-4 (n = 1.25, load-dependent friction) without. It stays the default for
// n != 1 because the peer checks (docs/PEER.md) run LAMMPS's mindlin; mindlin_rescale_force is
// the energy-safe one. The test holds that exception to what it is: if "mindlin" stops
// creating energy here, kCreatesEnergy must lose it.
TEST(EveryContactModel, ElasticCollisionCreatesNoEnergy) {
  const std::vector<std::string> kCreatesEnergy = {"mindlin"};
  std::map<std::string, double> worst_gain;  // by tangential spring
  double worst_head_on = 0;
  for_every_model(1.0, [&](const auto& model, const std::string& name, const RunParams& params) {
    using Model = std::decay_t<decltype(model)>;
    SimulationSettings set;
    set.dt = 2e-5;
    auto parted = [&](const Particles& p) {
      return std::sqrt(norm2(p.pos[0] - p.pos[1])) - 1.0 > model.bond_reach();
    };
    {
      Particles two = spheres({{-0.52, 0, 0}, {0.52, 0, 0}}, {{1.5, 0, 0}, {-1.5, 0, 0}});
      ShearSimulation<Model> pair(model, two, still_box(10.0), set);
      const double before = kinetic(pair.p);
      for (int n = 0; n < 20000; ++n) pair.step();
      const double change = kinetic(pair.p) / before - 1.0;
      EXPECT_LT(pair.p.vel[0].x, 0.0) << name << ": rebounds";
      EXPECT_TRUE(parted(pair.p)) << name << ": head-on";
      if (Model::has_bonds) {  // the bridge's work is lost (Capillary.RuptureCostsTheBridgeWork)
        EXPECT_LT(change, -kElasticTolerance) << name << ": head-on";
      } else {
        EXPECT_LE(std::abs(change), kElasticTolerance) << name << ": head-on";
        worst_head_on = std::max(worst_head_on, std::abs(change));
      }
    }
    Particles two = spheres({{-0.52, -0.3, 0}, {0.52, 0.3, 0}}, {{1.5, 0.2, 0}, {-1.5, -0.2, 0}});
    two.omega[1] = {0, 0, -2.0};
    ShearSimulation<Model> pair(model, two, still_box(10.0), set);
    const double before = kinetic(pair.p);
    for (int n = 0; n < 20000; ++n) pair.step();
    const double gain = kinetic(pair.p) / before - 1.0;
    EXPECT_TRUE(parted(pair.p)) << name << ": oblique";
    const std::string spring = tangential_name(params);
    if (worst_gain.count(spring) == 0) worst_gain[spring] = gain;
    worst_gain[spring] = std::max(worst_gain[spring], gain);
    const bool known = std::count(kCreatesEnergy.begin(), kCreatesEnergy.end(), spring) > 0;
    if (!known) {
      EXPECT_LE(gain, kElasticTolerance) << name << ": oblique";
    }
  });
  std::printf("eps = 1: largest |change| head-on %.3g; largest gain oblique", worst_head_on);
  for (const auto& [spring, gain] : worst_gain) std::printf(", %s %.3g", spring.c_str(), gain);
  std::printf("\n");
  for (const std::string& spring : kCreatesEnergy)
    EXPECT_GT(worst_gain.at(spring), 1e-3) << spring << " no longer creates energy";
}

// History (the spring, the contact times, the bonds) is carried through the spatial sort, and a
// state saved to a checkpoint file (io/checkpoint.hpp, as a worker writes it) goes on bit for
// bit: a run cut in two equals the uninterrupted one.
TEST(EveryContactModel, HistorySurvivesSortAndCheckpointFileToTheLastDigit) {
  const std::filesystem::path file = std::filesystem::temp_directory_path() /
                                     ("regimemap-every-model-" + std::to_string(getpid()) + ".h5");
  for_every_model(0.7, [&](const auto& model, const std::string& name, const RunParams& params) {
    using Model = std::decay_t<decltype(model)>;
    auto whole = gas_sim(model, 0);  // sorted at every build
    for (int n = 0; n < 3000; ++n) whole.step();
    auto first = gas_sim(model, 0);
    for (int n = 0; n < 1500; ++n) first.step();
    ASSERT_GT(first.nl.builds, 3) << name;
    RunCheckpoint saved;
    saved.params = params;
    saved.params.particles = int(first.p.size());
    saved.engine_version = engine_version();
    saved.simulation = first.state();
    saved.quantities = {"tau_xy"};  // no blocks recorded: the state alone is under test
    saved.block_means = saved.samples = {{}};
    saved.block_first_row = {0};
    regimemap::io::write_checkpoint(file.string(), saved);
    const regimemap::io::CheckpointFile back = regimemap::io::read_checkpoint(file.string());
    std::filesystem::remove(file);
    EXPECT_EQ(back.checkpoint.simulation.neighbors.bond_fields,
              contact::bond_fields(Model::history()))
        << name;
    ShearSimulation<Model> second(model, back.checkpoint.simulation, first.set);
    second.nl.sort_min_particles = 0;
    for (int n = 0; n < 1500; ++n) second.step();
    for (std::size_t i = 0; i < whole.p.size(); ++i) {
      ASSERT_EQ(whole.p.pos[i].x, second.p.pos[i].x) << name << " particle " << i;
      ASSERT_EQ(whole.p.omega[i].y, second.p.omega[i].y) << name << " particle " << i;
    }
    EXPECT_EQ(whole.nl.bond, second.nl.bond) << name;
    if (Model::has_bonds) {
      long bridges = 0;
      for (double b : whole.nl.bond) bridges += b != 0.0;
      EXPECT_GT(bridges, 0) << name;
    }
    // a sort that reverses pairs carries the same bond state (a bridge flag does not flip)
    std::map<std::pair<int, int>, double> by_id;
    for (std::size_t i = 0; i + 1 < whole.nl.start.size(); ++i)
      for (int k = whole.nl.start[i]; k < whole.nl.start[i + 1]; ++k)
        for (int c = 0; c < Model::bond_width; ++c)
          by_id[std::minmax(whole.p.id[i], whole.p.id[whole.nl.nbr[k]])] +=
              whole.nl.bond[std::size_t(k) * Model::bond_width + c];
    whole.nl.build(whole.p, whole.box, whole.set.skin, 1, model.bond_reach());
    for (std::size_t i = 0; i + 1 < whole.nl.start.size(); ++i)
      for (int k = whole.nl.start[i]; k < whole.nl.start[i + 1]; ++k)
        for (int c = 0; c < Model::bond_width; ++c) {
          const auto key = std::minmax(whole.p.id[i], whole.p.id[whole.nl.nbr[k]]);
          const auto it = by_id.find(key);
          EXPECT_EQ(whole.nl.bond[std::size_t(k) * Model::bond_width + c],
                    it == by_id.end() ? 0.0 : it->second)
              << name;
        }
  });
}

// The bond block is carried across list builds by each field's declared sign rule: a scalar
// (a bridge flag, "keeps") unchanged when the sort lists a pair the other way round, a
// vector relative to the first particle ("flips") negated; pairs still listed keep their state.
TEST(BondBlock, CarriedAcrossBuildsByDeclaredSignRule) {
  using contact::HistoryField, contact::PairSwap, contact::Lifetime;
  Particles p = gas(200, 8.0, 5);
  ShearBox box = still_box(8.0);
  NeighborList nl;
  nl.sort_min_particles = 0;
  nl.bond_fields = {{"flag", 1, PairSwap::keeps, Lifetime::bond},
                    {"arrow", 2, PairSwap::flips, Lifetime::bond}};
  nl.build(p, box, 0.1, 1, 0.3);
  ASSERT_EQ(nl.bond.size(), 3 * nl.nbr.size());
  std::map<std::pair<int, int>, double> mark;  // by (first id, second id) as listed
  for (std::size_t i = 0; i + 1 < nl.start.size(); ++i)
    for (int k = nl.start[i]; k < nl.start[i + 1]; ++k) {
      const double v = 1.0 + k;
      nl.bond[3 * k] = v, nl.bond[3 * k + 1] = v, nl.bond[3 * k + 2] = -2.0 * v;
      mark[{p.id[i], p.id[nl.nbr[k]]}] = v;
    }
  Random rng(11);  // move every particle by up to 0.15 d per axis: cells change, pairs reverse
  for (Vec3& x : p.pos)
    x +=
        Vec3{0.3 * (rng.uniform() - 0.5), 0.3 * (rng.uniform() - 0.5), 0.3 * (rng.uniform() - 0.5)};
  nl.build(p, box, 0.1, 1, 0.3);
  int carried = 0, reversed = 0;
  for (std::size_t i = 0; i + 1 < nl.start.size(); ++i)
    for (int k = nl.start[i]; k < nl.start[i + 1]; ++k) {
      const int a = p.id[i], b = p.id[nl.nbr[k]];
      const auto same = mark.find({a, b}), other = mark.find({b, a});
      const double v = same != mark.end() ? same->second : other != mark.end() ? other->second : 0;
      const double sign = same == mark.end() && other != mark.end() ? -1.0 : 1.0;
      EXPECT_EQ(nl.bond[3 * k], v) << a << "-" << b;
      EXPECT_EQ(nl.bond[3 * k + 1], sign * v) << a << "-" << b;
      EXPECT_EQ(nl.bond[3 * k + 2], -2.0 * sign * v) << a << "-" << b;
      carried += v != 0;
      reversed += sign < 0;
    }
  EXPECT_GT(carried, 250);
  EXPECT_GT(reversed, 5) << "the sort listed pairs the other way round";
  std::printf("%d pairs carried, %d of them listed the other way round\n", carried, reversed);
}

// The declared history is what the model stores: the bond block is as wide as its fields.
TEST(EveryContactModel, DeclaredBondFieldsAreTheBondBlock) {
  for_every_model(0.7, [&](const auto& model, const std::string& name, const RunParams&) {
    using Model = std::decay_t<decltype(model)>;
    const auto bonds = contact::bond_fields(Model::history());
    EXPECT_EQ(contact::width_of(bonds), Model::bond_width) << name;
    auto sim = gas_sim(model, 0);
    EXPECT_EQ(sim.nl.bond.size(), sim.nl.nbr.size() * std::size_t(Model::bond_width)) << name;
    EXPECT_EQ(model.bond_reach() > 0, Model::has_bonds) << name;
  });
}

// ---- a sheared wet packing -------------------------------------------------------------------

namespace {

RunSummary wet_shear(double bond_number) {
  RunParams p;
  p.mode = Mode::stress;
  p.tstar = 1e-3;
  p.kstar = 1e5;
  p.mu = 0.5;
  p.eps = 0.7;
  p.particles = 200;
  p.seed = 4;
  p.growth_strain = 1.0;
  p.max_strain = 12.0;
  p.target_se = 1e-6;  // to the strain limit
  p.min_blocks = 4;
  if (bond_number > 0) {
    p.cohesion = "capillary";
    // Bo = F_cap / (tau0 d^2) = capillary_force k_n / (t* k_n) = capillary_force / t*
    p.set_coefficient("capillary_force", bond_number * p.tstar);
    p.set_coefficient("bridge_volume", 2e-3);
  }
  validate(p);
  return run_point(p, {}).summary;
}

}  // namespace

// Wet cohesion raises the shear stress ratio tau_xy / tau_yy at the same applied stress, and more
// as the Bond number F_cap / (tau0 d^2) grows (cohesive flows: Rognon et al., J. Fluid Mech. 596,
// 21 (2008), mu* rising with the cohesion number). N = 200, t* = 1e-3, 12 strain; measured
// 2026-12-23: dry 0.422 +- 0.005, Bo 0.1 0.446 +- 0.005, Bo 0.3 0.504 +- 0.009. (At Bo = 1 the
// loose stress-mode start compacts too slowly to hold tau0 within 12 strain: 0.21 tau0 at
// nu = 0.46; at 40 strain it holds, ratio 0.675. The control's gain counts the stiffness of
// the bridged clusters' enduring contacts, engine/stress_control.hpp.)
TEST(CapillaryShear, StressRatioRisesWithBondNumber) {
  const RunSummary dry = wet_shear(0.0), wet = wet_shear(0.1), wetter = wet_shear(0.3);
  for (const RunSummary* s : {&dry, &wet, &wetter})
    std::printf("%s %s: nu %.4f, tau_yy/tau0 %.3f, Z %.2f, strain %.1f\n", s->status.c_str(),
                s->reason.c_str(), s->nu, s->stress_control_ratio, s->coordination, s->strain);
  for (const RunSummary* s : {&dry, &wet, &wetter}) ASSERT_NE(s->status, "failed") << s->reason;
  std::printf("stress ratio: dry %.4f +- %.4f, Bo 0.1 %.4f +- %.4f, Bo 0.3 %.4f +- %.4f\n",
              dry.stress_ratio, dry.stress_ratio_se, wet.stress_ratio, wet.stress_ratio_se,
              wetter.stress_ratio, wetter.stress_ratio_se);
  auto apart = [](const RunSummary& a, const RunSummary& b) {
    return b.stress_ratio - a.stress_ratio > 2.0 * std::hypot(a.stress_ratio_se, b.stress_ratio_se);
  };
  EXPECT_TRUE(apart(dry, wet));
  EXPECT_TRUE(apart(wet, wetter));
}
