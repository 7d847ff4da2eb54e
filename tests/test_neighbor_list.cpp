// The cell search in the sheared cell finds exactly the pairs the all-pairs oracle finds,
// at any Lees-Edwards offset, and the list is rebuilt only as the skin requires.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <set>
#include <tuple>

#include "engine/neighbor_list.hpp"
#include "engine/random.hpp"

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
  // mark each pair's history with a value keyed by the particles' ids
  std::map<std::pair<int, int>, double> mark;
  for (std::size_t i = 0; i + 1 < nl.start.size(); ++i)
    for (int k = nl.start[i]; k < nl.start[i + 1]; ++k) {
      const auto key = std::minmax(p.id[i], p.id[nl.nbr[k]]);
      nl.hist[k].xi = {1.0 + k, 0, 0};
      mark[key] = 1.0 + k;
    }
  ASSERT_TRUE(mark.count({0, 1}));
  box.tilt += 0.01;
  nl.build(p, box, 0.1, 1);
  EXPECT_LT(p.pos[slot_of(0)].y, 0.0) << "wrapped through the +y face";
  EXPECT_NEAR(p.vel[slot_of(0)].x, -box.shear_rate * box.ly, 1e-12) << "Lees-Edwards jump";
  int carried = 0;
  for (std::size_t i = 0; i + 1 < nl.start.size(); ++i)
    for (int k = nl.start[i]; k < nl.start[i + 1]; ++k) {
      auto it = mark.find(std::minmax(p.id[i], p.id[nl.nbr[k]]));
      EXPECT_EQ(nl.hist[k].xi.x, it == mark.end() ? 0.0 : it->second);
      carried += it != mark.end();
    }
  EXPECT_GT(carried, 0.9 * mark.size());
  if (sort) {
    EXPECT_NE(p.id[0], 0) << "sorting really reordered the particles";
  }
}

INSTANTIATE_TEST_SUITE_P(Sorting, HistoryCarry, ::testing::Bool());
