// Determinism [STYLE: "Determinism from how results merge"]: the state hash after N steps of a
// coupled scene is the same for 1, 2, 3 and 4 TBB workers. Each run happens inside a task_arena of
// exactly that many threads (and a global_control that lets the arena have them, even on a machine
// with fewer cores), so the parallel loops really are split differently. The scene has everything
// that could depend on scheduling: contact detection over strips, colouring or bands, the parallel
// Gauss-Seidel sweeps and their residual sums, the Jacobi and APGD row and grain passes, spatial
// reordering, the CIC scatter in bands, the pressure assembly and solve, the pressure force.
#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <tbb/task_scheduler_observer.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstdio>

#include "engine/world.hpp"

namespace gg {
namespace {

// A flipped-interface situation in small: a lattice block on the floor and a second one under the lid
// over an air gap, every grain stirred at 5 cm/s: collisions from the first steps (contacts with
// impulses, warm starts, many sweeps), the grain velocity field and the falling upper block drive the
// pressure, whose force acts on every grain. ~1500 grains, 20 x 24 grid.
Scene coupledScene(ContactSolverKind contacts, PressureSolverKind pressure) {
  Scene s;
  s.name = "determinism";
  s.cell = {0.007, 0.0084};
  s.grains.source = GrainSource::Lattice;  // the grains are given to makeWorld (twoBlocks)
  s.contacts.solver = contacts;
  s.contacts.bands = 6;
  s.contacts.reorder_interval = 40;
  s.gas.enabled = true;
  s.gas.nodes_across = 20;
  s.gas.solver = pressure;
  s.gas.lag = 5;
  s.time.h = 1e-5;
  return s;
}

Grains twoBlocks(const Scene &s) {
  Grains g;
  g.density = s.grains.density;
  const double spacing = 147e-6;
  int k = 0;
  auto block = [&](double y0, double y1) {
    for (double y = y0; y <= y1; y += spacing)
      for (double x = 75e-6; x <= s.cell.width - 75e-6; x += spacing) {
        const double r = 63e-6 + 7e-6 * std::sin(1.7 * k);  // diameters 112 .. 140 um
        const double a = 2.399963 * k++;                  // 5 cm/s in directions spread evenly
        g.add({x, y}, r, {0.05 * std::cos(a), 0.05 * std::sin(a)});
      }
  };
  block(72e-6, 2.3e-3);                                   // resting on the floor
  block(s.cell.height - 2.3e-3, s.cell.height - 75e-6);   // under the lid, over an air gap
  return g;
}

constexpr int kSteps = 300;

struct WorkerRun {
  uint64_t hash = 0;
  int concurrency = 0;
  int threads_seen = 0;  // distinct threads that entered the arena during the run (scheduling-dependent)
  std::size_t rows = 0;
  double max_p = 0;
  int sweeps = 0;
};

// Records which thread slots of an arena took part (task_scheduler_observer: called on every thread
// that enters the arena).
struct ThreadsSeen : tbb::task_scheduler_observer {
  std::atomic<uint64_t> mask{0};
  explicit ThreadsSeen(tbb::task_arena &a) : tbb::task_scheduler_observer(a) { observe(true); }
  void on_scheduler_entry(bool) override {
    mask.fetch_or(uint64_t(1) << (tbb::this_task_arena::current_thread_index() & 63), std::memory_order_relaxed);
  }
};

WorkerRun runWith(int workers, const Scene &s, double nudge = 0) {
  tbb::global_control allow(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(workers));
  tbb::task_arena arena(workers);
  ThreadsSeen seen(arena);
  WorkerRun r;
  arena.execute([&] {
    r.concurrency = tbb::this_task_arena::max_concurrency();
    Grains g = twoBlocks(s);
    g.x[17].x += nudge;
    World w = makeWorld(s, std::move(g));
    for (int k = 0; k < kSteps; ++k) {
      step(w);
      r.sweeps += w.profile.sweeps;
    }
    r.hash = stateHash(w);
    r.rows = w.contacts.rows.size();
    for (double p : w.gas->pressure()) r.max_p = std::max(r.max_p, std::abs(p));
  });
  seen.observe(false);
  r.threads_seen = std::popcount(seen.mask.load());
  return r;
}

struct Case {
  const char *name;
  ContactSolverKind contacts;
  PressureSolverKind pressure;
  bool adaptive = false;  // contacts.adaptive_relaxation
  bool active_set = false;  // contacts.active_set
};
// Names the case in test listings and ctest's log (instead of gtest's raw bytes).
void PrintTo(const Case &c, std::ostream *os) { *os << c.name; }

class Determinism : public ::testing::TestWithParam<Case> {};

TEST_P(Determinism, SameStateHashFor1To4Workers) {
  const Case &c = GetParam();
  Scene s = coupledScene(c.contacts, c.pressure);
  s.contacts.adaptive_relaxation = c.adaptive;
  s.contacts.active_set = c.active_set;
  std::vector<WorkerRun> runs;
  for (int workers = 1; workers <= 4; ++workers) {
    runs.push_back(runWith(workers, s));
    const WorkerRun &r = runs.back();
    std::printf("[ determin ] %-17s %d workers (arena %d, %d seen): %zu grains, %d steps, %zu rows, %d sweeps, "
                "max |p| %.3g Pa: state hash %#018llx\n",
                c.name, workers, r.concurrency, r.threads_seen, twoBlocks(s).size(), kSteps, r.rows, r.sweeps, r.max_p,
                static_cast<unsigned long long>(r.hash));
    EXPECT_EQ(r.concurrency, workers);
  }
  // The scene exercises what it should: contacts, many sweeps, a pressure field.
  EXPECT_GT(runs[0].rows, 1000u);
  EXPECT_GT(runs[0].sweeps, 10 * kSteps);
  EXPECT_GT(runs[0].max_p, 1.0);
  for (int k = 1; k < 4; ++k) EXPECT_EQ(runs[k].hash, runs[0].hash) << k + 1 << " workers vs 1";
  // The hash sees a change of one position by a few ulps at the start.
  const WorkerRun nudged = runWith(2, s, 1e-18);
  EXPECT_NE(nudged.hash, runs[0].hash);
}

INSTANTIATE_TEST_SUITE_P(Solvers, Determinism,
                         ::testing::Values(Case{"coloured_cholmod", ContactSolverKind::Coloured, PressureSolverKind::Cholmod},
                                           Case{"strip_cg_lagged", ContactSolverKind::Strip, PressureSolverKind::CgLagged},
                                           Case{"banded_cg_lagged", ContactSolverKind::Banded, PressureSolverKind::CgLagged},
                                           Case{"coloured_cg", ContactSolverKind::Coloured, PressureSolverKind::Cg},
                                           Case{"jacobi_cholmod", ContactSolverKind::Jacobi, PressureSolverKind::Cholmod},
                                           Case{"apgd_cg_lagged", ContactSolverKind::Apgd, PressureSolverKind::CgLagged},
                                           Case{"adaptive_cg_lagged", ContactSolverKind::Coloured, PressureSolverKind::CgLagged, true},
                                           Case{"coloured_active_set", ContactSolverKind::Coloured, PressureSolverKind::CgLagged, false, true},
                                           Case{"banded_active_set", ContactSolverKind::Banded, PressureSolverKind::CgLagged, false, true}),
                         [](const auto &param_info) { return std::string(param_info.param.name); });

}  // namespace
}  // namespace gg
