// Contact dynamics against exact results of the scheme [docs/MODEL.md §6, §10].
#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include <cmath>
#include <cstring>
#include <set>

#include "engine/setup.hpp"
#include "core/workers.hpp"
#include "engine/world.hpp"
#include "solvers/contact/contact_error.hpp"
#include "tests/test_contact_scenes.hpp"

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

// The whole-vector solvers reproduce the exact impacts too. One row: Jacobi's error shrinks by
// |1 - omega| = 0.8 per sweep (mass-split step = w_inv for one row), APGD's first step t = 1/L_0
// with L_0 = N is exact. The float rows bound the agreement as for Gauss-Seidel.
class WholeVectorRestitution : public ::testing::TestWithParam<ContactSolverKind> {};

TEST_P(WholeVectorRestitution, HeadOnPairAndDiscOnWallLeaveAtEv) {
  const double v = 0.2, d = 140e-6;
  for (double e : {0.0, 0.5, 1.0}) {
    Scene s = listScene(e);
    s.contacts.solver = GetParam();
    World pair = worldFor(s, {{1e-3 - d / 2, 1e-3, d, v, 0}, {1e-3 + d / 2, 1e-3, d, -v, 0}});
    step(pair);
    ASSERT_EQ(pair.contacts.rows.size(), 1u);
    EXPECT_NEAR(pair.grains.v[0].x, -e * v, kFloatRows * v) << "e = " << e;
    EXPECT_NEAR(pair.grains.v[1].x, e * v, kFloatRows * v) << "e = " << e;
    EXPECT_NEAR(pair.grains.v[0].x + pair.grains.v[1].x, 0.0, 1e-15) << "e = " << e;
    EXPECT_TRUE(pair.profile.contacts_converged);
    World wall = worldFor(s, {{1e-3, d / 2, d, 0.0, -v}});
    step(wall);
    EXPECT_NEAR(wall.grains.v[0].y, e * v, kFloatRows * v) << "e = " << e;
    EXPECT_EQ(wall.grains.v[0].x, 0.0);
  }
}

INSTANTIATE_TEST_SUITE_P(Contacts, WholeVectorRestitution,
                         ::testing::Values(ContactSolverKind::Jacobi, ContactSolverKind::Apgd),
                         [](const auto &p) { return p.param == ContactSolverKind::Jacobi ? "jacobi" : "apgd"; });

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

// A static pile of equal discs in a triangular stacking between walls that fit the even rows
// exactly (even rows `across` discs touching wall to wall, odd rows one fewer in the grooves),
// dropped from a 1e-6 d gap per layer and settled for 200 steps (2 ms). Frictionless discs can only
// be static in such a stacking or a jammed one; a deposited random pile of frictionless discs keeps
// rearranging for tenths of a second.
struct PileShape {
  int across = 21, rows = 102;                  // 2 100 grains, 102 layers
  double tolerance = 1e-4, relaxation = 1.8;    // the scene defaults
  int max_sweeps = 2000;
};

World staticPile(PileShape shape = {}, ContactSolverKind solver = ContactSolverKind::Coloured) {
  const double d = 140e-6, gap = 1e-6 * d;
  Scene s;
  s.cell = {shape.across * d, shape.rows * d};
  s.grains.source = GrainSource::List;
  s.grains.d_min = s.grains.d_max = d;
  s.contacts.solver = solver;
  s.contacts.restitution = 0.5;
  s.contacts.tolerance = shape.tolerance;
  s.contacts.relaxation = shape.relaxation;
  s.contacts.max_sweeps = shape.max_sweeps;
  const double dy = d * std::sqrt(3.0) / 2 + gap;
  for (int r = 0; r < shape.rows; ++r)
    for (int k = 0; k < shape.across - r % 2; ++k)
      s.grains.list.push_back({(k + 0.5 + 0.5 * (r % 2)) * d, d / 2 + gap + r * dy, d});
  World w = makeWorld(s, generateGrains(s));
  for (int k = 0; k < 200; ++k) step(w);  // the gaps (~1e-4 d in all) close and the pile comes to rest
  return w;
}

TEST(Contacts, StaticPileStaysAtRest) {
  World w = staticPile();
  const Observables o = observe(w);
  std::printf("pile: %zu grains, %zu contacts, max overlap %.3e d, max speed %.2e m/s, sweeps %d\n", o.n_grains,
              o.n_contacts, o.max_overlap / w.d_mean, o.max_speed, o.sweeps);
  EXPECT_GE(o.n_grains, 2000u);
  EXPECT_LT(o.max_overlap, 1e-3 * w.d_mean);
  // Gravity adds g h = 1e-4 m/s per step: a pile that carries its weight stays far below that.
  EXPECT_LT(o.max_speed, 0.1 * w.scene.gravity.g * w.scene.time.h);
}

