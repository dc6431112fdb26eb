// Removal of initial overlaps [engine/overlap_removal.hpp, docs/MODEL.md §8]: the least mass-weighted
// displacement that opens every overlap (analytic on pairs and a wall), the stored flip-small packing
// left without overlaps, velocities untouched, and the same bits for any worker count.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>

#include "engine/overlap_removal.hpp"
#include "engine/world.hpp"
#include "io/scene_file.hpp"
#include "tools/driver/initial_grains.hpp"

namespace gg {
namespace {

Grains withMasses(Grains g, double density) {
  g.density = density;
  for (std::size_t i = 0; i < g.size(); ++i) g.inv_mass[i] = 1.0 / (density * Grains::sphereVolume(g.radius[i]));
  return g;
}

// Largest overlap over all pairs and the four walls, by brute force (independent of the detection).
double bruteForceOverlap(const Grains &g, const CellBox &box) {
  double worst = 0;
  for (std::size_t i = 0; i < g.size(); ++i) {
    const double r = g.radius[i];
    worst = std::max({worst, r - g.x[i].x, g.x[i].x + r - box.width, r - g.x[i].y, g.x[i].y + r - box.height});
    for (std::size_t j = i + 1; j < g.size(); ++j) {
      const Vec2 d = g.x[j] - g.x[i];
      if (std::fabs(d.x) > 3 * r || std::fabs(d.y) > 3 * r) continue;
      worst = std::max(worst, r + g.radius[j] - norm(d));
    }
  }
  return worst;
}

TEST(OverlapRemoval, PairSeparatesInverselyToMassAndAWallPushesTheWholeOverlap) {
  // Two discs overlapping by delta along x, radii 70 and 50 um (masses as r^3): the least
  // M-norm displacement that opens the pair moves each along the line of centres by delta times the
  // other's share of the inverse masses. A third disc overlaps the floor by delta: it moves up by
  // delta. Linear in delta up to the gap's curvature, ~delta^2 / r ~ 1e-12 relative here.
  const CellBox box{0.01, 0.01};
  const double r1 = 70e-6, r2 = 50e-6, delta = 1e-8;
  Grains g;
  g.add({0.005, 0.005}, r1, {0.1, -0.2});
  g.add({0.005 + r1 + r2 - delta, 0.005}, r2);
  g.add({0.002, r1 - delta}, r1);
  g = withMasses(g, 1050.0);
  const Grains before = g;
  const OverlapRemovalStats st = removeOverlaps(g, box, true, 2 * r1, 1e-14);
  ASSERT_TRUE(st.converged);
  EXPECT_NEAR(st.overlap_before, delta, 1e-15);
  EXPECT_LE(st.overlap_after, 1e-14);
  const double w1 = g.inv_mass[0], w2 = g.inv_mass[1];
  EXPECT_NEAR(before.x[0].x - g.x[0].x, delta * w1 / (w1 + w2), 1e-6 * delta);
  EXPECT_NEAR(g.x[1].x - before.x[1].x, delta * w2 / (w1 + w2), 1e-6 * delta);
  EXPECT_NEAR(g.x[0].y, before.x[0].y, 1e-18);
  EXPECT_NEAR(g.x[2].y - before.x[2].y, delta, 1e-6 * delta);
  EXPECT_EQ(g.v[0].x, 0.1);  // velocities are not touched
  EXPECT_EQ(g.v[0].y, -0.2);
}

TEST(OverlapRemoval, StoredPackingIsLeftWithoutOverlapsTheSameForAnyWorkerCount) {
  // flip-small's stored packing carries settling overlaps of up to ~4e-8 m (3e-4 d). Asked for
  // 1e-6 d_max, the removal must reach it (checked by brute force over all pairs and walls), move no
  // grain by more than 1e-2 d (it only opens overlaps: the column expands by their sum over ~100
  // layers, ~1e-6 m), and give the same positions with 1 and 2 workers.
  Scene s = loadScene("flip-small");
  const Grains g0 = withMasses(initialGrains(s), s.grains.density);
  double d_max = 0;
  for (double r : g0.radius) d_max = std::max(d_max, 2 * r);
  const double before = bruteForceOverlap(g0, s.cell);
  EXPECT_GT(before, 1e-8);
  std::vector<Grains> out;
  for (int workers : {1, 2}) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, workers);
    Grains g = g0;
    const OverlapRemovalStats st = removeOverlaps(g, s.cell, true, d_max, 1e-6 * d_max);
    EXPECT_TRUE(st.converged);
    EXPECT_LE(st.max_displacement, 1e-2 * d_max);
    EXPECT_LE(bruteForceOverlap(g, s.cell), 1e-6 * d_max);
    out.push_back(g);
  }
  for (std::size_t i = 0; i < g0.size(); ++i) {
    ASSERT_EQ(out[0].x[i].x, out[1].x[i].x) << i;
    ASSERT_EQ(out[0].x[i].y, out[1].x[i].y) << i;
  }
}

TEST(OverlapRemoval, SceneFieldRunsItBeforeTheGasSmooths) {
  // grains.overlap_removal > 0 (the flip scenes' 1e-6): makeWorld removes the overlaps and records
  // what it did; 0 leaves the grains as given.
  Scene s = loadScene("flip-small");
  EXPECT_EQ(s.grains.overlap_removal, 1e-6);
  World w = makeWorld(s, initialGrains(s));
  EXPECT_GE(w.overlap_removal.passes, 1);
  EXPECT_TRUE(w.overlap_removal.converged);
  EXPECT_LE(w.overlap_removal.overlap_after, 1e-6 * w.d_max);
  Scene off = loadScene("flip-small", {"grains.overlap_removal=0"});
  World w0 = makeWorld(off, initialGrains(off));
  EXPECT_EQ(w0.overlap_removal.passes, 0);
}

}  // namespace
}  // namespace gg
