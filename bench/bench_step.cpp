// BM_Step/<size>/<workers>: the full coupled step (gas on, contacts warm-started and solved to the
// scene's tolerance 1e-4) in the flipped state at t ~ 10 ms, at 1 and 2 TBB workers (set inside the
// benchmark with tbb::global_control). Sizes, all with the same grains and grid spacing 0.35 mm:
//
//   10k    scene flip-small as built in (pack-small, 9800 grains, 14 mm x 17 mm, 40 x 49 grid)
//   40k    flip-small in a 28 mm x 34 mm cell with pack-small tiled 2 x 2 (39 200 grains, 80 x 97)
//   160k   scene flip as built in (pack-paper, 160 000 grains, 56 mm x 68 mm, 160 x 194)
//   640k   flip in a 112 mm x 136 mm cell with pack-paper tiled 2 x 2 (640 000 grains, 320 x 389)
//   156k   flip-small in the 160k cell and grid with pack-small tiled 4 x 4 (156 800 grains)
//   627k   flip-small in the 640k cell and grid with pack-small tiled 8 x 8 (627 200 grains)
//          (the last two: stand-ins for 160k and 640k that need only pack-small)
//
// Tiling (bench::tilePacking): copies side by side at multiples of the packing's cell width, the upper row of
// copies shifted up by the packing's column top so it rests on the lower one; then the scene places
// the tiled grains as it places a stored packing (flip about the cell centre).
//
// State: per size, once per process, the World is built and run from t = 0 for
// GASGRAIN_BENCH_WARMUP_STEPS steps (default 1000 = 10 ms at h = 1e-5 s; minutes at 160k and 640k),
// and that state is saved in the fixture. Each benchmark run restores it (grains, t, step, warm start,
// pressure and the gas phase's restart state, as a checkpoint does: bit-identical), runs kUntimedSteps
// untimed steps, then times a fixed number of single steps (SizeSpec::steps, the benchmark's
// iterations), the same steps at 1 and 2 workers. Counters: per-stage ms per step from
// World::profile (detect_ms, colour_ms, contact_solve_ms, smooth_ms, pressure_ms, ...), sweeps per
// step, pressure iterations, rows, ns_per_grain (step time / grains) and the simulated time t_ms.
#include <benchmark/benchmark.h>
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "bench/bench_common.hpp"
#include "engine/setup.hpp"

namespace {

using namespace gg;
using gg::bench::Stopwatch;
using gg::bench::Workers;

constexpr int kUntimedSteps = 2;  // after a restore: first-touch of the arrays at this worker count

struct SizeSpec {
  const char *name;
  const char *packing;  // stored packing
  const char *scene;    // built-in scene
  std::vector<std::string> overrides;
  int tiles;            // tiles x tiles copies of the packing
  int steps;            // timed steps per repetition: fixed, so that every repetition and both worker
                        // counts time the very same steps from the very same state
};

const std::vector<SizeSpec> &sizes() {
  static const std::vector<SizeSpec> s = {
      {"10k", "pack-small", "flip-small", {}, 1, 20},
      {"40k", "pack-small", "flip-small", {"cell.width=0.028", "cell.height=0.034", "gas.nodes_across=80"}, 2, 10},
      {"160k", "pack-paper", "flip", {}, 1, 5},
      {"640k", "pack-paper", "flip", {"cell.width=0.112", "cell.height=0.136", "gas.nodes_across=320"}, 2, 3},
      // Stand-ins from pack-small while pack-paper is not made: the same cells and grids as 160k and
      // 640k, tiled 4 x 4 and 8 x 8 from the 9800-grain packing (its 14 mm x 17 mm cell is the paper's
      // scaled by 1/4).
      {"156k", "pack-small", "flip-small", {"cell.width=0.056", "cell.height=0.068", "gas.nodes_across=160"}, 4, 5},
      {"627k", "pack-small", "flip-small", {"cell.width=0.112", "cell.height=0.136", "gas.nodes_across=320"}, 8, 3},
  };
  return s;
}

}  // namespace


namespace {

struct StepFixture {
  World world;
  // The warmed-up state, restored before each benchmark run.
  Grains grains;
  double t = 0;
  int64_t step = 0;
  WarmStart warm;
  std::vector<double> pressure;
  GasRestartState gas;  // besides p: what a checkpoint keeps (cg-lagged's cadence, d in kappa, ...)
  int warmup_steps = 0;
  double warmup_seconds = 0;  // wall (s)

