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
// Tiling (tilePacking, tools/driver/tile_packing.hpp): copies side by side at multiples of the
// packing's cell width, the upper row of copies shifted up by the packing's column top so it rests
// on the lower one; then the scene places the tiled grains as it places a stored packing (flip
// about the cell centre).
//
// State: per size, the size's scene (without GASGRAIN_BENCH_SET) run from t = 0 for
// GASGRAIN_BENCH_WARMUP_STEPS steps (default 1000 = 10 ms at h = 1e-5 s; minutes at 160k and 640k),
// stored as a checkpoint in the packing cache (bench-state-<size>-<key>.ckpt, keyed by the scene,
// packing and warm-up; GASGRAIN_BENCH_FRESH_STATE=1 makes it anew) and read back by later processes
// and builds, so that every build and every GASGRAIN_BENCH_SET configuration is timed from the very
// same state (its own state only when the overrides change the grid). Each benchmark run restores
// it (grains, t, step, warm start, pressure and the gas phase's restart state, as a resume does:
// bit-identical, the state hash checked), runs kUntimedSteps untimed steps, then times a fixed
// number of single steps (SizeSpec::steps, the benchmark's iterations), the same steps at 1 and 2
// workers. Counters: per-stage ms per step from World::profile (detect_ms, colour_ms,
// contact_solve_ms, smooth_ms, pressure_ms, ...), sweeps per step, pressure iterations, rows,
// ns_per_grain (step time / grains), the simulated time t_ms and state_id (the low 32 bits of the
// state's hash: equal ids, equal states).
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

#include "core/hash.hpp"
#include "bench/bench_common.hpp"
#include "tools/driver/hard_states.hpp"
#include "io/atomic_file.hpp"
#include "io/checkpoint.hpp"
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
  // Every state pinned as the stored hard states are (tools/driver/hard_states.hpp): BM_Step
  // measures the same step as it always did.
  const auto pin = [](std::vector<std::string> extra = {}) { return pinnedFlipSettings(std::move(extra)); };
  static const std::vector<SizeSpec> s = {
      {"10k", "pack-small", "flip-small", pin(), 1, 20},
      {"40k", "pack-small", "flip-small", pin({"cell.width=0.028", "cell.height=0.034", "gas.nodes_across=80"}), 2, 10},
      {"160k", "pack-paper", "flip", pin(), 1, 5},
      {"640k", "pack-paper", "flip", pin({"cell.width=0.112", "cell.height=0.136", "gas.nodes_across=320"}), 2, 3},
      // Stand-ins from pack-small while pack-paper is not made: the same cells and grids as 160k and
      // 640k, tiled 4 x 4 and 8 x 8 from the 9800-grain packing (its 14 mm x 17 mm cell is the paper's
      // scaled by 1/4).
      {"156k", "pack-small", "flip-small", pin(cell156kSettings()), 4, 5},
      {"627k", "pack-small", "flip-small", pin({"cell.width=0.112", "cell.height=0.136", "gas.nodes_across=320"}), 8, 3},
  };
  return s;
}

}  // namespace


namespace {

struct StepFixture {
  World world;
  Checkpoint state;  // the warmed-up state, restored before each benchmark run
  int warmup_steps = 0;

