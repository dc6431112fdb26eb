// Gas-phase benchmarks on the paper's cell (56 mm x 68 mm) with a synthetic packing: a jittered
// hexagonal lattice of ~160k discs of 140 um (spacing 146 um, rho2 ~ 0.83) filling the top 53 mm, so
// that the air gap sits below, the column falling at 1 cm/s (the early Rayleigh-Taylor state: the
// -P div u source at the interface is active). No packing file is read.
//
//   BM_Smooth/<nodes_across>/<workers>               grains -> grid fields
//   BM_PressureStep/<solver>/<nodes_across>          assembly + solve of one step, h = 1e-5 s, 2 workers;
//                                                    grains advance by h v and are re-smoothed between
//                                                    steps (untimed), so the matrix evolves
//                                                    (cg_lagged_N: refresh every N steps; _guess0 / _guess2:
//                                                    initial guess p^n / quadratic, default linear;
//                                                    _supernodal: CHOLMOD's supernodal factor;
//                                                    _serial_solve: CHOLMOD's serial triangular
//                                                    solves, gas.parallel_solve = false)
//
// Grids: 160 across (the paper, 160 x 194), 320 (320 x 389) and 640 (640 x 777). Each pressure
// benchmark reports `ms_per_step` (wall) and `cpu_ms_per_step` (calling thread), and
// `ratio_to_cholmod` / `cpu_ratio_to_cholmod`: its time per step over the median step of CHOLMOD
// (simplicial LDL^T, refactorised every step) on the same grid, measured in the same process;
// `iterations` = solver iterations (CG updates) per step.
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cmath>
#include <map>
#include <random>
#include <vector>

#include "engine/gas/gas_phase.hpp"
#include "solvers/pressure/petsc_solver.hpp"

namespace {

using gg::CellBox;
using gg::GasPhase;
using gg::GasSettings;
using gg::Grains;
using gg::PressureSolverKind;

const CellBox kPaperCell{0.056, 0.068};
constexpr double kH = 1e-5;  // time step (s)

const Grains &paperGrains() {
  static const Grains g = [] {
    Grains out;
    out.density = 1050;
    const double r = 70e-6, s = 146e-6, dy = s * std::sqrt(3.0) / 2;
    const double y0 = kPaperCell.height - 0.053 + r, y1 = kPaperCell.height - r;
    std::mt19937_64 rng(42);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    int row = 0;
    for (double y = y0; y <= y1; y += dy, ++row)
      for (double x = r + (row % 2) * s / 2; x <= kPaperCell.width - r; x += s)
        out.add({x + 2e-6 * u(rng), std::min(y1, y + 2e-6 * u(rng))}, r, {1e-3 * u(rng), -0.01 + 1e-3 * u(rng)});
    return out;
  }();
  return g;
}

GasSettings settings(int nodes_across, PressureSolverKind solver, bool supernodal = false, int lag = 10) {
  GasSettings s;
  s.enabled = true;
  s.nodes_across = nodes_across;
  s.solver = solver;
  s.supernodal = supernodal;
  s.lag = lag;
  return s;
}

void BM_Smooth(benchmark::State &state) {
  const int nx = static_cast<int>(state.range(0));
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(1)));
  const Grains &g = paperGrains();
  GasPhase gas(settings(nx, PressureSolverKind::Cg), kPaperCell, g);
  for (auto _ : state) {
    gas.smooth(g);
    benchmark::DoNotOptimize(gas.rho2().data());
  }
  state.counters["grains"] = static_cast<double>(g.size());
  state.counters["ny"] = gas.grid().ny;
}
BENCHMARK(BM_Smooth)->ArgsProduct({{160, 320, 640}, {1, 2}})->ArgNames({"nx", "workers"})
    ->Unit(benchmark::kMillisecond);

double threadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

struct StepTime {
  double wall = 0, cpu = 0;  // s per step: median wall time, median calling-thread CPU time
};

