// Contact benchmarks on the stored 160k packing (pack-paper; GASGRAIN_BENCH_PACKING=pack-small for a
// quick check on 9800 grains, pack-small-4x4 for pack-small tiled 4 x 4: 156 800 grains in the
// paper's 56 mm x 68 mm cell, a stand-in while pack-paper is not made). The state is the settled packing at rest under gravity, with the flip
// scene's contact settings (e = 0.5, tolerance 1e-4, relaxation 1, predictive rows) and gas off:
// the packing is loaded once per process into a static fixture, its stored impulses (rescaled from
// the packing's time step to the scene's) warm-start kSettleSteps ordinary steps, and the rows are
// then detected once more, warm-started with the impulses of the last of those steps.
//
//   BM_Detect/<workers>                  binGrains + detectContacts (cell list, candidates, rows)
//   BM_ContactSweep/<solver>/<workers>   one Gauss-Seidel sweep over all rows: sequential (1 worker
//                                        only), coloured, strip; 1 or 2 TBB workers
//   BM_ContactSolve/<solver>/<cold|warm> the whole solve to tolerance 1e-4 from v^n + h g, impulses
//                                        zero (cold) or of the previous step (warm); 2 workers;
//                                        also jacobi and apgd (an APGD "sweep" is one iteration:
//                                        two row passes and a grain pass, plus backtracking)
//   BM_SweepFloor/<workers>              the same solveRow arithmetic on the same rows (colour
//                                        order), no barriers, no shared lines: worker k sweeps its
//                                        contiguous 1/workers of the rows on a private velocity copy
//   BM_SweepFloor/banded/<workers>       the same over the rows in the banded solver's layout
//   BM_Colour                            the coloured solver's colour stage (serial), on the detected rows
//
// The worker count is set inside each benchmark with tbb::global_control, never with ->Threads().
// All times are manual: only the timed region counts (state copies for the solve are outside it).
// Counters: ns_per_update = time / row updates (wall), ns_per_update_core = that x workers,
// cpu_ns_per_update = process CPU time (all threads) / row updates: the per-core cost that a loaded
// machine's waiting for a core does not inflate.
#include <benchmark/benchmark.h>
#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "bench/bench_common.hpp"
#include "solvers/contact/contact_error.hpp"
#include "engine/setup.hpp"
#include "solvers/contact/contact_solver.hpp"

