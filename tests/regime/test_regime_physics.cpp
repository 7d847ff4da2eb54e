// Regime classification of real runs (issue 4, "tests that must pass" 2 and 3), at small N and
// short runs so the whole file takes about a minute on two cores. Reference: Campbell 2002,
// J. Fluid Mech. 465, 261-291 (controlled-volume flow map, fig. 10): elastic-quasistatic at high
// nu and large k*, inertial at low nu, elastic-inertial between them as k* falls at high nu.
//
// Every run: linear contacts, mu = 0.5, eps = 0.7, max_strain 12, growth_strain 2, min_blocks 6,
// one thread per run, all runs of the file in one parallel batch. N = 200 for the two k* = 1e6
// points (their k* r = 3.2e6 neighbours are the costliest runs, and their classes are far from
// any threshold), N = 300 for the rest. The numbers quoted below were measured so (engine of
// 2026-12-14); each test prints its own.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <thread>

#include "batch/run_batch.hpp"
#include "regime/classifier.hpp"
#include "regime/flow_map.hpp"
#include "regime/regime_json.hpp"

using namespace regimemap;
using namespace regimemap::regime;
using namespace regimemap::batch;
using engine::RunParams;
using engine::RunSummary;

namespace {

const double kR = std::sqrt(10.0);

RunParams base(int particles) {
  RunParams p;
  p.mu = 0.5;
  p.eps = 0.7;
  p.particles = particles;
  p.max_strain = 12;
  p.growth_strain = 2;
  p.min_blocks = 6;
  p.threads = 1;
  return p;
}

RunParams at(double nu, double kstar, int particles = 300) {
  RunParams p = base(particles);
  p.nu = nu;
  p.kstar = kstar;
  return p;
}

// The coarse map of test 3: 3 nu x 5 k* (1e2 .. 1e6, a decade apart), N = 300 (at N = 200
// the nu = 0.6 row is quasistatic down to k* = 1e3: the small box jams more easily).
MapSpec coarse_map() {
  MapSpec s;
  s.values = {0.5, 0.58, 0.6};
  s.kstar_min = 1e2;
  s.kstar_max = 1e6;
  s.kstar_count = 5;
  s.base = base(300);
  return s;
}

// nu, k*, N of the three classified points
const double kPoints[3][3] = {{0.5, 1e6, 200}, {0.62, 1e6, 200}, {0.6, 1e3, 300}};

struct Batch {
  std::vector<RunSummary> points;  // 3 points x (k*/r, k*, k* r)
  MapPlan plan;
  FlowMap map;
};

// All runs of this file, run once, in parallel.
const Batch& coarse_map_batch() {
  static const Batch b = [] {
    Batch out;
    std::vector<RunParams> runs;
    for (const auto& pt : kPoints)
      for (double f : {1 / kR, 1.0, kR})
        runs.push_back(at(pt[0], snap(pt[1] * f), static_cast<int>(pt[2])));
    const MapSpec spec = coarse_map();
    out.plan = plan_map(spec);
    runs.insert(runs.end(), out.plan.runs.begin(), out.plan.runs.end());
    BatchOptions o;
    o.jobs = std::max(2u, std::thread::hardware_concurrency());
    // a cache directory only for development (tests must run the engine)
    if (const char* dir = std::getenv("REGIMEMAP_TEST_CACHE")) o.cache_dir = dir;
    const BatchResult r = run_batch(runs, o);
    std::printf("%zu runs in %.1f s with %d jobs\n", r.distinct, r.wall_seconds, o.jobs);
    out.points.assign(r.summaries.begin(), r.summaries.begin() + 9);
    const std::vector<RunSummary> map_runs(r.summaries.begin() + 9, r.summaries.end());
    out.map = assemble_map(spec, out.plan, map_runs);
    return out;
  }();
  return b;
}

Classification classify_point(int i) {
  const std::vector<RunSummary>& s = coarse_map_batch().points;
  for (int k = 0; k < 3; ++k) EXPECT_NE(s[3 * i + k].status, "failed") << s[3 * i + k].reason;
  const Classification c = classify_volume({&s[3 * i], &s[3 * i + 1], &s[3 * i + 2]});
  std::printf(
      "nu %.2f k* %.0e: %s (confidence %.2f), slope %.3f +- %.3f, t_c/T_bc %.2f, Z %.2f\n"
      "  %s\n",
      c.nu, c.kstar, regime_name(c.regime), c.confidence, c.evidence.slope, c.evidence.slope_se,
      c.evidence.contact_time_ratio, c.evidence.coordination, c.reason.c_str());
  return c;
}

}  // namespace

TEST(RegimePhysics, DiluteFlowAtLowSolidFractionIsInertialCollisional) {
  // nu = 0.5, k* = 1e6: stress independent of the stiffness (Bagnold): measured slope -1.00 +-
  // 0.02 (k* 3.2e5 .. 3.2e6; -0.97 +- 0.04 in another realisation, -1.03 +- 0.01 at N = 300).
  // Collisional, not non-collisional: t_c/T_bc = 1.11-1.12 (a contact lasts one binary
  // collision time) and Z = 0.14 (almost no particle has a lasting contact).
  const Classification c = classify_point(0);
  EXPECT_EQ(c.regime, Regime::inertial_collisional) << c.reason;
  EXPECT_LT(c.evidence.slope, -0.75);
  EXPECT_LT(c.evidence.contact_time_ratio, 1.3);
  EXPECT_LT(c.evidence.coordination, 0.5);
}

