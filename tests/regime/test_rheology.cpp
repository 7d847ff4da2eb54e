// The cheap critical-state check (issue 19; the full one is examples/rheology/, label long):
// a controlled-stress sweep at t* = 1e-4 (rigid), N = 500, I = 0.05, 0.12, 0.3, one seed. Real
// runs: dilatancy and mu(I) with the right signs and sizes, homogeneous shear without ordering,
// and the classification of the rigid sweep as inertial (the softness rule).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "batch/run_batch.hpp"
#include "regime/flow_map.hpp"
#include "regime/rheology.hpp"

using namespace regimemap;

namespace {

struct Sweep {
  regime::RheologySpec spec;
  regime::MapPlan plan;
  batch::BatchResult runs;
  regime::RheologyReport report;
};

const Sweep& sweep() {
  static const Sweep s = [] {
    Sweep w;
    w.spec.tstar = 1e-4;
    w.spec.by_inertial_number = true;
    w.spec.lo = 0.05;
    w.spec.hi = 0.3;
    w.spec.count = 3;
    w.spec.replicas = 1;
    w.spec.base.mode = engine::Mode::stress;
    w.spec.base.mu = 0.5;
    w.spec.base.eps = 0.7;
    w.spec.base.particles = 500;
    w.spec.base.max_strain = 40;
    w.spec.base.threads = 1;
    w.plan = regime::plan_rheology(w.spec);
    batch::BatchOptions o;
    o.cache_dir = REGIMEMAP_TEST_CACHE;
    o.jobs = 2;
    w.runs = batch::run_batch(w.plan.runs, o);
    w.report = regime::fit_rheology(w.spec, w.plan, w.runs.summaries);
    for (const auto& l : w.report.levels)
      std::printf(
          "I %.4f: mu %.4f +- %.4f, mu_p %.4f, nu %.5f +- %.5f, Z %.2f, homogeneous %.2f, "
          "Q6 %.3f\n",
          l.inertial_number, l.mu, l.mu_se, l.mu_p, l.nu, l.nu_se, l.coordination,
          l.homogeneous_window_fraction, l.bond_order_q6);
    for (const auto& s : w.runs.summaries)
      std::printf("k* %.4g: %s, strain %.0f, %.0f s\n", s.params.kstar, s.status.c_str(), s.strain,
                  s.wall_seconds);
    return w;
  }();
  return s;
}

}  // namespace

TEST(RheologyRuns, DilatancyAndFrictionGrowWithTheInertialNumber) {
  const Sweep& s = sweep();
  ASSERT_EQ(s.report.levels.size(), 3u);
  for (const auto& l : s.report.levels) {
    ASSERT_EQ(l.runs, 1) << "k* " << l.kstar;
    // the control holds I: measured within 2% of the requested level
    EXPECT_NEAR(l.inertial_number * std::sqrt(s.spec.tstar * l.kstar), 1.0, 0.02);
  }
  const auto &lo = s.report.levels.front(), &hi = s.report.levels.back();
  // a decade in I: nu falls (dilatancy) and mu rises, each by many s.e.
  EXPECT_GT(lo.nu - hi.nu, 5 * std::hypot(lo.nu_se, hi.nu_se));
  EXPECT_GT(hi.mu - lo.mu, 5 * std::hypot(lo.mu_se, hi.mu_se));
  const regime::RheologyFit& phi = s.report.phi_linear_fit;
  ASSERT_TRUE(phi.ok) << phi.why_not;
  // phi_c of frictional spheres (mu = 0.5) near 0.58-0.59 (Chialvo et al. 2012), b ~ 0.1-0.5
  EXPECT_GT(phi.find("phi_c")->value, 0.57);
  EXPECT_LT(phi.find("phi_c")->value, 0.61);
  EXPECT_GT(phi.find("b")->value, 0.05);
  EXPECT_LT(phi.find("b")->value, 0.6);
  const regime::RheologyFit& mu = s.report.mu_linear_fit;
  ASSERT_TRUE(mu.ok) << mu.why_not;
  EXPECT_GT(mu.find("mu_s")->value, 0.3);
  EXPECT_LT(mu.find("mu_s")->value, 0.45);
  EXPECT_GT(mu.find("a")->value, 0.0);
}

TEST(RheologyRuns, ShearStaysHomogeneousAndDisordered) {
  for (const auto& l : sweep().report.levels) {
    EXPECT_GE(l.homogeneous_window_fraction, 0.9) << "k* " << l.kstar;
    EXPECT_LT(l.bond_order_q6, 0.1) << "k* " << l.kstar;
    EXPECT_LT(l.local_shear_rate_max, 2.0) << "k* " << l.kstar;
  }
}

TEST(RheologyRuns, StressModeRunsStopOnNuAndItsDrift) {
  for (const auto& s : sweep().runs.summaries) {
    if (s.status != "converged") continue;
    EXPECT_LE(s.nu_se, s.params.target_se_nu) << "k* " << s.params.kstar;
    EXPECT_FALSE(s.nu_drift_significant) << "k* " << s.params.kstar;
  }
}

TEST(RheologyRuns, ARigidSweepIsInertialEvenWhereNuLooksFlat) {
  // t* = 1e-4 <= rigid_tstar: every flowing point is inertial (the old rule called the dense
  // end elastic-inertial by I < 0.25)
  const Sweep& s = sweep();
  const regime::FlowMap map =
      regime::assemble_map(regime::rheology_map_spec(s.spec), s.plan, s.runs.summaries);
  for (const regime::MapPoint& p : map.points) {
    const regime::Regime r = p.classification.regime == regime::Regime::uncertain
                                 ? p.classification.best
                                 : p.classification.regime;
    EXPECT_TRUE(r == regime::Regime::inertial_collisional ||
                r == regime::Regime::inertial_noncollisional)
        << "k* " << p.kstar << ": " << p.classification.reason;
  }
}