  void save() {
    grains = world.grains;
    t = world.t;
    step = world.step;
    warm = world.contacts.warm;
    pressure.assign(world.gas->pressure().begin(), world.gas->pressure().end());
    gas = world.gas->restartState();
  }
  void restore() {
    world.grains = grains;
    world.t = t;
    world.step = step;
    world.contacts.warm = warm;
    std::copy(pressure.begin(), pressure.end(), world.gas->pressureMutable().begin());
    world.gas->restore(gas, world.grains);
  }
};

std::unique_ptr<StepFixture> makeStepFixture(const SizeSpec &spec) {
  const Packing &pk = bench::storedPacking(spec.packing);
  std::vector<std::string> overrides = spec.overrides;
  for (const std::string &o : bench::benchOverrides()) overrides.push_back(o);
  const Scene scene = loadScene(spec.scene, overrides);
  Grains g = spec.tiles > 1 ? bench::tilePacking(pk, spec.tiles).grains : pk.grains;
  placePacking(g, scene);
  auto f = std::make_unique<StepFixture>();
  f->world = makeWorld(scene, std::move(g));
  World &w = f->world;
  f->warmup_steps = std::stoi(bench::envOr("GASGRAIN_BENCH_WARMUP_STEPS", "1000"));
  std::cerr << fmt::format("gasgrain_bench: BM_Step/{}: {} grains in {} x {} mm, grid {} across; warming up {} steps "
                           "at 2 workers (once per process)\n",
                           spec.name, w.grains.size(), 1e3 * scene.cell.width, 1e3 * scene.cell.height,
                           scene.gas.nodes_across, f->warmup_steps);
  Workers workers(2);
  const auto t0 = std::chrono::steady_clock::now();
  auto last = t0;
  for (int k = 0; k < f->warmup_steps; ++k) {
    step(w);
    const auto now = std::chrono::steady_clock::now();
    if (std::chrono::duration<double>(now - last).count() > 15.0 || k + 1 == f->warmup_steps) {
      last = now;
      const double el = std::chrono::duration<double>(now - t0).count();
      std::cerr << fmt::format("gasgrain_bench:   {} step {}/{} t = {:.2f} ms, {:.0f} ms/step, {} sweeps, ETA {:.0f} s\n",
                               spec.name, k + 1, f->warmup_steps, 1e3 * w.t, 1e3 * el / (k + 1), w.profile.sweeps,
                               el / (k + 1) * (f->warmup_steps - k - 1));
    }
  }
  f->warmup_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  f->save();
  return f;
}

StepFixture *stepFixture(const SizeSpec &spec, std::string &error) {
  static std::map<std::string, std::unique_ptr<StepFixture>> fixtures;
  static std::map<std::string, std::string> failures;
  if (auto it = fixtures.find(spec.name); it != fixtures.end()) return it->second.get();
  if (auto it = failures.find(spec.name); it != failures.end()) { error = it->second; return nullptr; }
  try {
    return (fixtures[spec.name] = makeStepFixture(spec)).get();
  } catch (const std::exception &e) {
    fixtures.erase(spec.name);
    error = failures[spec.name] = e.what();
    return nullptr;
  }
}

void BM_Step(benchmark::State &state, const SizeSpec *spec, int workers) {
  std::string err;
  StepFixture *f = stepFixture(*spec, err);
  if (!f) { state.SkipWithError(err.c_str()); return; }
  Workers wk(workers);
  World &w = f->world;
  f->restore();
  for (int k = 0; k < kUntimedSteps; ++k) step(w);
  const double t_start = w.t;
  std::array<double, static_cast<int>(Stage::Count)> stage{};
  double sweeps = 0, pressure_iters = 0, rows = 0, row_updates = 0;
  int unconverged = 0, pressure_failed = 0;
  Stopwatch sw;
  for (auto _ : state) {
    sw.time(state, [&] { step(w); });
    const StepProfile &p = w.profile;
    for (int s = 0; s < static_cast<int>(Stage::Count); ++s) stage[s] += p.seconds[s];
    sweeps += p.sweeps;
    row_updates += static_cast<double>(p.row_updates);
    pressure_iters += p.pressure_iterations;
    rows += static_cast<double>(w.contacts.rows.size());
    unconverged += p.contacts_converged ? 0 : 1;
    pressure_failed += p.pressure_ok ? 0 : 1;
  }
  const double n = static_cast<double>(state.iterations());
  for (Stage s : composedStages(w)) state.counters[fmt::format("{}_ms", stageName(s))] = 1e3 * stage[static_cast<int>(s)] / n;
  state.counters["workers"] = workers;
  state.counters["cores"] = sw.total > 0 ? sw.cpu / sw.total : 0.0;  // cores obtained: CPU / wall
  state.counters["grains"] = static_cast<double>(w.grains.size());
  state.counters["rows"] = rows / n;
  state.counters["sweeps"] = sweeps / n;
  state.counters["row_updates"] = row_updates / n;  // < sweeps * rows with contacts.active_set
  state.counters["unconverged_steps"] = unconverged;
  state.counters["pressure_iters"] = pressure_iters / n;
  state.counters["pressure_failed"] = pressure_failed;
  state.counters["ns_per_grain"] = 1e9 * sw.total / (n * static_cast<double>(w.grains.size()));
  state.counters["t_ms"] = 1e3 * t_start;
  state.counters["warmup_steps"] = f->warmup_steps;
}

const bool registered = [] {
  for (const SizeSpec &s : sizes())
    for (int w : {1, 2})
      benchmark::RegisterBenchmark(fmt::format("BM_Step/{}/{}", s.name, w).c_str(), BM_Step, &s, w)
          ->UseManualTime()->MeasureProcessCPUTime()
          ->Iterations(s.steps)
          ->Unit(benchmark::kMillisecond);
  return true;
}();

}  // namespace