  void restore() { restoreState(world, state); }  // throws unless the state hash comes out as stored
};

// The grains a size starts from: the stored packing, tiled, placed as the scene places a packing.
Grains startGrains(const SizeSpec &spec, const Scene &scene) {
  const Packing &pk = bench::storedPacking(spec.packing);
  Grains g = spec.tiles > 1 ? tilePacking(pk, spec.tiles).grains : pk.grains;
  placePacking(g, scene);
  return g;
}

// Runs `scene` from its start grains for `steps` steps at 2 workers; returns the state as checkpoint bytes.
std::string warmUp(const SizeSpec &spec, const Scene &scene, int steps) {
  World w = makeWorld(scene, startGrains(spec, scene));
  std::cerr << fmt::format("gasgrain_bench: BM_Step/{}: {} grains in {} x {} mm, grid {} across; warming up {} steps "
                           "at 2 workers\n",
                           spec.name, w.grains.size(), 1e3 * scene.cell.width, 1e3 * scene.cell.height,
                           scene.gas.nodes_across, steps);
  Workers workers(2);
  const auto t0 = std::chrono::steady_clock::now();
  auto last = t0;
  for (int k = 0; k < steps; ++k) {
    step(w);
    const auto now = std::chrono::steady_clock::now();
    if (std::chrono::duration<double>(now - last).count() > 15.0 || k + 1 == steps) {
      last = now;
      const double el = std::chrono::duration<double>(now - t0).count();
      std::cerr << fmt::format("gasgrain_bench:   {} step {}/{} t = {:.2f} ms, {:.0f} ms/step, {} sweeps, ETA {:.0f} s\n",
                               spec.name, k + 1, steps, 1e3 * w.t, 1e3 * el / (k + 1), w.profile.sweeps,
                               el / (k + 1) * (steps - k - 1));
    }
  }
  return encodeCheckpoint(w, DriverState{}, 0);
}

// The warmed-up state of `scene`, from the packing cache when an earlier process made it, else
// warmed up and stored there (GASGRAIN_BENCH_FRESH_STATE=1: warmed up anew, replacing the file).
// The file is keyed by everything the state depends on (the resolved scene, the packing, the warm-up
// length, the checkpoint format), not by the build: two builds time the very same state, so a
// change that alters round-off no longer changes the state it is timed on (1000 warm-up steps
// turned a 1e-13 change of the pressure into 90.6 against 105.6 sweeps per step, bench/README.md).
Checkpoint stepState(const SizeSpec &spec, const Scene &scene, int steps) {
  const Packing &pk = bench::storedPacking(spec.packing);
  const std::string_view xs(reinterpret_cast<const char *>(pk.grains.x.data()), pk.grains.x.size() * sizeof(Vec2));
  const std::string key = fmt::format("{}|{}|{}|{}|{:x}|{}", sceneToToml(scene), spec.packing, spec.tiles, steps,
                                      fnv1a(xs), kCheckpointFormatVersion);
  const std::filesystem::path file =
      packingCacheDir() / fmt::format("bench-state-{}-{:016x}.ckpt", spec.name, fnv1a(key));
  if (bench::envOr("GASGRAIN_BENCH_FRESH_STATE", "0") != "1" && std::filesystem::exists(file)) {
    try {
      Checkpoint c = readCheckpoint(file);
      std::cerr << fmt::format("gasgrain_bench: BM_Step/{}: state at t = {:.2f} ms (step {}) from {}\n", spec.name,
                               1e3 * c.t, c.step, file.string());
      return c;
    } catch (const CheckpointError &e) {
      std::cerr << fmt::format("gasgrain_bench: BM_Step/{}: {}; warming up anew\n", spec.name, e.what());
    }
  }
  const auto t0 = std::chrono::steady_clock::now();
  const std::string bytes = warmUp(spec, scene, steps);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::filesystem::create_directories(file.parent_path());
  writeTextAtomically(file, bytes);
  std::cerr << fmt::format("gasgrain_bench: BM_Step/{}: warmed up in {:.0f} s; state stored in {}\n", spec.name,
                           seconds, file.string());
  return decodeCheckpoint(bytes, file.string());  // the bytes a later process reads: the same state either way
}

std::unique_ptr<StepFixture> makeStepFixture(const SizeSpec &spec) {
  std::vector<std::string> overrides = spec.overrides;
  const Scene base = loadScene(spec.scene, overrides);
  for (const std::string &o : bench::benchOverrides()) overrides.push_back(o);
  const Scene scene = loadScene(spec.scene, overrides);
  auto f = std::make_unique<StepFixture>();
  f->warmup_steps = std::stoi(bench::envOr("GASGRAIN_BENCH_WARMUP_STEPS", "1000"));
  // The state of the size's own scene, whatever GASGRAIN_BENCH_SET says, so that configurations are
  // timed on the same state; one of its own only when the state does not fit the overridden scene.
  f->state = stepState(spec, base, f->warmup_steps);
  f->world = makeWorld(scene, Grains{});
  if (const std::string why = stateMismatch(f->world, f->state); !why.empty()) {
    std::cerr << fmt::format("gasgrain_bench: BM_Step/{}: the state of the scene without GASGRAIN_BENCH_SET does not "
                             "fit the scene with it ({}); using a state of its own\n",
                             spec.name, why);
    f->state = stepState(spec, scene, f->warmup_steps);
  } else {
    bench::restartPressureSolverIfChanged(f->state, scene.gas.solver, base.gas.solver);
  }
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
  try {
    f->restore();
  } catch (const std::exception &e) {
    state.SkipWithError(fmt::format("BM_Step/{}: {}", spec->name, e.what()).c_str());
    return;
  }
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
  // Low 32 bits of the timed state's hash (exact in a double): results with the same state_id were
  // timed from the very same state.
  state.counters["state_id"] = static_cast<double>(f->state.state_hash & 0xffffffffu);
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
