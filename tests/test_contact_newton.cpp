// The Newton (primal-dual active-set) contact solver, solvers/contact/newton.hpp: the same LCP as the
// Gauss-Seidel solvers, solved to rounding in a few factorisations; bit-identical for any worker
// count and across a checkpoint.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <vector>

#include "core/workers.hpp"
#include "engine/setup.hpp"
#include "engine/world.hpp"
#include "io/checkpoint.hpp"
#include "solvers/contact/contact_error.hpp"
#include "solvers/contact/gauss_seidel.hpp"
#include "solvers/contact/newton.hpp"
#include "tests/test_contact_scenes.hpp"
#include "tests/test_support.hpp"

namespace gg {
namespace {

constexpr double kG = 9.81, kH = 1e-5, kGh = kG * kH;  // the velocity one step of gravity adds (m/s)

using testing_support::settlingHeap;

// As staticPile() in test_contacts.cpp: equal discs in a triangular stacking between walls that fit
// the even rows exactly, settled for 200 steps; hyperstatic (W singular), every row loaded.
World staticPile(double slack = 0.0, int across = 21, int layers = 102) {
  const double d = 140e-6, gap = 1e-6 * d;
  Scene s;
  s.cell = {across * d * (1 + slack), layers * d};
  s.grains.source = GrainSource::List;
  s.grains.d_min = s.grains.d_max = d;
  s.contacts.restitution = 0.5;
  const double dy = d * std::sqrt(3.0) / 2 + gap;
  for (int r = 0; r < layers; ++r)
    for (int k = 0; k < across - r % 2; ++k)
      s.grains.list.push_back({(k + 0.5 + 0.5 * (r % 2)) * d, d / 2 + gap + r * dy, d});
  World w = makeWorld(s, generateGrains(s));
  for (int k = 0; k < 200; ++k) step(w);
  return w;
}

// One contact problem from a world: its last step's rows (with their impulses as the warm start)
// and v_free = the velocities at the end of that step plus one step of gravity.
struct Problem {
  std::vector<ContactRow> rows;
  std::vector<Vec2> v_free;
  std::vector<double> inv_mass;
};

Problem problemOf(const World &w, bool warm) {
  Problem p{w.contacts.rows, w.grains.v, w.grains.inv_mass};
  for (Vec2 &u : p.v_free) u.y -= kGh;
  if (!warm)
    for (ContactRow &r : p.rows) r.p = 0;
  return p;
}

struct Solved {
  std::vector<ContactRow> rows;
  std::vector<Vec2> v;
  ContactSolveStats stats;
  NewtonDiagnostics diag;
};

template <class Solver>
Solved solveWith(Solver &&solver, const Problem &pb, double tolerance, int max_sweeps) {
  Solved s{pb.rows, pb.v_free, {}, {}};
  ContactSolveParams prm;
  prm.tolerance = tolerance;
  prm.max_sweeps = max_sweeps;
  prm.relaxation = 1.0;
  s.stats = solver.solve(s.rows, DetectionOrder{}, s.v, pb.inv_mass, prm);
  if constexpr (std::is_same_v<std::decay_t<Solver>, NewtonSolver>) s.diag = solver.diagnostics();
  return s;
}

// Newton against sequential Gauss-Seidel solved to a relative impulse change of 1e-12, on a
// settling heap and on the static pile, warm and cold: the velocities of a frictionless step are
// unique (the problem is strictly convex in v) though the impulses of the hyperstatic pile are not,
// so both must give the same v. Newton's contact error is at rounding (< 1e-10 g h); the GS
// reference is converged only to its relative change, and the difference between them is its error.
TEST(Newton, AgreesWithSequentialGaussSeidelInFewIterations) {
  struct Case {
    const char *name;
    World w;
  };
  std::vector<Case> cases;
  cases.push_back({"settling heap", settlingHeap()});
  cases.push_back({"static pile", staticPile(1e-4)});
  for (const Case &c : cases) {
    for (bool warm : {true, false}) {
      const Problem pb = problemOf(c.w, warm);
      const Solved gs = solveWith(SequentialGS{}, pb, 1e-12, 2000000);
      const Solved nt = solveWith(NewtonSolver{}, pb, 1e-12, 200);
      double vscale = 0, dv = 0;
      for (std::size_t i = 0; i < pb.v_free.size(); ++i) {
        vscale = std::max(vscale, norm(gs.v[i]));
        dv = std::max(dv, norm(nt.v[i] - gs.v[i]));
      }
      const ContactError egs = contactError(gs.rows, gs.v), ent = contactError(nt.rows, nt.v);
      // How far apart two near-solutions can be: with r = u + b = W p + q at each, |v_1 - v_2|_M^2 =
      // (p_1 - p_2)^T (r_1 - r_2) <= sum_k p_1 r_1 + p_2 r_2 + p_1 max(-r_2, 0) + p_2 max(-r_1, 0), which
      // is 0 at exact solutions: a bound from the two contact errors (about sqrt(error * sum p / m)).
      double bound2 = 0, m_min = INFINITY;
      for (std::size_t k = 0; k < pb.rows.size(); ++k) {
        const double r1 = normalVelocity(nt.rows[k], nt.v.data()) + nt.rows[k].bias;
        const double r2 = normalVelocity(gs.rows[k], gs.v.data()) + gs.rows[k].bias;
        const double p1 = nt.rows[k].p, p2 = gs.rows[k].p;
        bound2 += p1 * r1 + p2 * r2 + p1 * std::max(-r2, 0.0) + p2 * std::max(-r1, 0.0);
      }
      for (double im : pb.inv_mass) m_min = std::min(m_min, 1.0 / im);
      const double bound = std::sqrt(std::max(bound2, 0.0) / m_min);
      std::printf("[ newton   ] %s, %s start, %zu rows, %zu grains: newton %d iterations (%d active-set, %d "
                  "interior-point, %d factorisations, %d halvings, |A| = %zu), contact error %.2e g h (threshold %.2e g h); sequential GS "
                  "%d sweeps, contact error %.2e g h; max |dv| %.2e m/s = %.2e of max |v| %.2e m/s = %.2e g h (bound from the errors %.2e m/s)\n",
                  c.name, warm ? "warm" : "cold", pb.rows.size(), pb.v_free.size(), nt.stats.sweeps,
                  nt.diag.newton_iterations, nt.diag.ipm_iterations, nt.diag.factorisations, nt.diag.backtracks,
                  nt.diag.active_rows, ent.max_abs / kGh,
                  nt.diag.threshold / kGh, gs.stats.sweeps, egs.max_abs / kGh, dv, dv / vscale, vscale, dv / kGh, bound);
      EXPECT_TRUE(gs.stats.converged);
      EXPECT_TRUE(nt.stats.converged);
      EXPECT_LT(ent.max_abs, 1e-10 * kGh);
      EXPECT_LT(nt.stats.sweeps, 50);
      EXPECT_LT(nt.stats.sweeps * 20, gs.stats.sweeps);
      EXPECT_LE(dv, 1.01 * bound + 1e-15 * vscale);
      EXPECT_LT(dv, 1e-7 * vscale);
      for (const ContactRow &r : nt.rows) ASSERT_GE(r.p, 0.0);
    }
  }
}

// The pile between walls that fit its even layers exactly has no solution at some steps: along a
// layer touching both walls, the rows' u sum to 0 (the walls do not move), so u + b >= 0 on each
// needs sum b >= 0; but overlap correction asks the overlaps to open at beta |g| / h, more than the
// layer's gaps can give (g / h) when they sum to less than beta times its overlaps. Then no v has
// u + b >= 0 on all rows: the dual energy falls without bound along that layer's compressive
// self-stress (all its rows pushing equally). Newton says so (not converged) within a bounded number of iterations and returns its
// best iterate; the Gauss-Seidel solvers, whose stopping rule is relative, stop as the impulses grow.
TEST(Newton, InfeasibleExactFitPileIsReportedNotConverged) {
  const World w = staticPile(0.0);
  const Problem pb = problemOf(w, true);
  std::map<long, double> layer_bias;  // wall-to-wall layers: sum of b over their horizontal rows
  std::map<long, int> walls;
  for (const ContactRow &r : pb.rows) {
    if (std::fabs(r.ny) > 1e-3) continue;
    const long layer = std::lround(w.grains.x[r.i].y / 1e-6);
    layer_bias[layer] += r.bias;
    if (r.j == kWallLeft || r.j == kWallRight) ++walls[layer];
  }
  int infeasible = 0;
  double worst = 0;
  for (const auto &[layer, sum] : layer_bias)
    if (walls[layer] == 2 && sum < 0) ++infeasible, worst = std::min(worst, sum);
  const ContactError start = contactError(pb.rows, [&] {
    std::vector<Vec2> v = pb.v_free;
    for (const ContactRow &r : pb.rows) applyImpulse(r, v.data(), pb.inv_mass.data());
    return v;
  }());
  const Solved nt = solveWith(NewtonSolver{}, pb, 1e-12, 200);
  const ContactError e = contactError(nt.rows, nt.v);
  std::printf("[ newton   ] exact-fit pile: %d wall-to-wall layers with sum b < 0 (down to %.2e m/s = %.2e g h); "
              "newton %d iterations (%d active-set, %d interior-point), converged %d, contact error %.2e g h "
              "(warm start %.2e g h)\n", infeasible, worst, worst / kGh, nt.stats.sweeps, nt.diag.newton_iterations,
              nt.diag.ipm_iterations, nt.stats.converged, e.max_abs / kGh, start.max_abs / kGh);
  ASSERT_GT(infeasible, 0) << "the pile has become feasible: this test no longer tests anything";
  EXPECT_FALSE(nt.stats.converged);
  EXPECT_LT(nt.stats.sweeps, 50);
  EXPECT_LE(e.max_abs, start.max_abs * (1 + 1e-9));
  for (const Vec2 &u : nt.v) ASSERT_TRUE(std::isfinite(u.x) && std::isfinite(u.y));
}

// A deposited heap being made, with the Newton solver: rows from the first step (~2 000 of them),
// reordered every 20 steps.
Scene depositScene() {
  Scene s;
  s.cell = {4e-3, 6e-3};
  s.grains.source = GrainSource::Deposit;
  s.grains.count = 800;
  s.contacts.reorder_interval = 20;
  s.contacts.solver = ContactSolverKind::Newton;
  return s;
}

// The same state hash after 20 steps for 1 and 3 workers (the solver's loops write per row or per
// grain, its sums are serial, the simplicial factorisation is single-threaded).
uint64_t newtonHash(int workers, int steps, long *iterations, std::size_t *rows) {
  return withWorkers(workers, [&] {
    const Scene s = depositScene();
    World w = makeWorld(s, generateGrains(s));
    *iterations = 0;
    for (int k = 0; k < steps; ++k) {
      step(w);
      *iterations += w.profile.sweeps;
      EXPECT_TRUE(w.profile.contacts_converged) << "step " << k;
    }
    *rows = w.contacts.rows.size();
    return stateHash(w);
  });
}

TEST(Newton, StateHashIsTheSameFor1And3Workers) {
  long it1 = 0, it3 = 0;
  std::size_t rows1 = 0, rows3 = 0;
  const uint64_t h1 = newtonHash(1, 20, &it1, &rows1), h3 = newtonHash(3, 20, &it3, &rows3);
  std::printf("[ newton   ] deposit of 800 grains, 20 steps: %ld iterations, %zu rows at the end, state hash %#018llx "
              "(1 worker) %#018llx (3 workers)\n", it1, rows1, static_cast<unsigned long long>(h1),
              static_cast<unsigned long long>(h3));
  EXPECT_GT(rows1, 1000u);
  EXPECT_GT(it1, 20);
  EXPECT_EQ(h1, h3);
  EXPECT_EQ(it1, it3);
}

// Resume from a checkpoint after N steps = an uninterrupted run of 2N (the solver's state is the warm
// start alone), as Resume/AfterNStepsEndsWhereAnUninterruptedRunOf2NDoes in test_checkpoint.cpp.
TEST(Newton, ResumeFromACheckpointIsBitIdentical) {
  namespace fs = std::filesystem;
  constexpr int kN = 30;
  const Scene s = depositScene();
  auto fresh = [&] { return makeWorld(s, generateGrains(s)); };
  World full = fresh();
  for (int k = 0; k < 2 * kN; ++k) step(full);
  World half = fresh();
  for (int k = 0; k < kN; ++k) step(half);
  testing_support::TempDir dir("newton_resume");
  const fs::path file = dir.path / "checkpoints" / "checkpoint.bin";
  writeCheckpoint(file, dir.path / "checkpoints" / "checkpoint.prev", half, DriverState{}, 0);
  World resumed = restoreWorld(s, readCheckpoint(file));
  long iterations = 0;
  for (int k = 0; k < kN; ++k) {
    step(resumed);
    iterations += resumed.profile.sweeps;
  }
  EXPECT_GT(iterations, kN);
  std::printf("[ newton   ] resume %d + %d steps (%ld Newton iterations after the resume): uninterrupted %#018llx, resumed %#018llx\n", kN, kN,
              iterations, static_cast<unsigned long long>(stateHash(full)), static_cast<unsigned long long>(stateHash(resumed)));
  EXPECT_EQ(stateHash(resumed), stateHash(full));
  EXPECT_EQ(encodeCheckpoint(resumed, DriverState{}, 0), encodeCheckpoint(full, DriverState{}, 0));
  EXPECT_NE(stateHash(half), stateHash(full));
  // A resume may switch only among the Gauss-Seidel solvers: newton -> coloured is refused.
  Scene other = s;
  other.contacts.solver = ContactSolverKind::Coloured;
  EXPECT_THROW(checkSceneMatches(other, readCheckpoint(file)), CheckpointError);
}

}  // namespace
}  // namespace gg