TEST(RegimePhysics, DenseFlowAtHighSolidFractionIsElasticQuasistatic) {
  // nu = 0.62, k* = 1e6: tau d/k independent of k*: slope -0.035 +- 0.013 (+0.02 +- 0.01 in
  // another realisation; N = 300: -0.00 +- 0.01), enduring contacts (t_c/T_bc = 140-155, Z = 5.7).
  const Classification c = classify_point(1);
  EXPECT_EQ(c.regime, Regime::elastic_quasistatic) << c.reason;
  EXPECT_GT(c.evidence.contact_time_ratio, 10);
  EXPECT_GT(c.evidence.coordination, 4);
}

TEST(RegimePhysics, SoftDenseFlowIsElasticInertial) {
  // nu = 0.6, k* = 1e3: elastic-inertial, not inertial-noncollisional. The slope is -0.22 +-
  // 0.01 (k* 316 .. 3162; -0.20 in another realisation, -0.23 +- 0.014 at N = 500): the stress
  // depends on the stiffness and on the shear rate, and is 50 s.e. from the inertial threshold
  // -0.75, so it is not an inertial flow (whose stress would not depend on k at all) whatever its
  // contact durations. Contacts endure (t_c/T_bc = 5.2, Z = 4.7: a force-chain network, not binary
  // collisions), as in Campbell's elastic-inertial regime. At this nu the slope never goes below
  // -0.3 (k* = 1e2 .. 3e3) and rises to -0.14 .. 0 from k* = 1e4 up (quasistatic).
  const Classification c = classify_point(2);
  EXPECT_EQ(c.regime, Regime::elastic_inertial) << c.reason;
  EXPECT_GT(c.evidence.contact_time_ratio, 2);
  EXPECT_GT(c.evidence.coordination, 4);
}

TEST(RegimePhysics, CoarseMapHasCampbellsStructure) {
  const FlowMap& m = coarse_map_batch().map;
  const std::size_t rows = m.values.size(), cols = m.kstars.size();
  auto family = [&](std::size_t i, std::size_t j) {
    return std::string(regime_family(m.at(i, j).classification.best));
  };
  std::printf("%s", map_to_csv(m).c_str());
  for (std::size_t i = rows; i-- > 0;) {
    std::printf("nu %.2f:", m.values[i]);
    for (std::size_t j = 0; j < cols; ++j)
      std::printf(" %-19s", regime_name(m.at(i, j).classification.regime));
    std::printf("\n");
  }
  for (std::size_t i = 0; i < rows; ++i)
    for (std::size_t j = 0; j < cols; ++j)
      EXPECT_NE(m.at(i, j).classification.regime, Regime::failed)
          << m.values[i] << " " << m.kstars[j] << ": " << m.at(i, j).classification.reason;
  // inertial at low nu from k* = 1e3 up. At k* = 1e2 the softest nu = 0.5 flow measured
  // slope -0.72 (k* 1e2 -> 1e3), i.e. at the elastic-inertial | inertial threshold: Campbell's
  // elastic-inertial regime reaches down in nu as k* falls, so either class is accepted there.
  for (std::size_t j = 1; j < cols; ++j) EXPECT_EQ(family(0, j), "inertial") << m.kstars[j];
  EXPECT_NE(family(0, 0), "elastic_quasistatic");
  // quasistatic only at the highest nu, and there at the largest k*
  for (std::size_t i = 0; i + 1 < rows; ++i)
    for (std::size_t j = 0; j < cols; ++j)
      EXPECT_NE(family(i, j), "elastic_quasistatic") << m.values[i] << " " << m.kstars[j];
  EXPECT_EQ(family(rows - 1, cols - 1), "elastic_quasistatic");
  // at high nu, elastic-inertial as k* falls: the smallest k* is elastic-inertial and the
  // classes go quasistatic -> elastic-inertial (never back) as k* falls
  EXPECT_EQ(family(rows - 1, 0), "elastic_inertial");
  bool left_quasistatic = false;
  for (std::size_t j = cols; j-- > 0;) {
    if (family(rows - 1, j) != "elastic_quasistatic") left_quasistatic = true;
    if (left_quasistatic) {
      EXPECT_NE(family(rows - 1, j), "elastic_quasistatic") << m.kstars[j];
    }
  }
  // no quasistatic point at lower nu than an inertial point at the same k*
  for (std::size_t j = 0; j < cols; ++j)
    for (std::size_t i = 0; i < rows; ++i)
      for (std::size_t h = i + 1; h < rows; ++h)
        EXPECT_FALSE(family(i, j) == "elastic_quasistatic" && family(h, j) == "inertial")
            << m.kstars[j];
  // the map has a quasistatic | elastic-inertial boundary on the top row between the columns
  bool boundary = false;
  for (const Boundary& b : m.boundaries)
    if (b.a == Regime::elastic_quasistatic && b.b == Regime::elastic_inertial) boundary = true;
  EXPECT_TRUE(boundary);
}