// Momentum balance of one step: the wall impulses equal M g h minus the pile's momentum change, so
// the reactions carry the weight to 1e-6 only if the pile is at rest to ~1e-6 g h in every step,
// i.e. the solve converges far below the default tolerance. Two choices make that reachable:
// - a wide, low pile (2 010 grains in 20 layers): Gauss-Seidel moves a load about one layer per
//   sweep, so sweeps per decade grow with the square of the height (21 x 102 at tol 1e-7 hit a
//   100 000-sweep cap for the first 10 steps);
// - no over-relaxation: on this pile at tol 1e-8 projected SOR with w = 1.5 and 1.8 hit a 5 000-
//   sweep cap in every step and left it moving at 1e-5 relative (HARD_CASES.md, Findings), w = 1
//   converges in <= ~600 sweeps.
// Measured at tol 1e-8: per-step reaction within 4.9e-7 of the weight, mean 9.5e-10.
TEST(Contacts, StaticPileWallReactionsCarryTheWeight) {
  World w = staticPile({.across = 101, .rows = 20, .tolerance = 1e-8, .relaxation = 1.0, .max_sweeps = 100000});
  double weight = 0;
  for (std::size_t i = 0; i < w.grains.size(); ++i) weight += w.grains.mass(i) * w.scene.gravity.g;
  const int n = 200;
  Vec2 sum{};
  double worst_y = 0, worst_x = 0;
  int max_sweeps = 0;
  for (int k = 0; k < n; ++k) {
    step(w);
    const Vec2 r = wallReaction(w);
    sum += r;
    worst_y = std::max(worst_y, std::abs(r.y / weight - 1));
    worst_x = std::max(worst_x, std::abs(r.x / weight));
    max_sweeps = std::max(max_sweeps, w.profile.sweeps);
  }
  const Vec2 mean = (1.0 / n) * sum;
  const Observables o = observe(w);
  std::printf("pile: %zu grains, weight %.9e N, over %d steps: mean reaction y %.9e N (rel. diff %.2e), worst step "
              "%.2e; x: mean %.2e, worst step %.2e of the weight; max overlap %.2e d, sweeps <= %d\n",
              o.n_grains, weight, n, mean.y, mean.y / weight - 1, worst_y, mean.x / weight, worst_x, o.max_overlap / w.d_mean,
              max_sweeps);
  EXPECT_GE(o.n_grains, 2000u);
  EXPECT_LT(o.max_overlap, 1e-3 * w.d_mean);
  EXPECT_LT(worst_y, 1e-6);  // every step, not only on average
  EXPECT_NEAR(mean.y / weight, 1.0, 1e-6);
  // Sideways the two walls' large opposite pushes cancel: the sum sloshes by a few 1e-6 of the
  // weight from step to step (2.7e-6 measured) and averages out.
  EXPECT_NEAR(mean.x / weight, 0.0, 1e-6);
}

// The stall of Findings 8 (over-relaxed GS on a pile at rest at tight tolerance hits the cap in
// every step, and so do the neighbouring w of the adaptive ladder: its probes see no difference)
// is left by the adaptive controller's back-off: after consecutive capped solves it steps w down
// until solves converge.
TEST(Contacts, AdaptiveRelaxationLeavesTheStallOfAPileAtRest) {
  World w = staticPile({.across = 101, .rows = 20, .tolerance = 1e-8, .relaxation = 1.0, .max_sweeps = 100000});
  w.scene.contacts.relaxation = 1.8;
  w.scene.contacts.max_sweeps = 5000;
  w.scene.contacts.adaptive_relaxation = true;
  int capped_first = 0, capped_last = 0, last_sweeps = 0;
  const int n = 70;
  for (int k = 0; k < n; ++k) {
    step(w);
    if (k < 4) capped_first += !w.profile.contacts_converged;
    if (k >= n - 10) {
      capped_last += !w.profile.contacts_converged;
      last_sweeps = std::max(last_sweeps, w.profile.sweeps);
    }
  }
  const RelaxationControl &r = w.contacts.relax;
  std::printf("pile, adaptive from w = 1.8: %d of the first 4 solves capped, %d of the last 10 (<= %d sweeps); now "
              "w = %.4g after %d moves\n",
              capped_first, capped_last, last_sweeps, RelaxationControl::omega(1.8, r.level), r.moves);
  EXPECT_GE(capped_first, 2);  // the stall is there at the start
  EXPECT_EQ(capped_last, 0);
  EXPECT_LT(r.level, 0);
}

using testing_support::settlingHeap;

TEST(Contacts, ColouringIsValid) {
  World w = settlingHeap();
  const ContactState &c = w.contacts;
  const ColourLayout &col = std::get<ColourLayout>(c.layout);
  ASSERT_GE(col.parallelColours(), 3);
  for (int k = 0; k < col.parallelColours(); ++k) {
    std::set<int32_t> seen;
    for (uint32_t r = col.begin[k]; r < col.begin[k + 1]; ++r) {
      EXPECT_TRUE(seen.insert(c.rows[r].i).second) << "colour " << k << " shares grain " << c.rows[r].i;
      if (c.rows[r].j >= 0) {
        EXPECT_TRUE(seen.insert(c.rows[r].j).second) << "colour " << k << " shares grain " << c.rows[r].j;
      }
    }
  }
  EXPECT_EQ(col.begin.back(), c.rows.size());
  // A tiny budget forces an overflow colour; the parallel colours stay valid.
  std::vector<ContactRow> rows = c.rows, scratch;
  ColourLayout small;
  colourContacts(rows, w.grains.size(), 2, small, scratch);
  EXPECT_EQ(small.parallelColours(), 2);
  EXPECT_GT(small.overflowSize(), 0u);
  EXPECT_EQ(small.begin.back(), rows.size());
}

