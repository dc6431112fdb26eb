// The gas phase inside the composed step [docs/MODEL.md §7]: the stages appear only with gas on, a dry world
// holds no grid, and the coupled step behaves physically (a column over an air gap falls slower than
// without gas while compressing the gap).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "engine/world.hpp"

namespace gg {
namespace {

// A square lattice of 140 um discs (spacing 147 um) filling the cell from y0 to the lid.
Grains columnOverGap(const CellBox &box, double y0) {
  Grains g;
  const double r = 70e-6, s = 147e-6;
  for (double y = y0 + r; y <= box.height - r; y += s)
    for (double x = r + 1e-6; x <= box.width - r; x += s) g.add({x, y}, r);
  return g;
}

Scene columnScene(bool gas) {
  Scene s;
  s.cell = {0.0042, 0.0056};  // 12 x 16 nodes of 0.35 mm
  const Grains g = columnOverGap(s.cell, 2e-3);
  for (std::size_t i = 0; i < g.size(); ++i) s.grains.list.push_back({g.x[i].x, g.x[i].y, 2 * g.radius[i]});
  s.name = "gas-column-test";
  s.grains.source = GrainSource::List;
  s.grains.density = 1050;
  s.gas.enabled = gas;
  s.gas.nodes_across = 12;
  s.time.h = 1e-5;
  return s;
}

TEST(GasWorld, DryWorldHasNoGrid) {
  const Scene s = columnScene(false);
  World w = makeWorld(s, columnOverGap(s.cell, 2e-3));
  EXPECT_EQ(w.gas, nullptr);
  const std::vector<Stage> st = composedStages(w);
  for (Stage x : {Stage::Smooth, Stage::Pressure, Stage::PressureForce})
    EXPECT_EQ(std::count(st.begin(), st.end(), x), 0) << stageName(x);
}

TEST(GasWorld, ColumnOverAirGapFallsSlowerThanDry) {
  // 3 ms of the flipped-column situation: the grains above the gap start falling; the gas in the gap
  // is compressed (p_bottom > 0), and the pressure gradient through the column holds it back, so
  // its mean velocity stays well below the dry free fall g t. The gas mass drifts only through the
  // moving grains (docs/MODEL.md §10: reported, small).
  const Scene wet = columnScene(true), dry = columnScene(false);
  World w = makeWorld(wet, columnOverGap(wet.cell, 2e-3));
  World d = makeWorld(dry, columnOverGap(dry.cell, 2e-3));
  ASSERT_NE(w.gas, nullptr);
  const double m0 = observe(w).gas_mass;
  for (int n = 0; n < 300; ++n) {
    step(w);
    step(d);
    ASSERT_TRUE(w.profile.pressure_ok) << "step " << n << ": " << w.profile.pressure_message;
  }
  const Observables ow = observe(w), od = observe(d);
  const double t = ow.t;
  std::printf("  t = %.4f s: mean vy wet %.4e m/s, dry %.4e m/s (-g t = %.4e); p_bottom %.2f Pa, p_top %.2f Pa, "
              "gas mass drift %.3e\n",
              t, ow.mean_vy, od.mean_vy, -9.81 * t, ow.p_bottom, ow.p_top, (ow.gas_mass - m0) / m0);
  // Dry: free fall to within contact effects (the column falls as a block): within 5 % of -g t.
  EXPECT_NEAR(od.mean_vy / (-9.81 * t), 1.0, 0.05);
  // Wet: the gas slows the fall (a sign error in the force would speed it up): less than 90 % of dry.
  EXPECT_LT(ow.mean_vy, 0.0);
  EXPECT_GT(ow.mean_vy, 0.9 * od.mean_vy);
  EXPECT_GT(ow.p_bottom, 0.0);
  // Gas mass drifts through the non-conservative form (1) with moving grains only. sum phi l^2 is
  // constant (smoothing conserves area), so the drift is the change of sum phi p l^2 over
  // sum phi P l^2: |p| ~ 10 Pa puts a grossly wrong scheme at ~1e-4; measured ~7e-9; bound 1e-6.
  EXPECT_LT(std::abs(ow.gas_mass - m0) / m0, 1e-6);
  EXPECT_GT(ow.pressure_iters, 0);
}

}  // namespace
}  // namespace gg
