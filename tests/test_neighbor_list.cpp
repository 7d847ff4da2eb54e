// The cell search in the sheared cell finds exactly the pairs the all-pairs oracle finds,
// at any Lees-Edwards offset, and the list is rebuilt only as the skin requires.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <tuple>

#include "engine/neighbor_list.hpp"
#include "engine/random.hpp"
#include "engine/run_impl.hpp"
#include "test_support.hpp"

using namespace regimemap::engine;

namespace {

std::set<std::tuple<int, int, int>> pairs_of(const std::vector<int>& start,
                                             const std::vector<int>& nbr,
                                             const std::vector<std::uint8_t>& image) {
  std::set<std::tuple<int, int, int>> s;
  for (std::size_t i = 0; i + 1 < start.size(); ++i)
    for (int k = start[i]; k < start[i + 1]; ++k) s.insert({int(i), nbr[k], image[k]});
  return s;
}

Particles random_gas(int n, double l, std::uint64_t seed) {
  Random rng(seed);
  Particles p;
  p.resize(n);
  for (int i = 0; i < n; ++i) {
    p.set_sphere(i, 0.5);
    p.pos[i] = {(rng.uniform() - 0.5) * l, (rng.uniform() - 0.5) * l, (rng.uniform() - 0.5) * l};
  }
  return p;
}

}  // namespace

TEST(NeighborList, CellSearchMatchesAllPairsAtAnyOffset) {
  for (double tilt : {0.0, 0.37, -0.49, 2.3}) {
    ShearBox box;
    box.lx = 9.0;
    box.ly = 8.0;
    box.lz = 7.5;
    box.tilt = tilt * box.lx;
    Particles p = random_gas(500, 8.0, 3);
    NeighborList nl;
    nl.build(p, box, 0.1, 2);
    ASSERT_FALSE(nl.brute_force_used);
    std::vector<int> s, nb;
    std::vector<std::uint8_t> im;
    NeighborList::all_pairs(p, box, 0.1, s, nb, im);
    EXPECT_EQ(pairs_of(nl.start, nl.nbr, nl.image), pairs_of(s, nb, im)) << "tilt " << tilt;
    EXPECT_GT(nl.nbr.size(), 500u);
    EXPECT_LE(std::abs(box.tilt), 0.5 * box.lx + 1e-12) << "tilt remapped into the cell";
  }
}

TEST(NeighborList, AffineShearAloneNeedsNoRebuildUntilSkinIsUsed) {
  // Particles advected exactly with u = gamma y x: only the cell's deformation counts, so the
  // list lasts about skin / cutoff strain, whatever the box height.
  for (double l : {8.0, 16.0}) {
    ShearBox box;
    box.lx = box.ly = box.lz = l;
    Particles p = random_gas(int(0.3 * l * l * l), l, 5);
    NeighborList nl;
    nl.build(p, box, 0.1, 1);
    const double cut = 1.0 + 0.1;
    double strain = 0;
    const double dstrain = 1e-4;
    while (!nl.needs_rebuild(p, box, 1) && strain < 1) {
      strain += dstrain;
      box.tilt += dstrain * box.ly;
      for (std::size_t i = 0; i < p.size(); ++i) p.pos[i].x += dstrain * p.pos[i].y;
    }
    EXPECT_NEAR(strain, 0.1 / cut, 2e-3) << "box " << l;
  }
}

class HistoryCarry : public ::testing::TestWithParam<bool> {};