// The banded colouring: every range of one band and colour shares no grain, bands b and b + 2 share
// no grain, the ranges tile the rows in order, and the rows are a permutation of the detected ones.
// With a budget of 2 colours each band gets an overflow slot, which only its own band touches.
TEST(Contacts, BandColouringIsValid) {
  const World heap = settlingHeap();
  // One step from the heap with the given solver settings: its rows as that solver's colour stage left them.
  auto stepWith = [&](ContactSolverKind kind, int budget) {
    Scene s = heap.scene;
    s.contacts.solver = kind;
    s.contacts.bands = 4;
    s.contacts.max_colours = budget;
    World w = makeWorld(s, heap.grains);
    w.t = heap.t;
    w.step = heap.step;
    w.contacts.warm = heap.contacts.warm;
    step(w);
    return w;
  };
  auto pairs = [](const std::vector<ContactRow> &rows) {
    std::vector<std::pair<int32_t, int32_t>> p;
    for (const ContactRow &r : rows) p.emplace_back(r.i, r.j);
    std::sort(p.begin(), p.end());
    return p;
  };
  const World ref = stepWith(ContactSolverKind::Coloured, 32);
  for (int budget : {32, 2}) {
    const World w = stepWith(ContactSolverKind::Banded, budget);
    const std::vector<ContactRow> &rows = w.contacts.rows;
    const BandColourLayout &col = std::get<BandColourLayout>(w.contacts.layout);
    ASSERT_EQ(col.slots, budget + 1);
    ASSERT_EQ(col.begin.size(), 4u * col.slots + 1);
    EXPECT_EQ(col.begin.front(), 0u);
    EXPECT_EQ(col.begin.back(), rows.size());
    EXPECT_TRUE(std::is_sorted(col.begin.begin(), col.begin.end()));
    std::vector<std::set<int32_t>> band_grains(4);
    std::size_t overflow = 0;
    for (std::size_t k = 0; k + 1 < col.begin.size(); ++k) {
      const int band = static_cast<int>(k / col.slots);
      const bool is_overflow = k % col.slots == std::size_t(col.slots - 1);
      std::set<int32_t> seen;
      for (uint32_t r = col.begin[k]; r < col.begin[k + 1]; ++r) {
        overflow += is_overflow;
        for (int32_t g : {rows[r].i, rows[r].j}) {
          if (g < 0) continue;
          band_grains[band].insert(g);
          if (!is_overflow) {
            EXPECT_TRUE(seen.insert(g).second) << "band " << band << " colour " << k % col.slots << " shares grain " << g;
          }
        }
      }
    }
    for (int b = 0; b + 2 < 4; ++b)
      for (int32_t g : band_grains[b])
        EXPECT_EQ(band_grains[b + 2].count(g), 0u) << "bands " << b << " and " << b + 2 << " share grain " << g;
    EXPECT_EQ(pairs(rows), pairs(ref.contacts.rows)) << "budget " << budget << ": not the detected rows";
    std::printf("band colouring, budget %d: %zu rows in 4 bands (%zu, %zu, %zu, %zu grains), %zu in overflow slots\n",
                budget, rows.size(), band_grains[0].size(), band_grains[1].size(), band_grains[2].size(),
                band_grains[3].size(), overflow);
    for (const auto &g : band_grains) EXPECT_GT(g.size(), 20u);
    if (budget == 2) {
      EXPECT_GT(overflow, 0u);
    }
  }
}

// `start` continued for `steps` steps with another solver at tolerance 1e-10 (warm start kept).
// The vector kernel of the coloured sweep (four rows at once) against the one-row kernel on the
// same rows: the same operations in the same order, so impulses, velocities and the sweep count
// must agree to the last bit, with a wall row among every few groups of four and with an overflow
// colour (a colour budget of 2), whose rows share grains and must go one at a time.
TEST(Contacts, VectorSweepKernelIsBitIdenticalToScalar) {
  if (bestSweepKernel() == SweepKernel::Scalar) GTEST_SKIP() << "this CPU runs the scalar kernel only";
  const World w = settlingHeap();
  const ContactState &c = w.contacts;
  std::size_t walls = 0;
  for (const ContactRow &r : c.rows) walls += r.j < 0;
  ASSERT_GT(walls, 0u);
  ContactSolveParams prm;
  prm.tolerance = 1e-10;
  prm.max_sweeps = 5000;
  prm.relaxation = 1.8;
  std::vector<ContactRow> recoloured = c.rows, scratch;
  ColourLayout small;
  colourContacts(recoloured, w.grains.size(), 2, small, scratch);
  ASSERT_GT(small.overflowSize(), 0u);
  struct Case { const char *name; const std::vector<ContactRow> &rows; const ColourLayout &col; };
  for (const Case &cs : {Case{"scene colouring", c.rows, std::get<ColourLayout>(c.layout)}, Case{"budget 2", recoloured, small}}) {
    std::vector<ContactRow> rs = cs.rows, rv = cs.rows;
    for (ContactRow &r : rs) r.p = 0;
    for (ContactRow &r : rv) r.p = 0;
    std::vector<Vec2> vs = w.grains.v, vv = w.grains.v;
    for (Vec2 &v : vs) v.y -= 1e-4;  // an impulse to resolve: one step of gravity
    for (Vec2 &v : vv) v.y -= 1e-4;
    const ContactSolveStats ss = ColouredGS(SweepKernel::Scalar).solve(rs, cs.col, vs, w.grains.inv_mass, prm);
    const ContactSolveStats sv = ColouredGS(SweepKernel::Avx2).solve(rv, cs.col, vv, w.grains.inv_mass, prm);
    std::printf("%s: %zu rows (%zu walls), %d colours + %u overflow: %d / %d sweeps, residual %.17g / %.17g\n",
                cs.name, rs.size(), walls, cs.col.parallelColours(), cs.col.overflowSize(), ss.sweeps, sv.sweeps,
                ss.residual, sv.residual);
    EXPECT_GT(ss.sweeps, 10);
    EXPECT_EQ(ss.sweeps, sv.sweeps) << cs.name;
    EXPECT_EQ(std::memcmp(&ss.residual, &sv.residual, sizeof(double)), 0) << cs.name;
    EXPECT_EQ(std::memcmp(rs.data(), rv.data(), rs.size() * sizeof(ContactRow)), 0) << cs.name << ": impulses";
    EXPECT_EQ(std::memcmp(vs.data(), vv.data(), vs.size() * sizeof(Vec2)), 0) << cs.name << ": velocities";
  }
}