namespace {

using namespace gg;
using gg::bench::Stopwatch;
using gg::bench::Workers;

// Ordinary steps from the stored impulses before the rows are taken: the packing was relaxed with
// e = 0, h = 5e-5 s and tolerance 1e-3; under the flip scene's settings its first ~5 steps are a
// transient (pack-small: 2000, 1786, 1859, 353, 219 sweeps, then 80-110 per step).
const int kSettleSteps = std::stoi(gg::bench::envOr("GASGRAIN_BENCH_SETTLE_STEPS", "10"));

// The detection parameters of a step of `w` (what step.cpp's context builds from the scene): the gap
// margin also covers the fastest approach within a step.
DetectParams detectParams(const World &w) {
  const Scene &s = w.scene;
  double vmax2 = 0;
  for (const Vec2 &v : w.grains.v) vmax2 = std::max(vmax2, dot(v, v));
  const double h = s.time.h;
  return {h, std::max(s.contacts.margin * w.d_max, 2.0 * std::sqrt(vmax2) * h), s.contacts.restitution,
          s.contacts.predictive, s.contacts.activation_gamma, s.contacts.overlap_correction, s.walls.enabled, s.cell};
}

struct ContactFixture {
  std::string packing;                // pack-paper or pack-small
  World world;                        // the settled packing after kSettleSteps steps
  DetectParams detect{};
  double side = 0;                    // cell-list side (m)
  std::vector<ContactRow> rows;       // detection order, p = previous step's impulses
  std::vector<uint32_t> strip_begin;  // detection strips
  BandLayout bands;                   // strip solver's bands over `rows`
  std::vector<ContactRow> coloured;   // the rows in colour order
  ColourLayout colouring;
  std::vector<ContactRow> banded;     // the rows in (band, colour) order
  BandColourLayout band_colouring;
  std::vector<Vec2> v_free;           // v^n + h g: what the solver starts from
  ContactSolveParams solve;
};

std::unique_ptr<ContactFixture> makeFixture() {
  auto f = std::make_unique<ContactFixture>();
  f->packing = bench::envOr("GASGRAIN_BENCH_PACKING", "pack-paper");
  const bench::PackingName name = bench::parsePackingName(f->packing);
  const Packing &base = bench::storedPacking(name.base);
  const Packing tiled = name.tiles > 1 ? bench::tilePacking(base, name.tiles) : Packing{};
  const Packing &pk = name.tiles > 1 ? tiled : base;
  std::vector<std::string> overrides = {"grains.transform=none", "gas.enabled=false",
                                        fmt::format("cell.width={}", pk.meta.cell_width),
                                        fmt::format("cell.height={}", pk.meta.cell_height)};
  for (const std::string &o : bench::benchOverrides()) overrides.push_back(o);
  const Scene scene = loadScene(bench::flipSceneOf(name.base), overrides);
  Grains g = pk.grains;
  placePacking(g, scene);  // as stored: velocities zero, ids = file order
  f->world = makeWorld(scene, std::move(g));
  World &w = f->world;

  // Warm start of the first step: the packing's impulses, rescaled to this scene's time step
  // (an impulse at rest is a force times h).
  const double scale = scene.time.h / loadScene(name.base).time.h;
  std::vector<ContactRow> stored(pk.contacts.p.size());
  for (std::size_t k = 0; k < stored.size(); ++k)
    stored[k] = {pk.contacts.i[k], pk.contacts.j[k], 0, 0, 0, 0, scale * pk.contacts.p[k]};
  w.contacts.warm.store(stored, w.grains.size());
  {
    Workers workers(2);
    for (int k = 0; k < kSettleSteps; ++k) {
      step(w);
      std::cerr << fmt::format("gasgrain_bench: contact fixture step {}: {} rows, {} sweeps, residual {:.2e}\n",
                               k + 1, w.contacts.rows.size(), w.profile.sweeps, w.profile.residual);
    }
  }
  f->detect = detectParams(w);
  f->side = w.d_max + f->detect.margin;
  CellList cells;
  binGrains(w.grains, w.scene.cell, f->side, cells);
  detectContacts(w.grains, cells, f->detect, w.contacts.warm, f->rows, &f->strip_begin);
  partitionBands(f->strip_begin, w.scene.contacts.bands, f->bands);
  f->coloured = f->rows;
  std::vector<ContactRow> scratch;
  colourContacts(f->coloured, w.grains.size(), w.scene.contacts.max_colours, f->colouring, scratch);
  f->banded = f->rows;
  colourBands(f->banded, f->strip_begin, w.scene.contacts.bands, w.grains.size(), w.scene.contacts.max_colours,
              f->band_colouring, scratch);
  f->v_free = w.grains.v;
  const Vec2 dv{0.0, w.scene.gravity.enabled ? -w.scene.gravity.g * w.scene.time.h : 0.0};
  for (Vec2 &v : f->v_free) v += dv;
  f->solve = {w.scene.contacts.tolerance, w.scene.contacts.max_sweeps, w.scene.contacts.relaxation,
              w.scene.contacts.active_set};
  std::cerr << fmt::format("gasgrain_bench: contact fixture on {}: {} grains, {} rows, {} colours + {} overflow rows, "
                           "{} bands\n",
                           f->packing, w.grains.size(), f->rows.size(), f->colouring.parallelColours(),
                           f->colouring.overflowSize(), f->bands.bands());
  return f;
}

// The fixture, built on first use; nullptr (and the reason in `error`) when it cannot be built.
const ContactFixture *fixture(std::string &error) {
  static std::string failure;
  static const std::unique_ptr<ContactFixture> f = [] {
    try {
      return makeFixture();
    } catch (const std::exception &e) {
      failure = e.what();
      return std::unique_ptr<ContactFixture>{};
    }
  }();
  error = failure;
  return f.get();
}

// Jacobi and APGD: whole solves only (BM_ContactSolve); their iteration is not a GS sweep.
enum class SolverKind { Sequential, Coloured, Banded, Strip, Jacobi, Apgd };
const char *solverName(SolverKind k) {
  switch (k) {
    case SolverKind::Sequential: return "sequential";
    case SolverKind::Coloured: return "coloured";
    case SolverKind::Banded: return "banded";
    case SolverKind::Strip: return "strip";
    case SolverKind::Jacobi: return "jacobi";
    case SolverKind::Apgd: return "apgd";
  }
  return "?";
}

void setCommonCounters(benchmark::State &state, const ContactFixture &f) {
  state.counters["grains"] = static_cast<double>(f.world.grains.size());
  state.counters["rows"] = static_cast<double>(f.rows.size());
}

void BM_Detect(benchmark::State &state, int workers) {
  std::string err;
  const ContactFixture *f = fixture(err);
  if (!f) { state.SkipWithError(err.c_str()); return; }
  Workers wk(workers);
  const World &w = f->world;
  CellList cells;
  std::vector<ContactRow> rows;
  std::vector<uint32_t> strips;
  DetectScratch scratch;  // kept across iterations, as the step keeps it
  Stopwatch sw;
  for (auto _ : state) {
    sw.time(state, [&] {
      binGrains(w.grains, w.scene.cell, f->side, cells);
      detectContacts(w.grains, cells, f->detect, w.contacts.warm, rows, &strips, &scratch);
    });
    benchmark::DoNotOptimize(rows.data());
  }
  setCommonCounters(state, *f);
  state.counters["contacts"] = static_cast<double>(rows.size());
  state.counters["workers"] = workers;
  state.counters["cores"] = sw.total > 0 ? sw.cpu / sw.total : 0.0;  // cores obtained: CPU / wall
  state.counters["ns_per_grain"] = 1e9 * sw.total / (static_cast<double>(state.iterations()) * w.grains.size());
}

// The coloured solver's colour stage on the detected rows (colourContacts: serial greedy colouring
// and the permutation of the rows into colour order).
void BM_Colour(benchmark::State &state) {
  std::string err;
  const ContactFixture *f = fixture(err);
  if (!f) { state.SkipWithError(err.c_str()); return; }
  const World &w = f->world;
  std::vector<ContactRow> rows, scratch;
  ColourLayout col;
  Stopwatch sw;
  for (auto _ : state) {
    rows = f->rows;  // untimed: detection order
    sw.time(state, [&] { colourContacts(rows, w.grains.size(), w.scene.contacts.max_colours, col, scratch); });
    benchmark::DoNotOptimize(rows.data());
  }
  setCommonCounters(state, *f);
  state.counters["colours"] = col.parallelColours();
  state.counters["overflow_rows"] = col.overflowSize();
  state.counters["ns_per_row"] = 1e9 * sw.total / (static_cast<double>(state.iterations()) * f->rows.size());
}

// Applies the warm-start impulses of `rows` to `v` (what a solve does before its first sweep).
void applyAll(std::span<const ContactRow> rows, std::vector<Vec2> &v, std::span<const double> inv_mass) {
  for (const ContactRow &r : rows) applyImpulse(r, v.data(), inv_mass.data());
}

void BM_ContactSweep(benchmark::State &state, SolverKind kind, int workers, SweepKernel kernel) {
  std::string err;
  const ContactFixture *f = fixture(err);
  if (!f) { state.SkipWithError(err.c_str()); return; }
  Workers wk(workers);
  const std::span<const double> im = f->world.grains.inv_mass;
  std::vector<ContactRow> rows = kind == SolverKind::Coloured ? f->coloured
                                 : kind == SolverKind::Banded ? f->banded
                                                              : f->rows;
  std::vector<Vec2> v = f->v_free;
  applyAll(rows, v, im);
  const double omega = f->solve.relaxation;
  ColouredGS coloured(kernel);
  BandedGS banded(kernel);
  StripGS strip;
  Stopwatch sw;
  for (auto _ : state) {
    std::pair<double, double> sums{};
    sw.time(state, [&] {
      switch (kind) {
        case SolverKind::Sequential: {  // SequentialGS::solve's sweep
          double dsum = 0, psum = 0;
          solveRows(rows.data(), 0, static_cast<uint32_t>(rows.size()), v.data(), im.data(), omega, dsum, psum);
          sums = {dsum, psum};
          break;
        }
        case SolverKind::Coloured: sums = coloured.sweep(rows, f->colouring, v, im, omega); break;
        case SolverKind::Banded: sums = banded.sweep(rows, f->band_colouring, v, im, omega); break;
        case SolverKind::Strip: sums = strip.sweep(rows, f->bands, v, im, omega); break;
        case SolverKind::Jacobi:
        case SolverKind::Apgd: break;  // not registered
      }
    });
    benchmark::DoNotOptimize(sums);
  }
  setCommonCounters(state, *f);
  const double updates = static_cast<double>(state.iterations()) * static_cast<double>(rows.size());
  state.counters["workers"] = workers;
  state.counters["cores"] = sw.total > 0 ? sw.cpu / sw.total : 0.0;  // cores obtained: CPU / wall
  state.counters["omega"] = omega;
  state.counters["ns_per_update"] = 1e9 * sw.total / updates;
  state.counters["ns_per_update_core"] = 1e9 * sw.total * workers / updates;
  state.counters["cpu_ns_per_update"] = 1e9 * sw.cpu / updates;
  if (kind == SolverKind::Coloured) {
    state.counters["colours"] = f->colouring.parallelColours();
    state.counters["overflow_rows"] = f->colouring.overflowSize();
  }
  if (kind == SolverKind::Strip) state.counters["bands"] = f->bands.bands();
  if (kind == SolverKind::Banded) {
    const BandColourLayout &bc = f->band_colouring;
    state.counters["bands"] = bc.bands();
    uint32_t overflow = 0;
    for (std::size_t k = bc.slots - 1; k + 1 < bc.begin.size(); k += bc.slots) overflow += bc.begin[k + 1] - bc.begin[k];
    state.counters["overflow_rows"] = overflow;
  }
}

void BM_ContactSolve(benchmark::State &state, SolverKind kind, bool warm) {
  std::string err;
  const ContactFixture *f = fixture(err);
  if (!f) { state.SkipWithError(err.c_str()); return; }
  constexpr int kWorkers = 2;
  Workers wk(kWorkers);
  const std::span<const double> im = f->world.grains.inv_mass;
  const std::vector<ContactRow> &start = kind == SolverKind::Coloured ? f->coloured
                                         : kind == SolverKind::Banded ? f->banded
                                                                      : f->rows;
  RowLayout layout;
  if (kind == SolverKind::Coloured) layout = f->colouring;
  if (kind == SolverKind::Banded) layout = f->band_colouring;
  if (kind == SolverKind::Strip) layout = f->bands;
  std::vector<ContactRow> rows;
  std::vector<Vec2> v;
  ContactSolver solver;
  switch (kind) {
    case SolverKind::Sequential: solver = SequentialGS{}; break;
    case SolverKind::Coloured: solver = ColouredGS{}; break;
    case SolverKind::Banded: solver = BandedGS{}; break;
    case SolverKind::Strip: solver = StripGS{}; break;
    case SolverKind::Jacobi: solver = JacobiSolver{}; break;
    case SolverKind::Apgd: solver = ApgdSolver{}; break;
  }
  Stopwatch sw;
  ContactSolveStats st;
  double sweeps = 0, row_updates = 0;
  bool converged = true;
  for (auto _ : state) {
    rows = start;  // untimed: a fresh copy of the step's input
    if (!warm)
      for (ContactRow &r : rows) r.p = 0.0;
    v = f->v_free;
    sw.time(state, [&] {
      st = std::visit(
          [&](auto &s) { return s.solve(rows, std::get<typename std::decay_t<decltype(s)>::Layout>(layout), v, im, f->solve); },
          solver);
    });
    sweeps += st.sweeps;
    row_updates += static_cast<double>(st.row_updates);
    converged = converged && st.converged;
  }
  setCommonCounters(state, *f);
  const double n = static_cast<double>(state.iterations());
  state.counters["workers"] = kWorkers;
  state.counters["cores"] = sw.total > 0 ? sw.cpu / sw.total : 0.0;  // cores obtained: CPU / wall
  state.counters["sweeps"] = sweeps / n;
  state.counters["row_updates"] = row_updates / n;
  state.counters["converged"] = converged ? 1 : 0;
  // The last solve's contact error (docs/MODEL.md §6.4), in m/s and in units of g h.
  const ContactError e = contactError(rows, v, f->world.grains.inv_mass);
  const Scene &sc = f->world.scene;
  const double gh = gravityStepVelocity(sc);
  state.counters["contact_error_max"] = e.max_abs;
  state.counters["contact_error_rms"] = e.rms;
  state.counters["contact_error_rel_l2"] = e.rel_l2;
  if (gh > 0) state.counters["contact_error_max_gh"] = e.max_abs / gh;
  state.counters["residual"] = st.residual;
  state.counters["tolerance"] = f->solve.tolerance;
  state.counters["omega"] = f->solve.relaxation;
  // Row updates counted by the GS solvers (fewer than sweeps x rows with contacts.active_set); the
  // others visit every row per sweep.
  const double updates = row_updates > 0 ? row_updates : sweeps * static_cast<double>(rows.size());
  state.counters["ns_per_update"] = updates > 0 ? 1e9 * sw.total / updates : 0.0;
  state.counters["cpu_ns_per_update"] = updates > 0 ? 1e9 * sw.cpu / updates : 0.0;
}

// `banded`: the rows in the banded solver's (band, colour) layout instead of the coloured one; the
// floor of a layout bounds the sweeps over that layout (on 2 workers the banded sweep ran below the
// coloured layout's floor, bench/README.md).
void BM_SweepFloor(benchmark::State &state, int workers, SweepKernel kernel, bool banded) {
  std::string err;
  const ContactFixture *f = fixture(err);
  if (!f) { state.SkipWithError(err.c_str()); return; }
  Workers wk(workers);
  const std::span<const double> im = f->world.grains.inv_mass;
  // Colour order: consecutive rows share no grain, so the floor is not a chain of dependent updates
  // (in detection order it was, and ran at 1.9x the coloured sweep's time).
  std::vector<ContactRow> rows = banded ? f->banded : f->coloured;
  std::vector<std::vector<Vec2>> v(workers, f->v_free);  // private copies: no two workers share a line
  for (auto &vk : v) applyAll(rows, vk, im);
  const double omega = f->solve.relaxation;
  const std::size_t n = rows.size();
  const std::vector<uint32_t> &cb = banded ? f->band_colouring.begin : f->colouring.begin;
  const int slots = banded ? f->band_colouring.slots : 0;
  // Ranges whose rows may share grains (the overflow colour, or each band's overflow slot): one at a time.
  auto serial = [&](std::size_t c) { return slots > 0 ? (c + 1) % slots == 0 : c + 2 == cb.size(); };
  std::vector<double> partial(2 * workers, 0.0);
  Stopwatch sw;
  for (auto _ : state) {
    sw.time(state, [&] {
      tbb::parallel_for(tbb::blocked_range<int>(0, workers, 1),
                        [&](const tbb::blocked_range<int> &r) {
                          for (int k = r.begin(); k < r.end(); ++k) {
                            // The sweep's kernel on worker k's rows, cut at colour bounds (the
                            // vector kernel needs each call's rows to share no grain).
                            const uint32_t q0 = uint32_t(n * k / workers), q1 = uint32_t(n * (k + 1) / workers);
                            double sums[2] = {0, 0};
                            for (std::size_t c = 0; c + 1 < cb.size(); ++c) {
                              const uint32_t b = std::max(cb[c], q0), e = std::min(cb[c + 1], q1);
                              const bool overflow = serial(c);
                              if (b < e)
                                sweepColourRange(overflow ? SweepKernel::Scalar : kernel, rows.data(), b, e,
                                                 v[k].data(), im.data(), omega, sums);
                            }
                            partial[2 * k] = sums[0];
                            partial[2 * k + 1] = sums[1];
                          }
                        },
                        tbb::static_partitioner{});
    });
    benchmark::DoNotOptimize(partial.data());
  }
  setCommonCounters(state, *f);
  const double updates = static_cast<double>(state.iterations()) * static_cast<double>(n);
  state.counters["workers"] = workers;
  state.counters["cores"] = sw.total > 0 ? sw.cpu / sw.total : 0.0;  // cores obtained: CPU / wall
  state.counters["ns_per_update"] = 1e9 * sw.total / updates;
  state.counters["ns_per_update_core"] = 1e9 * sw.total * workers / updates;
  state.counters["cpu_ns_per_update"] = 1e9 * sw.cpu / updates;
}

const bool registered = [] {
  using benchmark::RegisterBenchmark;
  for (int w : {1, 2})
    RegisterBenchmark(fmt::format("BM_Detect/{}", w).c_str(), BM_Detect, w)->UseManualTime()->MeasureProcessCPUTime()->Unit(benchmark::kMillisecond);
  RegisterBenchmark("BM_Colour", BM_Colour)->UseManualTime()->MeasureProcessCPUTime()->Unit(benchmark::kMillisecond);
  const SweepKernel best = bestSweepKernel();
  for (SolverKind k : {SolverKind::Sequential, SolverKind::Coloured, SolverKind::Banded, SolverKind::Strip})
    for (int w : {1, 2}) {
      if (k == SolverKind::Sequential && w > 1) continue;  // one thread by construction
      RegisterBenchmark(fmt::format("BM_ContactSweep/{}/{}", solverName(k), w).c_str(), BM_ContactSweep, k, w, best)
          ->UseManualTime()->MeasureProcessCPUTime()->Unit(benchmark::kMillisecond);
    }
  // The coloured sweep with the one-row-at-a-time kernel, beside the vector one (same results).
  if (best != SweepKernel::Scalar)
    for (int w : {1, 2})
      RegisterBenchmark(fmt::format("BM_ContactSweep/coloured-scalar/{}", w).c_str(), BM_ContactSweep,
                        SolverKind::Coloured, w, SweepKernel::Scalar)
          ->UseManualTime()->MeasureProcessCPUTime()->Unit(benchmark::kMillisecond);
  for (bool banded : {false, true})
    for (int w : {1, 2})
      RegisterBenchmark(fmt::format("BM_SweepFloor/{}{}", banded ? "banded/" : "", w).c_str(), BM_SweepFloor, w, best,
                        banded)
          ->UseManualTime()->MeasureProcessCPUTime()->Unit(benchmark::kMillisecond);
  for (SolverKind k : {SolverKind::Sequential, SolverKind::Coloured, SolverKind::Banded, SolverKind::Strip,
                       SolverKind::Jacobi, SolverKind::Apgd})
    for (bool warm : {false, true})
      RegisterBenchmark(fmt::format("BM_ContactSolve/{}/{}", solverName(k), warm ? "warm" : "cold").c_str(),
                        BM_ContactSolve, k, warm)
          ->UseManualTime()->MeasureProcessCPUTime()->Unit(benchmark::kMillisecond);
  return true;
}();

}  // namespace
