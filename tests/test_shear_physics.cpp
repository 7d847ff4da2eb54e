// Steady simple shear against published scalings (Campbell 2002, J. Fluid Mech. 465) and an
// independent DEM code. Small N keeps these to minutes; label "physics".
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "engine/run.hpp"
#include "io/summary_json.hpp"

using namespace regimemap::engine;

namespace {

RunParams point(double nu, double kstar, int n = 500) {
  RunParams p;
  p.nu = nu;
  p.kstar = kstar;
  p.mu = 0.5;
  p.eps = 0.7;
  p.particles = n;
  p.threads = 2;
  p.max_strain = 40;
  return p;
}

// Runs shared between tests (each point is run once per test binary).
const RunSummary& run(double nu, double kstar, int n = 500) {
  static std::map<std::tuple<double, double, int>, RunSummary> cache;
  auto key = std::make_tuple(nu, kstar, n);
  auto it = cache.find(key);
  if (it == cache.end()) {
    it = cache.emplace(key, run_point(point(nu, kstar, n)).summary).first;
    const RunSummary& s = it->second;
    std::printf(
        "nu %.2f k* %.0e N %d: %s, strain %.0f, tau_yy %.4g +- %.2g, tau_xy %.4g, Z %.2f, "
        "t_c/T_bc %.2f, %.0f s\n",
        nu, kstar, n, s.status.c_str(), s.strain, s.stress.yy, s.stress_se.yy, s.stress.xy,
        s.coordination, s.contact_time_ratio, s.wall_seconds);
  }
  EXPECT_NE(it->second.status, "failed") << it->second.reason;
  return it->second;
}

}  // namespace

TEST(ShearPhysics, BagnoldScalingInRigidInertialLimit) {
  // nu = 0.5: stresses scale with rho d^2 gamma^2 and stop depending on k* once particles
  // are stiff: tau_yy/(rho d^2 gamma^2) within 10% between k* = 1e6 and 1e7.
  const double a = run(0.5, 1e6).stress.yy, b = run(0.5, 1e7).stress.yy;
  EXPECT_LT(std::abs(a / b - 1.0), 0.10) << a << " vs " << b;
}

TEST(ShearPhysics, QuasiStaticStressScalesWithStiffness) {
  // nu = 0.62: a jammed, elastic-quasistatic flow; tau d/k is set by the overlaps and is
  // nearly independent of k* (within 15% between 1e6 and 1e7). At nu = 0.5 the flow is
  // inertial, tau is independent of k, so tau d/k falls by about a factor 10.
  const double q6 = run(0.62, 1e6).stress.yy / 1e6, q7 = run(0.62, 1e7).stress.yy / 1e7;
  EXPECT_LT(std::abs(q6 / q7 - 1.0), 0.15) << q6 << " vs " << q7;
  const double i6 = run(0.5, 1e6).stress.yy / 1e6, i7 = run(0.5, 1e7).stress.yy / 1e7;
  EXPECT_GT(i6 / i7, 8.0);
  EXPECT_LT(i6 / i7, 12.0);
}

TEST(ShearPhysics, ContactStatisticsSeparateRegimes) {
  // Rigid inertial flow at nu = 0.5 is nearly collisional (t_c/T_bc close to 1, few contacts)
  // while the quasi-static flow at 0.62 holds enduring contacts (Campbell 2002, fig. 7).
  const RunSummary& gas = run(0.5, 1e7);
  const RunSummary& solid = run(0.62, 1e6);
  EXPECT_LT(gas.contact_time_ratio, 2.0);
  EXPECT_GT(solid.contact_time_ratio, 10.0);
  EXPECT_LT(gas.coordination, 1.0);
  EXPECT_GT(solid.coordination, 4.0);
}

TEST(ShearPhysics, AgreesWithPeerCode) {
  // tests/peer/reference/peer_linear.json: LAMMPS gran/hooke/history at identical parameters
  // (one run, compress-then-shear). Ours: two packings, 15 strain each; the s.e. of their mean
  // is the larger of the batch-means one and the scatter between them (one run's batch-means
  // error understates the scatter between packings 2-3x here, docs/PEER.md). The issue's
  // standard: within 3% + 2 combined s.e. (issue 15; it was 5% + 3 s.e.).
  const char* env = std::getenv("REGIMEMAP_REFERENCE");
  const std::string path = env ? env : REGIMEMAP_REFERENCE;
  std::ifstream in(path);
  ASSERT_TRUE(in) << "cannot read " << path;
  const nlohmann::json ref = nlohmann::json::parse(in);
  const auto& rp = ref["params"];
  const auto& rr = ref["result"];
  std::vector<RunSummary> runs;
  for (std::uint64_t seed : {1, 2}) {
    RunParams p = point(rp["nu"], rp["kstar"], 2000);
    p.kt_ratio = rp["kt_ratio"];
    p.torque_arm = "radius";  // gran/hooke/history's lever arm
    p.seed = seed;
    p.max_strain = 15;
    p.target_se = 1e-6;
    runs.push_back(run_point(p).summary);
    ASSERT_NE(runs.back().status, "failed") << runs.back().reason;
  }
  const double k = rp["kstar"];
  auto check = [&](double StressComponents::*c, const char* name, double ref_v, double ref_se) {
    const double a = runs[0].stress.*c / k, b = runs[1].stress.*c / k;
    const double mean = 0.5 * (a + b);
    const double batch = 0.5 * std::hypot(runs[0].stress_se.*c, runs[1].stress_se.*c) / k;
    const double se = std::max(batch, 0.5 * std::abs(a - b));  // sd / sqrt(2) of two runs
    const double dev = mean / ref_v - 1.0;
    const double comb = std::hypot(se / mean, ref_se / ref_v);
    std::printf(
        "peer %s/k: ours %.5g, %.5g (mean %.5g +- %.2g), LAMMPS %.5g +- %.2g: %+.2f%% +- "
        "%.2f%%\n",
        name, a, b, mean, se, ref_v, ref_se, 100 * dev, 100 * comb);
    EXPECT_LT(std::abs(dev), 0.03 + 2 * comb) << name;
  };
  check(&StressComponents::yy, "tau_yy", rr["stress_yy_over_kn"], rr["stress_yy_over_kn_se"]);
  check(&StressComponents::xy, "tau_xy", rr["stress_xy_over_kn"], rr["stress_xy_over_kn_se"]);
  std::printf("peer Z: ours %.3f, %.3f, LAMMPS %.3f\n", runs[0].coordination, runs[1].coordination,
              rr["coordination"].get<double>());
}