// contacts.active_set on the heap's rows against plain sweeps from the same start: it must visit fewer
// rows, end on a full sweep that meets the tolerance (so one more full sweep changes the impulses by
// less than the tolerance too; a solve that stopped on a sweep of the active rows alone, with rows
// left out that needed an impulse, would show here), and reach the same velocities.
TEST(Contacts, ActiveSetVisitsFewerRowsAndStopsOnAFullSweep) {
  const World w = settlingHeap();
  const ContactState &c = w.contacts;
  {  // the coloured layout; the banded one: SolversAgree and Determinism/banded_active_set
    const std::vector<ContactRow> &rows = c.rows;
    const std::vector<ContactRow> start = rows;
    ContactSolveParams prm;
    prm.tolerance = 1e-8;
    prm.max_sweeps = 20000;
    prm.relaxation = 1.8;
    auto solve = [&](bool active, std::vector<ContactRow> &rs, std::vector<Vec2> &v) {
      rs = start;
      for (ContactRow &r : rs) r.p = 0;
      v = w.grains.v;
      for (Vec2 &u : v) u.y -= 1e-4;  // one step of gravity to resolve
      prm.active_set = active;
      return ColouredGS().solve(rs, std::get<ColourLayout>(c.layout), v, w.grains.inv_mass, prm);
    };
    std::vector<ContactRow> rp, ra;
    std::vector<Vec2> vp, va;
    const ContactSolveStats sp = solve(false, rp, vp), sa = solve(true, ra, va);
    std::size_t zero = 0;
    for (const ContactRow &r : ra) zero += r.p == 0.0;
    ColouredGS gs;
    const auto [dsum, psum] = gs.sweep(ra, std::get<ColourLayout>(c.layout), va, w.grains.inv_mass, prm.relaxation);
    double vscale = 0, dv = 0;
    for (std::size_t i = 0; i < vp.size(); ++i) {
      vscale = std::max(vscale, norm(vp[i]));
      dv = std::max(dv, norm(va[i] - vp[i]));
    }
    std::printf("active set on %zu rows (%zu at P = 0 after): %d sweeps, %llu row updates against %d, %llu (%.3fx); "
                "next full sweep changes %.2e; max |dv| %.2e of %.2e m/s\n",
                ra.size(), zero, sa.sweeps, static_cast<unsigned long long>(sa.row_updates), sp.sweeps,
                static_cast<unsigned long long>(sp.row_updates),
                static_cast<double>(sa.row_updates) / static_cast<double>(sp.row_updates), relativeChange(dsum, psum), dv,
                vscale);
    EXPECT_TRUE(sp.converged);
    EXPECT_TRUE(sa.converged);
    EXPECT_EQ(sp.row_updates, static_cast<uint64_t>(sp.sweeps) * rp.size());
    EXPECT_GT(zero, ra.size() / 10) << "the heap has open rows to skip";
    EXPECT_LT(sa.row_updates, sp.row_updates);
    EXPECT_LT(sa.residual, prm.tolerance);
    EXPECT_LT(relativeChange(dsum, psum), prm.tolerance);
    EXPECT_LT(dv, 1e-5 * vscale);
  }
}

World continueWith(const World &start, ContactSolverKind kind, int max_sweeps, int steps, bool active_set = false) {
  Scene s = start.scene;
  s.contacts.solver = kind;
  s.contacts.active_set = active_set;
  s.contacts.tolerance = 1e-10;
  s.contacts.max_sweeps = max_sweeps;
  World w = makeWorld(s, start.grains);
  w.t = start.t;
  w.step = start.step;
  w.contacts.warm = start.contacts.warm;
  for (int k = 0; k < steps; ++k) step(w);
  return w;
}