// The grains move with their (fixed) velocities and are smoothed again before every solve, outside
// the timed part, so that the matrix evolves as in a run (kappa, phi, u change; cg-lagged's factor
// goes stale). Returns the wall and calling-thread CPU time of the solve alone (s).
StepTime timedStep(GasPhase &gas, Grains &g, gg::PressureSolveStatus *status = nullptr) {
  for (std::size_t i = 0; i < g.size(); ++i) g.x[i] += kH * g.v[i];
  gas.smooth(g);
  const auto t0 = std::chrono::steady_clock::now();
  const double c0 = threadCpuSeconds();
  const gg::PressureSolveStatus st = gas.solvePressure(kH);
  const double c = threadCpuSeconds() - c0;
  const double w = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (status) *status = st;
  return {w, c};
}

// Median time per step of `steps` pressure steps after `warm` warm-up steps.
StepTime medianStep(GasPhase &gas, Grains &g, int warm, int steps) {
  for (int k = 0; k < warm; ++k) timedStep(gas, g);
  std::vector<double> w, c;
  for (int k = 0; k < steps; ++k) {
    const StepTime t = timedStep(gas, g);
    w.push_back(t.wall);
    c.push_back(t.cpu);
  }
  std::sort(w.begin(), w.end());
  std::sort(c.begin(), c.end());
  return {w[w.size() / 2], c[c.size() / 2]};
}

// CHOLMOD refactor-every-step cost per grid, measured once per process (the reference of the ratios).
StepTime cholmodReference(int nx) {
  static std::map<int, StepTime> ref;
  auto it = ref.find(nx);
  if (it != ref.end()) return it->second;
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, 2);
  Grains g = paperGrains();
  GasPhase gas(settings(nx, PressureSolverKind::Cholmod), kPaperCell, g);
  const StepTime t = medianStep(gas, g, 2, nx >= 640 ? 3 : 7);
  ref[nx] = t;
  return t;
}

void BM_PressureStep(benchmark::State &state, PressureSolverKind kind, bool supernodal, int lag, int guess = -1,
                     bool parallel_solve = true) {
  const int nx = static_cast<int>(state.range(0));
  if (kind == PressureSolverKind::Petsc && !gg::petscAvailable()) {
    state.SkipWithError("petsc: not in this build");
    return;
  }
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, 2);
  const StepTime ref = cholmodReference(nx);
  Grains g = paperGrains();
  GasSettings gs = settings(nx, kind, supernodal, lag);
  if (guess >= 0) gs.guess_order = guess;  // otherwise the scene default
  gs.parallel_solve = parallel_solve;
  GasPhase gas(gs, kPaperCell, g);
  // Past the first steps' transient (fewer on the big grids, where a CG step takes seconds); any
  // window of `lag` consecutive solves holds exactly one refresh.
  const int warm = nx <= 160 ? 10 : nx <= 320 ? 5 : 2;
  for (int k = 0; k < warm; ++k) timedStep(gas, g);
  // cg-lagged: one benchmark iteration = one full refresh cycle of `lag` steps, so that the refresh
  // is amortised exactly; the others: one step. The reported (manual) time is the solves' alone.
  const int per_iter = kind == PressureSolverKind::CgLagged || kind == PressureSolverKind::Petsc ? lag : 1;
  double total = 0, cpu = 0, iters = 0;
  long n = 0;
  bool ok = true;
  for (auto _ : state) {
    double wall = 0;
    for (int k = 0; k < per_iter; ++k) {
      gg::PressureSolveStatus st;
      const StepTime t = timedStep(gas, g, &st);
      wall += t.wall;
      cpu += t.cpu;
      iters += st.iterations;
      ok = ok && st.ok;
      ++n;
    }
    total += wall;
    state.SetIterationTime(wall);
  }
  if (!ok) state.SkipWithError(gas.lastSolveStatus().message.c_str());
  state.counters["steps_per_iter"] = per_iter;
  state.counters["ms_per_step"] = 1e3 * total / static_cast<double>(n);
  // CPU time of the calling thread (the solves are serial; the assembly's share on the other
  // worker is not counted): a load-insensitive companion of the wall time on a shared machine.
  state.counters["cpu_ms_per_step"] = 1e3 * cpu / static_cast<double>(n);
  state.counters["iterations"] = iters / static_cast<double>(n);
  state.counters["cholmod_ms"] = 1e3 * ref.wall;
  state.counters["ratio_to_cholmod"] = (total / static_cast<double>(n)) / ref.wall;
  state.counters["cpu_ratio_to_cholmod"] = (cpu / static_cast<double>(n)) / ref.cpu;
  state.counters["unknowns"] = static_cast<double>(gas.grid().nx) * gas.grid().ny;
}

