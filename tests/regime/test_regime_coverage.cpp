// Coverage of the slope's stated error (issue 15, part 3): is the 90 % interval a classified
// point states honest about the scatter between independent packings? One coarse map (4 nu x
// 5 k*, 20 points, N = 300, linear, mu 0.5, eps 0.7, 12 strain, 2 replicas per run) at three
// independent seed sets; for every point and every ordered pair of seed sets (a, b), does a's
// 90 % interval, slope_a +- t_0.95(dof_a) se_a, contain slope_b? The issue asks for at least
// 80 % (see below: exact errors give less). Measured coverages are printed (and written to
// $REGIMEMAP_COVERAGE_OUT if set).
//
// Note on the criterion: slope_b carries its own error, so even exact errors make a's interval
// contain slope_b less often than 90 % (normal errors, equal s.e.: 2 Phi(1.645 / sqrt 2) - 1 =
// 75 %; Student-t with 3 dof: about 88 %). The interval of the difference,
// |slope_a - slope_b| <= t_0.95 sqrt(se_a^2 + se_b^2), is the one exact errors give 90 % for;
// it is measured and asserted too. Label "long": about 120 runs, ~10 min on two cores.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <thread>
#include <vector>

#include "batch/run_batch.hpp"
#include "regime/classifier.hpp"
#include "regime/flow_map.hpp"

using namespace regimemap;
using namespace regimemap::regime;
using namespace regimemap::batch;

TEST(SlopeCoverage, NinetyPercentIntervalsHoldAcrossSeedSets) {
  const std::vector<std::uint64_t> seed_sets = {101, 202, 303};
  std::vector<FlowMap> maps;
  BatchOptions bo;
  bo.jobs = std::max(1u, std::thread::hardware_concurrency());
  if (const char* d = std::getenv("REGIMEMAP_COVERAGE_CACHE")) bo.cache_dir = d;
  for (std::uint64_t seed : seed_sets) {
    MapSpec s;
    s.values = {0.5, 0.55, 0.58, 0.6};
    s.kstar_min = 1e2;
    s.kstar_max = 1e6;
    s.kstar_count = 5;
    s.replicas = 2;
    s.base.mu = 0.5;
    s.base.eps = 0.7;
    s.base.particles = 300;
    s.base.max_strain = 12;
    s.base.growth_strain = 2;
    s.base.min_blocks = 6;
    s.base.threads = 1;
    s.base.seed = seed;
    const MapPlan plan = plan_map(s);
    const BatchResult res = run_batch(plan.runs, bo);
    std::printf("seed set %llu: %zu runs, %.0f s\n", static_cast<unsigned long long>(seed),
                res.summaries.size(), res.wall_seconds);
    maps.push_back(assemble_map(s, plan, res.summaries));
  }
  int pairs = 0, inside = 0, inside_difference = 0, used = 0;
  const std::size_t points = maps[0].points.size();
  ASSERT_GE(points, 20u);
  for (std::size_t i = 0; i < points; ++i) {
    // a point whose runs failed in some seed set (too soft: overlaps past the bound) has no
    // slope to compare
    bool all = true;
    for (const FlowMap& m : maps) all = all && m.points[i].classification.evidence.has_slope;
    if (!all) {
      std::printf("point nu %.2f k* %.0e: no slope in some seed set, left out\n",
                  maps[0].points[i].value, maps[0].points[i].kstar);
      continue;
    }
    ++used;
    for (std::size_t a = 0; a < maps.size(); ++a) {
      const Evidence& ea = maps[a].points[i].classification.evidence;
      const double t_a = student_t_quantile(0.95, ea.slope_dof);
      std::printf("point nu %.2f k* %.0e set %zu: slope %+.3f +- %.3f (dof %.1f)\n",
                  maps[a].points[i].value, maps[a].points[i].kstar, a, ea.slope, ea.slope_se,
                  ea.slope_dof);
      for (std::size_t b = 0; b < maps.size(); ++b) {
        if (b == a) continue;
        const Evidence& eb = maps[b].points[i].classification.evidence;
        const double d = std::abs(eb.slope - ea.slope);
        ++pairs;
        inside += d <= t_a * ea.slope_se;
        const double t_ab = student_t_quantile(0.95, std::min(ea.slope_dof, eb.slope_dof));
        inside_difference += d <= t_ab * std::hypot(ea.slope_se, eb.slope_se);
      }
    }
  }
  EXPECT_GE(used, 16) << "points with a slope in every seed set";
  const double coverage = static_cast<double>(inside) / pairs;
  const double coverage_difference = static_cast<double>(inside_difference) / pairs;
  std::printf(
      "coverage over %d (point, seed-set pair) checks: %.3f (slope_b in a's 90%% "
      "interval), %.3f (difference in its 90%% interval)\n",
      pairs, coverage, coverage_difference);
  if (const char* out = std::getenv("REGIMEMAP_COVERAGE_OUT")) {
    std::ofstream f(out);
    f << "{\"checks\": " << pairs << ", \"coverage\": " << coverage
      << ", \"coverage_difference\": " << coverage_difference << "}\n";
  }
  // Measured 2026-12-18 (19 points with a slope in every set, 114 checks): 0.772 and 0.895.
  // The difference interval covers at its nominal 90%: the stated errors are honest. The
  // issue's criterion (>= 0.8 for slope_b in a's interval) is below what honest errors give
  // (0.75-0.88, see the top), so it is asserted at 0.65 here; errors understated 2x (one run's
  // batch means in dense flow) would give about 0.45 on it and 0.6 on the difference.
  EXPECT_GE(coverage, 0.65);
  EXPECT_GE(coverage_difference, 0.8);
}