// From one state, a step with each solver: the velocities of a frictionless step are unique (the
// problem is strictly convex in v), so all sweep orders reach the same v to the tolerance. Longer
// runs are not comparable: a settling heap is chaotic and amplifies 1e-10 differences.
TEST(Contacts, SolversAgree) {
  const World start = settlingHeap();
  std::vector<World> worlds;
  for (ContactSolverKind kind : {ContactSolverKind::Sequential, ContactSolverKind::Coloured, ContactSolverKind::Strip,
                                 ContactSolverKind::Banded})
    worlds.push_back(continueWith(start, kind, 100000, 5));
  // contacts.active_set (solvers 4, 5): stops on the same full-sweep rule, so it agrees as closely.
  worlds.push_back(continueWith(start, ContactSolverKind::Coloured, 100000, 5, true));
  worlds.push_back(continueWith(start, ContactSolverKind::Banded, 100000, 5, true));
  double vscale = 0;
  for (const Vec2 &v : worlds[0].grains.v) vscale = std::max(vscale, norm(v));
  for (std::size_t s = 1; s < worlds.size(); ++s) {
    double dv = 0, dx = 0;
    for (std::size_t i = 0; i < start.grains.size(); ++i) {
      dv = std::max(dv, norm(worlds[s].grains.v[i] - worlds[0].grains.v[i]));
      dx = std::max(dx, norm(worlds[s].grains.x[i] - worlds[0].grains.x[i]));
    }
    const Observables oa = observe(worlds[0]), ob = observe(worlds[s]);
    std::printf("solver %zu vs sequential after 5 steps: max |dv| %.2e m/s (of max |v| %.2e), max |dx| %.2e d, "
                "KE %.9e / %.9e J\n", s, dv, vscale, dx / start.d_mean, oa.kinetic_energy, ob.kinetic_energy);
    EXPECT_LT(dv, 1e-5 * vscale);
    EXPECT_LT(dx, 1e-6 * start.d_mean);
    EXPECT_NEAR(ob.kinetic_energy / oa.kinetic_energy, 1.0, 1e-5);
  }
}

// Jacobi and APGD against sequential GS from the same state, one step, on the observables the study
// reads: the wall reaction (the total momentum the walls take, fixed by the unique v even where the
// impulses of a hyperstatic heap are not), the kinetic energy, the velocities, and the overlap after
// the step. All three run to tolerance 1e-10 on the relative impulse change. Measured: Jacobi 3e-8
// (wall reaction) .. 1e-12 (KE) relative, APGD 2e-10 .. 2e-14, overlaps within 1e-13 d (of 2.9e-8 d):
// the limits (1e-6 relative, 1e-10 d) leave a factor >= 30 for other compilers and machines, and a
// solver with a wrong sign, a missed row or a non-converged solve misses them by orders of magnitude.
TEST(Contacts, WholeVectorSolversAgreeWithSequential) {
  const World start = settlingHeap();
  struct Result {
    ContactSolverKind kind;
    World w;
  };
  std::vector<Result> res;
  for (ContactSolverKind kind : {ContactSolverKind::Sequential, ContactSolverKind::Jacobi, ContactSolverKind::Apgd})
    res.push_back({kind, continueWith(start, kind, 200000, 1)});
  const World &ref = res[0].w;
  const Vec2 r0 = wallReaction(ref);
  const Observables o0 = observe(ref);
  double vscale = 0;
  for (const Vec2 &v : ref.grains.v) vscale = std::max(vscale, norm(v));
  for (std::size_t k = 1; k < res.size(); ++k) {
    const World &w = res[k].w;
    const Vec2 r = wallReaction(w);
    const Observables o = observe(w);
    double dv = 0;
    for (std::size_t i = 0; i < w.grains.size(); ++i) dv = std::max(dv, norm(w.grains.v[i] - ref.grains.v[i]));
    std::printf("%s vs sequential, 1 step: %d sweeps (sequential %d), converged %d; wall reaction (%.9e, %.9e) N vs "
                "(%.9e, %.9e) N; KE rel. diff %.2e; max |dv| %.2e m/s (of %.2e); max overlap %.6e / %.6e d\n",
                k == 1 ? "jacobi" : "apgd", o.sweeps, o0.sweeps, w.profile.contacts_converged, r.x, r.y, r0.x, r0.y,
                o.kinetic_energy / o0.kinetic_energy - 1, dv, vscale, o.max_overlap / start.d_mean,
                o0.max_overlap / start.d_mean);
    EXPECT_TRUE(w.profile.contacts_converged);
    EXPECT_NEAR(r.x, r0.x, 1e-6 * norm(r0));
    EXPECT_NEAR(r.y, r0.y, 1e-6 * norm(r0));
    EXPECT_NEAR(o.kinetic_energy / o0.kinetic_energy, 1.0, 1e-6);
    EXPECT_LT(dv, 1e-6 * vscale);
    EXPECT_NEAR(o.max_overlap, o0.max_overlap, 1e-10 * start.d_mean);
  }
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

// Jacobi and APGD: rows in fixed chunks, velocities gathered per grain in row order, sums merged in
// chunk order. A deposited heap (rows from the first step, ~2 000 of them: several chunks of rows and
// of grains), 100 steps, reordered every 20.
struct HeapRun {
  uint64_t hash = 0;
  long sweeps = 0;
  std::size_t rows = 0;
};

HeapRun heapRun(int workers, ContactSolverKind solver) {
  return withWorkers(workers, [&] {
    Scene s;
    s.cell = {4e-3, 6e-3};
    s.grains.source = GrainSource::Deposit;
    s.grains.count = 800;
    s.contacts.reorder_interval = 20;
    s.contacts.solver = solver;
    World w = makeWorld(s, generateGrains(s));
    HeapRun r;
    for (int k = 0; k < 100; ++k) {
      step(w);
      r.sweeps += w.profile.sweeps;
    }
    r.rows = w.contacts.rows.size();
    r.hash = stateHash(w);
    return r;
  });
}

TEST(Contacts, WholeVectorSolversAreBitIdenticalFor1And2Workers) {
  for (ContactSolverKind kind : {ContactSolverKind::Jacobi, ContactSolverKind::Apgd}) {
    const char *name = kind == ContactSolverKind::Jacobi ? "jacobi" : "apgd";
    const HeapRun two = heapRun(2, kind), one = heapRun(1, kind);
    std::printf("%s: 800 grains, 100 steps, %ld sweeps, %zu rows at the end, state hash %#018llx (1 worker) "
                "%#018llx (2 workers)\n", name, two.sweeps, two.rows, static_cast<unsigned long long>(one.hash),
                static_cast<unsigned long long>(two.hash));
    EXPECT_GT(two.rows, 1000u);
    EXPECT_GT(two.sweeps, 1000);
    EXPECT_EQ(two.hash, one.hash) << name;
    EXPECT_EQ(two.sweeps, one.sweeps) << name;
    EXPECT_NE(two.hash, heapRun(2, ContactSolverKind::Coloured).hash) << name << " ran the coloured solver?";
  }
}

}  // namespace
}  // namespace gg