TEST_P(HistoryCarry, HistoryFollowsPairsAcrossRebuildsWrapsAndSorts) {
  const bool sort = GetParam();
  ShearBox box;
  box.lx = box.ly = box.lz = 8.0;
  Particles p = random_gas(300, 8.0, 9);
  for (std::size_t i = 0; i < p.size(); ++i) p.id[i] = int(i);
  // a particle beyond the +y face (as between rebuilds) and a partner across the boundary
  p.pos[0] = {0.2, 4.05, 0.1};
  p.pos[1] = {0.2, 3.3, 0.1};
  NeighborList nl;
  nl.sort_min_particles = sort ? 0 : 1 << 30;
  nl.build(p, box, 0.1, 1);
  auto slot_of = [&](int id) {
    return int(std::find(p.id.begin(), p.id.end(), id) - p.id.begin());
  };
  p.pos[slot_of(0)] = {0.2, 4.05, 0.1};  // the build wrapped it; put it back outside
  p.vel[slot_of(0)] = {};
  // mark each pair's history with a value keyed by the particles' ids. The spring is the
  // tangential displacement of the listed first particle relative to the second, so it is
  // stored under the ordered pair (first id, second id) and changes sign when a sort lists the
  // pair the other way round.
  std::map<std::pair<int, int>, double> mark;
  for (std::size_t i = 0; i + 1 < nl.start.size(); ++i)
    for (int k = nl.start[i]; k < nl.start[i + 1]; ++k) {
      nl.hist[k].xi = {1.0 + k, 0, 0};
      mark[{p.id[i], p.id[nl.nbr[k]]}] = 1.0 + k;
    }
  ASSERT_TRUE(mark.count({0, 1}));
  box.tilt += 0.01;
  nl.build(p, box, 0.1, 1);
  EXPECT_LT(p.pos[slot_of(0)].y, 0.0) << "wrapped through the +y face";
  EXPECT_NEAR(p.vel[slot_of(0)].x, -box.shear_rate * box.ly, 1e-12) << "Lees-Edwards jump";
  int carried = 0, reversed = 0;
  for (std::size_t i = 0; i + 1 < nl.start.size(); ++i)
    for (int k = nl.start[i]; k < nl.start[i + 1]; ++k) {
      const int a = p.id[i], b = p.id[nl.nbr[k]];
      auto same = mark.find({a, b}), flipped = mark.find({b, a});
      const double want = same != mark.end()      ? same->second
                          : flipped != mark.end() ? -flipped->second
                                                  : 0.0;
      EXPECT_EQ(nl.hist[k].xi.x, want) << "pair " << a << "-" << b;
      carried += want != 0.0;
      reversed += flipped != mark.end();
    }
  EXPECT_GT(carried, 0.9 * mark.size());
  // (this small box may or may not reverse a pair; DenseShear below does, many times)
  std::printf("sort %d: %d of %d carried pairs listed the other way round\n", sort, reversed,
              carried);
  if (sort) {
    EXPECT_NE(p.id[0], 0) << "sorting really reordered the particles";
  }
}

INSTANTIATE_TEST_SUITE_P(Sorting, HistoryCarry, ::testing::Bool());

namespace {

// A dense sheared packing as the engine makes it (growth under shear, then friction on and
// 2000 more steps, so the tangential springs carry load), N above the spatial-sort threshold.
template <class Fn>
void with_dense_sheared_packing(int threads, Fn&& fn) {
  RunParams prm;
  prm.nu = 0.6;
  prm.kstar = 1e5;
  prm.particles = 1100;
  prm.growth_strain = 1.0;
  prm.threads = threads;
  const contact::ContactSpec spec = regimemap::test::spec_for("linear", prm.kstar, 0.7, 0.5);
  contact::with_contact_model(spec, [&](const auto& model) {
    auto su = detail::start_up(model, prm, spec, RunHooks{});
    for (int s = 0; s < 2000; ++s) su.sim.step();
    ASSERT_GT(su.sim.nl.builds, 20);
    fn(su.sim);
  });
}

// Touching pairs by brute force over all pairs and images, as unordered id pairs.
template <class Sim>
std::set<std::pair<int, int>> touching_by_brute_force(const Sim& sim) {
  std::set<std::pair<int, int>> out;
  const Particles& p = sim.p;
  const int n = static_cast<int>(p.size());
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j)
      for (int code = 0; code < 27; ++code) {
        const Vec3 s = sim.box.image_shift(image_nx(code), image_ny(code), image_nz(code));
        const double rs = p.radius[i] + p.radius[j];
        if (norm2(p.pos[i] - p.pos[j] - s) < rs * rs) out.insert(std::minmax(p.id[i], p.id[j]));
      }
  return out;
}