TEST(ShearPhysics, SameSeedAndThreadsGiveIdenticalSummaries) {
  RunParams p = point(0.55, 1e4, 200);
  p.max_strain = 3;
  p.growth_strain = 1;
  p.min_blocks = 4;
  auto strip = [](RunSummary s) {  // timing fields are the only ones allowed to differ
    s.wall_seconds = s.particle_steps_per_second = 0;
    return regimemap::io::summary_to_json(s, "").dump();
  };
  const std::string a = strip(run_point(p).summary), b = strip(run_point(p).summary);
  EXPECT_EQ(a, b);
  RunParams q = p;
  q.seed = 2;
  EXPECT_NE(a, strip(run_point(q).summary)) << "a different seed must change the run";
}

// Issue 15: the spatial sort at list builds (on by default from N = 1024) must not change the
// physics. Before the fix, a reordered pair carried its tangential spring with the wrong sign,
// and dense flows read 3-10% low from N = 1024 on. Here: a dense, enduring-contact flow at
// N = 1023 (sort off), 1024 (sort on) and 1024 with the sort forced off, two packings each.
// The group means must agree within 3 combined s.e.; each group mean's s.e. is the larger of
// its batch-means one and the scatter between packings, pooled over the three groups (3 dof).
// Measured before the fix (same seeds): sorted 0.02054 against 0.02206 and 0.02211 (tau_yy/k),
// 3.5 s.e. apart; after it 0.02210, 0.02206, 0.02211.
TEST(ShearPhysics, SpatialSortLeavesSteadyStressUnchanged) {
  auto group = [](int n, const char* sort) {
    std::vector<RunSummary> out;
    for (std::uint64_t seed : {11, 12}) {
      RunParams p = point(0.62, 1e5, n);
      p.seed = seed;
      p.spatial_sort = sort;
      p.max_strain = 12;
      p.target_se = 1e-6;  // run the full strain
      out.push_back(run_point(p).summary);
      const RunSummary& s = out.back();
      EXPECT_EQ(s.spatial_sort, n >= 1024 && std::string(sort) != "off");
      std::printf("N %d sort %s seed %d: tau_yy/k %.5g +- %.2g, tau_xy/k %.5g, Z %.3f\n", n, sort,
                  static_cast<int>(seed), s.stress.yy / 1e5, s.stress_se.yy / 1e5,
                  s.stress.xy / 1e5, s.coordination);
    }
    return out;
  };
  using Group = std::vector<RunSummary>;
  auto mean = [](const Group& g, double StressComponents::*c) {
    double m = 0;
    for (const auto& s : g) m += s.stress.*c / g.size();
    return m;
  };
  auto batch_se = [](const Group& g, double StressComponents::*c) {
    double v = 0;
    for (const auto& s : g) v += std::pow(s.stress_se.*c / g.size(), 2);
    return std::sqrt(v);
  };
  // scatter of one run about its group's mean, pooled: sum of (x - mean)^2 over (runs - groups)
  auto pooled_sd = [&](const std::vector<const Group*>& gs, double StressComponents::*c) {
    double ss = 0;
    int dof = 0;
    for (const Group* g : gs) {
      const double m = mean(*g, c);
      for (const auto& s : *g) ss += std::pow(s.stress.*c - m, 2);
      dof += static_cast<int>(g->size()) - 1;
    }
    return std::sqrt(ss / dof);
  };
  const auto off_1023 = group(1023, "auto"), on_1024 = group(1024, "auto"),
             off_1024 = group(1024, "off");
  for (double StressComponents::*c : {&StressComponents::yy, &StressComponents::xy}) {
    const double sd = pooled_sd({&off_1023, &on_1024, &off_1024}, c);
    auto se = [&](const Group& g) { return std::max(batch_se(g, c), sd / std::sqrt(g.size())); };
    const double a = mean(off_1023, c), b = mean(on_1024, c), o = mean(off_1024, c);
    std::printf("%s: N 1023 %.5g, N 1024 sorted %.5g, N 1024 not sorted %.5g (pooled sd %.2g)\n",
                c == &StressComponents::yy ? "tau_yy" : "tau_xy", a, b, o, sd);
    EXPECT_LT(std::abs(b - a), 3 * std::hypot(se(off_1023), se(on_1024)))
        << "N 1024 (sorted) " << b << " vs N 1023 " << a;
    EXPECT_LT(std::abs(b - o), 3 * std::hypot(se(off_1024), se(on_1024)))
        << "N 1024 sorted " << b << " vs not sorted " << o;
  }
}