namespace gg {
namespace {
// The presets that promise assertions (release, asan-ubsan, tsan) have them: a solver handed a
// layout that is not the one of its rows stops on an assertion instead of sweeping past the rows.
TEST(Contacts, SolverStopsOnALayoutOfOtherRows) {
#ifdef NDEBUG
  GTEST_SKIP() << "built with NDEBUG: no assertions";
#else
  ::testing::FLAGS_gtest_death_test_style = "threadsafe";
  std::vector<ContactRow> rows = {{0, 1, 1.0f, 0.0f, 1e-9f, -1e-3f, 0.0}};
  std::vector<Vec2> v(2);
  const std::vector<double> inv_mass(2, 1e9);
  ColourLayout stale;
  stale.begin = {0, 0, 0};  // the layout of no rows
  EXPECT_DEATH(ColouredGS().solve(rows, stale, v, inv_mass, ContactSolveParams{}), "colour layout");
  BandLayout bands;
  bands.begin = {0, 2};
  EXPECT_DEATH(StripGS().solve(rows, bands, v, inv_mass, ContactSolveParams{}), "band layout");
#endif
}
}  // namespace
}  // namespace gg

namespace gg {
namespace {
// The contact error [docs/MODEL.md §6.4] of one disc of mass m resting on the floor with e = 0: the
// free velocity is -g h. At p = 0 the row's u + b = -g h and the error is g h; at the solution
// p = m g h, u = 0 and it vanishes; at twice that p the disc leaves at g h, which it need not: g h
// again. Then on the settling heap, the error falls with the tolerance and is the same for 1 and 3
// workers.
TEST(ContactError, AnalyticDiscOnTheFloorAndTheHeap) {
  const double g = 9.81, h = 1e-5, m = 2e-9, gh = g * h;
  const double w_inv = static_cast<float>(m);  // the row stores 1/W as a float
  std::vector<ContactRow> rows = {{0, kWallBottom, 0.0f, -1.0f, static_cast<float>(m), 0.0f, 0.0}};
  std::vector<Vec2> v = {{0.0, -gh}};
  EXPECT_NEAR(contactError(rows, v).max_abs, gh, 1e-12 * gh);
  rows[0].p = w_inv * gh;
  v[0].y = 0.0;
  const ContactError solved = contactError(rows, v);
  EXPECT_LT(solved.max_abs, 1e-12 * gh);
  EXPECT_LT(solved.rms, 1e-12 * gh);
  rows[0].p = 2 * w_inv * gh;
  v[0].y = gh;
  EXPECT_NEAR(contactError(rows, v).max_abs, gh, 1e-9 * gh);

  const World heap = settlingHeap();
  const ContactState &c = heap.contacts;
  const ColourLayout &col = std::get<ColourLayout>(c.layout);
  double last = INFINITY;
  for (double tol : {1e-2, 1e-4, 1e-6, 1e-9}) {
    std::vector<ContactRow> rs = c.rows;
    for (ContactRow &r : rs) r.p = 0;
    std::vector<Vec2> vs = heap.grains.v;
    for (Vec2 &u : vs) u.y -= gh;
    ContactSolveParams prm;
    prm.tolerance = tol;
    prm.max_sweeps = 100000;
    prm.relaxation = 1.0;
    const ContactSolveStats st = ColouredGS().solve(rs, col, vs, heap.grains.inv_mass, prm);
    const ContactError e1 = withWorkers(1, [&] { return contactError(rs, vs); });
    const ContactError e3 = withWorkers(3, [&] { return contactError(rs, vs); });
    std::printf("heap, %zu rows, tolerance %.0e: %d sweeps, contact error max %.3e m/s = %.3e g h, rms %.3e m/s\n",
                rs.size(), tol, st.sweeps, e1.max_abs, e1.max_abs / gh, e1.rms);
    EXPECT_TRUE(st.converged);
    EXPECT_EQ(std::memcmp(&e1, &e3, sizeof e1), 0) << "the error must not depend on the worker count";
    EXPECT_LT(e1.max_abs, last) << "tolerance " << tol;
    last = e1.max_abs;
  }
  EXPECT_LT(last, 1e-6 * gh);
}

// The relative contact error ||r||_2 / ||q||_2, q = J v_free + b: against the formula written out on
// two grains and the floor; 0 at the disc's exact solution; 1 with no impulses and every q < 0 (then
// r = min(q, 0) = q); the same bits for 1 and 3 workers on rows over several chunks; and the
// 2-argument error leaves it at -1 and its other fields unchanged.
TEST(ContactError, RelativeToTheFreeVelocity) {
  const double m0 = 2e-9, m1 = 3e-9;  // (kg)
  const std::vector<double> inv_mass = {1 / m0, 1 / m1};
  // Grain 1 right of grain 0 (n = +x), both on the floor (n = -y, from the grain into the wall).
  std::vector<ContactRow> rows = {{0, 1, 1.0f, 0.0f, static_cast<float>(1 / (1 / m0 + 1 / m1)), 0.01f, 0.0},
                                  {0, kWallBottom, 0.0f, -1.0f, static_cast<float>(m0), 0.02f, 0.0},
                                  {1, kWallBottom, 0.0f, -1.0f, static_cast<float>(m1), 0.005f, 0.0}};
  const std::vector<Vec2> v_free = {{0.1, -0.2}, {-0.05, -0.1}};  // (m/s)
  const double p[3] = {1e-10, 3e-10, 2e-10};                      // (N s)
  auto velocities = [&] {
    // v = v_free + M^-1 J^T p: grain i gets -p n / m_i, grain j +p n / m_j.
    std::vector<Vec2> v = v_free;
    v[0].x -= rows[0].p / m0 * rows[0].nx;
    v[1].x += rows[0].p / m1 * rows[0].nx;
    v[0].y -= rows[1].p / m0 * rows[1].ny;
    v[1].y -= rows[2].p / m1 * rows[2].ny;
    return v;
  };
  auto direct = [&](const std::vector<Vec2> &v) {
    const double u[3] = {(v[1].x - v[0].x) * rows[0].nx, -v[0].y * rows[1].ny, -v[1].y * rows[2].ny};
    const double uf[3] = {(v_free[1].x - v_free[0].x) * rows[0].nx, -v_free[0].y * rows[1].ny,
                          -v_free[1].y * rows[2].ny};
    double rr = 0, qq = 0;
    for (int k = 0; k < 3; ++k) {
      const double r = std::min(u[k] + rows[k].bias, rows[k].p / rows[k].w_inv), q = uf[k] + rows[k].bias;
      rr += r * r;
      qq += q * q;
    }
    return std::sqrt(rr / qq);
  };
  for (int k = 0; k < 3; ++k) rows[k].p = p[k];
  std::vector<Vec2> v = velocities();
  const ContactError e = contactError(rows, v, inv_mass);
  EXPECT_GT(e.rel_l2, 0.0);
  EXPECT_NEAR(e.rel_l2, direct(v), 1e-12 * direct(v));
  const ContactError e2 = contactError(rows, v);
  EXPECT_EQ(e2.rel_l2, -1.0);
  EXPECT_EQ(e2.max_abs, e.max_abs);
  EXPECT_EQ(e2.rms, e.rms);
  for (ContactRow &r : rows) r.p = 0;
  v = velocities();
  EXPECT_EQ(contactError(rows, v, inv_mass).rel_l2, 1.0) << "every q < 0, no impulse: r = q";
  EXPECT_EQ(contactError(std::span<const ContactRow>(), v, inv_mass).rel_l2, 0.0) << "no rows";

  // The disc at rest on the floor, p = m g h: the exact solution of its row.
  const double gh = 9.81 * 1e-5, m = 2e-9;
  const std::vector<ContactRow> disc = {{0, kWallBottom, 0.0f, -1.0f, static_cast<float>(m), 0.0f,
                                         static_cast<float>(m) * gh}};
  const std::vector<Vec2> rest = {{0.0, 0.0}};
  const std::vector<double> disc_inv_mass = {1 / m};
  EXPECT_EQ(contactError(disc, rest, disc_inv_mass).rel_l2, 0.0);

  // A chain of grains on the floor, rows over several 4096-row chunks, impulses and velocities of
  // both signs: the serial free-velocity pass and the chunked sums give the same bits for any worker
  // count.
  constexpr int kGrains = 10000;
  std::vector<ContactRow> chain;
  std::vector<Vec2> vc(kGrains);
  std::vector<double> imc(kGrains);
  for (int k = 0; k < kGrains; ++k) {
    const double s = std::sin(0.37 * k), c = std::cos(1.13 * k);
    imc[k] = 1 / (m * (1 + 0.5 * s * s));
    vc[k] = {1e-4 * s, -gh + 1e-4 * c};
    const float wf = static_cast<float>(m / 3);
    if (k + 1 < kGrains) chain.push_back({k, k + 1, 1.0f, 0.0f, wf, static_cast<float>(1e-4 * c), (1 + s) * m * gh});
    chain.push_back({k, kWallBottom, 0.0f, -1.0f, wf, 0.0f, (1 + c) * m * gh});
  }
  ASSERT_GT(chain.size(), 3u * 4096u);
  const ContactError c1 = withWorkers(1, [&] { return contactError(chain, vc, imc); });
  const ContactError c3 = withWorkers(3, [&] { return contactError(chain, vc, imc); });
  EXPECT_GT(c1.rel_l2, 0.0);
  EXPECT_EQ(std::memcmp(&c1, &c3, sizeof c1), 0) << "the error must not depend on the worker count";

  // The settling heap solved to a tight tolerance from zero impulses: a small relative error.
  const World heap = settlingHeap();
  std::vector<ContactRow> rs = heap.contacts.rows;
  for (ContactRow &r : rs) r.p = 0;
  std::vector<Vec2> vs = heap.grains.v;
  for (Vec2 &u : vs) u.y -= 9.81 * heap.scene.time.h;  // the free fall of one step
  ContactSolveParams prm;
  prm.tolerance = 1e-9;
  prm.max_sweeps = 100000;
  prm.relaxation = 1.0;
  const ContactSolveStats st = ColouredGS().solve(rs, std::get<ColourLayout>(heap.contacts.layout), vs,
                                                  heap.grains.inv_mass, prm);
  EXPECT_TRUE(st.converged);
  const ContactError eh = contactError(rs, vs, heap.grains.inv_mass);
  std::printf("heap, %zu rows, tolerance 1e-9: ||r|| / ||q|| = %.3e\n", rs.size(), eh.rel_l2);
  EXPECT_LT(eh.rel_l2, 1e-6);
}
}  // namespace
}  // namespace gg