template <class Sim>
std::set<std::pair<int, int>> contacts_in_list(const Sim& sim) {
  std::set<std::pair<int, int>> out;
  for (std::size_t i = 0; i + 1 < sim.nl.start.size(); ++i)
    for (int k = sim.nl.start[i]; k < sim.nl.start[i + 1]; ++k)
      if (sim.nl.in_contact[k]) out.insert(std::minmax(sim.p.id[i], sim.p.id[sim.nl.nbr[k]]));
  return out;
}

}  // namespace

class DenseShear : public ::testing::TestWithParam<int> {};

// An extra list build (wrap, spatial sort, history carried over) between two steps is
// invisible to the physics: the next step's forces and torques on every particle are those of
// the run without it, to rounding. A tangential spring carried to the wrong pair, or with the
// wrong sign when the sort lists the pair the other way round, changes them by k_t xi.
TEST_P(DenseShear, AnExtraSortedRebuildChangesNoForce) {
  with_dense_sheared_packing(GetParam(), [](auto& a) {
    auto b = a;
    const std::vector<int> ids_before = b.p.id;
    b.nl.build(b.p, b.box, b.set.skin, b.set.threads);
    ASSERT_NE(b.p.id, ids_before) << "the extra build reordered the particles";
    a.step();
    b.step();
    const int n = static_cast<int>(a.p.size());
    std::vector<int> slot_b(n);
    for (int k = 0; k < n; ++k) slot_b[b.p.id[k]] = k;
    double fmax = 0, tmax = 0;
    for (int k = 0; k < n; ++k)
      fmax = std::max(fmax, std::sqrt(norm2(a.p.force[k]))),
      tmax = std::max(tmax, std::sqrt(norm2(a.p.torque[k])));
    double df = 0, dt = 0;
    for (int k = 0; k < n; ++k) {
      const int q = slot_b[a.p.id[k]];
      df = std::max(df, std::sqrt(norm2(a.p.force[k] - b.p.force[q])));
      dt = std::max(dt, std::sqrt(norm2(a.p.torque[k] - b.p.torque[q])));
    }
    std::printf("largest force %.3g, difference %.3g; torque %.3g, difference %.3g\n", fmax, df,
                tmax, dt);
    ASSERT_GT(tmax, 1e-3 * fmax) << "the springs carry load (friction is on)";
    EXPECT_LT(df, 1e-9 * fmax);
    EXPECT_LT(dt, 1e-9 * tmax);
  });
}

// The contact set the force loop sees is the true one at every list build (and between builds)
// of a sheared dense run with the spatial sort on: no touching pair is missing from the list,
// none is counted that does not touch.
TEST_P(DenseShear, ContactSetMatchesBruteForceAtEveryBuild) {
  with_dense_sheared_packing(GetParam(), [](auto& sim) {
    long builds = sim.nl.builds;
    int checked_builds = 0;
    for (int s = 0; s < 600; ++s) {
      sim.step();
      const bool built = sim.nl.builds != builds;
      builds = sim.nl.builds;
      if (!built && s % 25 != 0) continue;
      checked_builds += built;
      const auto truth = touching_by_brute_force(sim);
      ASSERT_EQ(contacts_in_list(sim), truth) << "step " << s << (built ? " (build)" : "");
      ASSERT_GT(truth.size(), sim.p.size()) << "dense: Z > 2";
    }
    EXPECT_GE(checked_builds, 5);
  });
}

INSTANTIATE_TEST_SUITE_P(Threads, DenseShear, ::testing::Values(1, 2));
