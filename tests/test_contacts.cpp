// Contact dynamics against exact results of the scheme [MODEL §6, §10].
#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include <cmath>
#include <set>

#include "engine/packing.hpp"
#include "engine/setup.hpp"
#include "engine/world.hpp"

namespace gg {
namespace {

// A dry scene with explicit grains in a 2 mm cell, gravity off unless asked.
Scene listScene(double e, bool gravity = false) {
  Scene s;
  s.cell = {2e-3, 2e-3};
  s.grains.source = GrainSource::List;
  s.gravity.enabled = gravity;
  s.contacts.restitution = e;
  s.contacts.tolerance = 1e-10;
  s.time.h = 1e-5;
  return s;
}

World worldFor(Scene s, std::vector<GrainInit> list) {
  s.grains.list = std::move(list);
  return makeWorld(s, generateGrains(s));
}

// The rows store normals, 1/W and bias in float (32-byte rows, half the memory traffic of
// doubles), so an exact post-impact velocity is reproduced to float precision: 1e-6 relative.
constexpr double kFloatRows = 1e-6;

class Restitution : public ::testing::TestWithParam<double> {};

TEST_P(Restitution, DiscOnWallLeavesAtEv) {
  const double e = GetParam(), v = 0.3, d = 140e-6;
  World w = worldFor(listScene(e), {{1e-3, d / 2, d, 0.0, -v}});  // touching the floor
  step(w);
  EXPECT_NEAR(w.grains.v[0].y, e * v, kFloatRows * v) << "e = " << e;
  EXPECT_EQ(w.grains.v[0].x, 0.0);
}

TEST_P(Restitution, HeadOnPairLeavesAtEv) {
  const double e = GetParam(), v = 0.2, d = 140e-6;
  World w = worldFor(listScene(e), {{1e-3 - d / 2, 1e-3, d, v, 0}, {1e-3 + d / 2, 1e-3, d, -v, 0}});
  step(w);
  // Equal masses: each leaves with e v, momentum stays zero.
  EXPECT_NEAR(w.grains.v[0].x, -e * v, kFloatRows * v);
  EXPECT_NEAR(w.grains.v[1].x, e * v, kFloatRows * v);
  EXPECT_NEAR(w.grains.v[0].x + w.grains.v[1].x, 0.0, 1e-15);
}

INSTANTIATE_TEST_SUITE_P(Contacts, Restitution, ::testing::Values(0.0, 0.5, 1.0));

TEST(Contacts, FreeFallMatchesTheSchemeExactly) {
  Scene s = listScene(0.5, true);
  s.cell = {2e-3, 0.1};
  const double y0 = 0.09, v0 = 0.05, h = s.time.h, g = s.gravity.g;
  World w = worldFor(s, {{1e-3, y0, 140e-6, 0, v0}});
  const int n = 1000;
  for (int k = 0; k < n; ++k) step(w);
  // Symplectic Euler: v_n = v0 - n g h, y_n = y0 + n h v0 - g h^2 n (n + 1) / 2.
  const double y_exact = y0 + n * h * v0 - g * h * h * n * (n + 1) / 2.0;
  EXPECT_NEAR(w.grains.v[0].y, v0 - n * g * h, 1e-14);
  EXPECT_NEAR(w.grains.x[0].y, y_exact, 1e-14);  // 1000 additions of ~1e-6: round-off ~1e-16 m
  EXPECT_DOUBLE_EQ(w.t, n * h);
}

// A settled pile of 2000 deposited grains in a 7 mm cell.
World settledPile(ContactSolverKind solver = ContactSolverKind::Coloured) {
  Scene s;
  s.cell = {7e-3, 10e-3};
  s.grains.source = GrainSource::Deposit;
  s.grains.count = 2000;
  s.contacts.solver = solver;
  s.contacts.restitution = 0.5;
  s.rain.rest_speed = 1e-4;
  s.rain.max_time = 1.0;
  World w = makeWorld(s, generateGrains(s));
  PackingReport rep = settlePacking(w, {}, 100);
  EXPECT_TRUE(rep.at_rest) << "max speed " << rep.max_speed << " m/s after " << rep.t << " s";
  return w;
}

TEST(Contacts, StaticPileWallReactionsCarryTheWeight) {
  World w = settledPile();
  // Tighten the solve for the measurement: at rest, sum of wall impulses / h = total weight up to
  // the solver's residual, which 1e-10 puts far below the 1e-6 asked.
  w.scene.contacts.tolerance = 1e-10;
  w.scene.contacts.max_sweeps = 20000;
  for (int k = 0; k < 5; ++k) step(w);
  double weight = 0;
  for (std::size_t i = 0; i < w.grains.size(); ++i) weight += w.grains.mass(i) * w.scene.gravity.g;
  const Vec2 reaction = wallReaction(w);
  const Observables o = observe(w);
  std::printf("pile: %zu grains, %zu contacts, weight %.9e N, wall reaction y %.9e N (rel. diff %.2e), "
              "x %.2e N, max overlap %.3e d, sweeps %d\n",
              o.n_grains, o.n_contacts, weight, reaction.y, reaction.y / weight - 1, reaction.x,
              o.max_overlap / w.d_mean, o.sweeps);
  EXPECT_NEAR(reaction.y / weight, 1.0, 1e-6);
  EXPECT_NEAR(reaction.x / weight, 0.0, 1e-6);  // side walls push equally both ways
  EXPECT_LT(o.max_overlap, 1e-3 * w.d_mean);
}

TEST(Contacts, ColouringIsValid) {
  World w = settledPile();
  const ContactState &c = w.contacts;
  const Colouring &col = c.colouring;
  ASSERT_GE(col.parallelColours(), 3);
  for (int k = 0; k < col.parallelColours(); ++k) {
    std::set<int32_t> seen;
    for (uint32_t r = col.begin[k]; r < col.begin[k + 1]; ++r) {
      EXPECT_TRUE(seen.insert(c.rows[r].i).second) << "colour " << k << " shares grain " << c.rows[r].i;
      if (c.rows[r].j >= 0) EXPECT_TRUE(seen.insert(c.rows[r].j).second) << "colour " << k << " shares grain " << c.rows[r].j;
    }
  }
  EXPECT_EQ(col.begin.back(), c.rows.size());
  // A tiny budget forces an overflow colour; the parallel colours stay valid.
  std::vector<ContactRow> rows = c.rows, scratch;
  Colouring small;
  colourContacts(rows, w.grains.size(), 2, small, scratch);
  EXPECT_EQ(small.parallelColours(), 2);
  EXPECT_GT(small.overflowSize(), 0u);
  EXPECT_EQ(small.begin.back(), rows.size());
}

// A deposited heap settling for 400 steps: impacts and a contact network that carries load.
World settlingHeap(ContactSolverKind solver) {
  Scene s;
  s.cell = {4e-3, 6e-3};
  s.grains.source = GrainSource::Deposit;
  s.grains.count = 600;
  s.contacts.solver = solver;
  s.contacts.tolerance = 1e-9;
  s.contacts.max_sweeps = 20000;
  World w = makeWorld(s, generateGrains(s));
  for (int k = 0; k < 400; ++k) step(w);
  return w;
}

TEST(Contacts, SequentialAndColouredAgree) {
  World a = settlingHeap(ContactSolverKind::Sequential), b = settlingHeap(ContactSolverKind::Coloured);
  const Observables oa = observe(a), ob = observe(b);
  double ya = 0, yb = 0, dx = 0;
  for (std::size_t i = 0; i < a.grains.size(); ++i) {
    ya += a.grains.x[i].y;
    yb += b.grains.x[i].y;
    dx = std::max(dx, norm(a.grains.x[i] - b.grains.x[i]));
  }
  std::printf("sequential vs coloured: KE %.9e / %.9e J, mean vy %.9e / %.9e m/s, max |dx| %.2e d\n",
              oa.kinetic_energy, ob.kinetic_energy, oa.mean_vy, ob.mean_vy, dx / a.d_mean);
  // Velocities of a frictionless step are unique (strictly convex problem); the two sweep orders
  // reach them to the 1e-9 tolerance, so observables agree far inside 1e-6 relative.
  EXPECT_NEAR(oa.kinetic_energy / ob.kinetic_energy, 1.0, 1e-6);
  EXPECT_NEAR(oa.mean_vy, ob.mean_vy, 1e-6 * std::abs(ob.mean_vy) + 1e-12);
  EXPECT_NEAR(ya / yb, 1.0, 1e-9);
  EXPECT_LT(dx, 1e-6 * a.d_mean);
}

uint64_t hashAfterSteps(int threads) {
  tbb::task_arena arena(threads);
  uint64_t h = 0;
  arena.execute([&] {
    Scene s;
    s.cell = {4e-3, 6e-3};
    s.grains.source = GrainSource::Lattice;
    s.grains.count = 800;
    s.contacts.reorder_interval = 20;
    World w = makeWorld(s, generateGrains(s));
    for (int k = 0; k < 300; ++k) step(w);
    h = stateHash(w);
  });
  return h;
}

TEST(Contacts, StateHashRepeatsBitIdentically) {
  const uint64_t first = hashAfterSteps(2);
  EXPECT_EQ(first, hashAfterSteps(2));
  EXPECT_EQ(first, hashAfterSteps(1)) << "colouring and reductions must not depend on the worker count";
}

}  // namespace
}  // namespace gg