namespace gg {
namespace {
// contacts.stop_rule = "contact-error": every Gauss-Seidel solver stops with the contact error it
// reports below the tolerance, and that is the error of the rows and velocities it leaves; a world
// with the rule is the same for 1 and 3 workers; the solvers that are not Gauss-Seidel refuse it.
TEST(ContactError, StopRuleStopsBelowTheErrorTolerance) {
  const World heap = settlingHeap();
  const double gh = 9.81 * heap.scene.time.h;
  for (double tol : {1e-2 * gh, 1e-5 * gh}) {
    ContactSolveParams prm;
    prm.relaxation = 1.8;
    prm.max_sweeps = 100000;
    prm.error_tolerance = tol;
    for (ContactSolverKind kind : {ContactSolverKind::Sequential, ContactSolverKind::Coloured}) {
      Scene s = heap.scene;
      s.contacts.solver = kind;
      World w = makeWorld(s, heap.grains);
      w.contacts.warm = heap.contacts.warm;
      w.scene.contacts.max_sweeps = 1;  // lay the rows out as the solver takes them
      step(w);
      std::vector<ContactRow> rs = w.contacts.rows;
      for (ContactRow &r : rs) r.p = 0;
      std::vector<Vec2> vs = heap.grains.v;
      for (Vec2 &u : vs) u.y -= gh;
      ContactSolveStats st = std::visit(
          [&](auto &solver) {
            using L = typename std::decay_t<decltype(solver)>::Layout;
            return solver.solve(rs, std::get<L>(w.contacts.layout), vs, w.grains.inv_mass, prm);
          },
          w.contacts.solver);
      const ContactError e = contactError(rs, vs);
      std::printf("%s, error tolerance %.1e g h: %d sweeps, error %.3e g h\n", std::string(contactSolverName(kind)).c_str(),
                  tol / gh, st.sweeps, st.error / gh);
      EXPECT_TRUE(st.converged);
      EXPECT_LT(st.error, tol);
      EXPECT_EQ(st.error, e.max_abs);
    }
  }
  auto hashWith = [&](int workers) {
    return withWorkers(workers, [&] {
      Scene s = heap.scene;
      s.contacts.stop_rule = ContactStopRule::ContactError;
      s.contacts.error_tolerance = 1e-3 * gh;
      World w = makeWorld(s, heap.grains);
      for (int k = 0; k < 20; ++k) step(w);
      EXPECT_LT(observe(w).contact_error.max_abs, 1e-3 * gh);
      return stateHash(w);
    });
  };
  EXPECT_EQ(hashWith(1), hashWith(3));
  Scene bad = heap.scene;
  bad.contacts.stop_rule = ContactStopRule::ContactError;
  bad.contacts.solver = ContactSolverKind::Jacobi;
  EXPECT_THROW(validateScene(bad), SceneError);
}
}  // namespace
}  // namespace gg