// All solvers on the three grids; cg-lagged's refresh cadence (lag 10 = scene default, 25, 50) as a
// cost knob on the two smaller grids only (at 640 a stale factor needs tens of iterations: lag 50
// alone takes minutes there).
#define GAS_PRESSURE_BENCH(name, kind, supernodal, lag, grids)                                        \
  BENCHMARK_CAPTURE(BM_PressureStep, name, kind, supernodal, lag)->ArgsProduct({grids})->ArgName("nx") \
      ->UseManualTime()->Unit(benchmark::kMillisecond)
#define GAS_ALL_GRIDS {160, 320, 640}
#define GAS_SMALL_GRIDS {160, 320}

GAS_PRESSURE_BENCH(cholmod, PressureSolverKind::Cholmod, false, 10, GAS_ALL_GRIDS);
GAS_PRESSURE_BENCH(cholmod_supernodal, PressureSolverKind::Cholmod, true, 10, GAS_ALL_GRIDS);
GAS_PRESSURE_BENCH(umfpack, PressureSolverKind::Umfpack, false, 10, GAS_ALL_GRIDS);
GAS_PRESSURE_BENCH(cg, PressureSolverKind::Cg, false, 10, GAS_ALL_GRIDS);
GAS_PRESSURE_BENCH(cg_lagged, PressureSolverKind::CgLagged, false, 10, GAS_ALL_GRIDS);
// PETSc's CG + BoomerAMG (gas.solver = "petsc"), the hierarchy rebuilt every step (lag 1) and every 10
// steps; one process here (across ranks: gasgrain_mpi_bench --gas-solver petsc).
GAS_PRESSURE_BENCH(petsc_1, PressureSolverKind::Petsc, false, 1, GAS_ALL_GRIDS);
GAS_PRESSURE_BENCH(petsc, PressureSolverKind::Petsc, false, 10, GAS_ALL_GRIDS);
GAS_PRESSURE_BENCH(cg_lagged_25, PressureSolverKind::CgLagged, false, 25, GAS_SMALL_GRIDS);
GAS_PRESSURE_BENCH(cg_lagged_50, PressureSolverKind::CgLagged, false, 50, GAS_SMALL_GRIDS);
// The same with CHOLMOD's supernodal factor as the preconditioner (gas.supernodal): its triangular
// solves work on dense blocks, where the simplicial one walks the factor column by column.
GAS_PRESSURE_BENCH(cg_lagged_50_supernodal, PressureSolverKind::CgLagged, true, 50, GAS_SMALL_GRIDS);
// The initial guess of cg-lagged (lag 50) side by side: p^n alone, and the quadratic extrapolation
// (the default is linear). The grains here move at constant velocity, the best case for
// extrapolation; in a coupled run the contact solve's jitter leaves less to gain (scene.hpp).
BENCHMARK_CAPTURE(BM_PressureStep, cg_lagged_50_guess0, PressureSolverKind::CgLagged, false, 50, 0)
    ->ArgsProduct({GAS_SMALL_GRIDS})->ArgName("nx")->UseManualTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_PressureStep, cg_lagged_50_guess2, PressureSolverKind::CgLagged, false, 50, 2)
    ->ArgsProduct({GAS_SMALL_GRIDS})->ArgName("nx")->UseManualTime()->Unit(benchmark::kMillisecond);
// CHOLMOD's own serial triangular solves (gas.parallel_solve = false) beside the default two-worker
// ones, for the refactorising and the lagged solver.
BENCHMARK_CAPTURE(BM_PressureStep, cholmod_serial_solve, PressureSolverKind::Cholmod, false, 10, -1, false)
    ->ArgsProduct({GAS_SMALL_GRIDS})->ArgName("nx")->UseManualTime()->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_PressureStep, cg_lagged_50_serial_solve, PressureSolverKind::CgLagged, false, 50, -1, false)
    ->ArgsProduct({GAS_SMALL_GRIDS})->ArgName("nx")->UseManualTime()->Unit(benchmark::kMillisecond);

}  // namespace
