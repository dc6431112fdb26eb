// Stability suite: named hard scenes (scenes/hard-*.toml), each a test with a
// quantitative pass condition that could fail, each printing its measured figures in a line
// "hard case NAME: ...". docs/HARD_CASES.md is the table of these cases and of the bad inputs tried.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "engine/gas/gas_phase.hpp"
#include "io/checkpoint.hpp"
#include "io/packing_file.hpp"
#include "tools/driver/initial_grains.hpp"
#include "io/run_dir.hpp"
#include "tools/driver/run_driver.hpp"
#include "io/scene_file.hpp"
#include "engine/packing.hpp"
#include "engine/setup.hpp"
#include "engine/world.hpp"
#include "solvers/pressure/pressure_solver.hpp"
#include "tests/test_support.hpp"

namespace gg {
namespace {

namespace fs = std::filesystem;

// ---- helpers ------------------------------------------------------------------------------------

using gg::testing_support::TempDir;
using gg::testing_support::slurp;

bool finiteState(const World &w) {
  for (std::size_t i = 0; i < w.grains.size(); ++i)
    if (!std::isfinite(w.grains.x[i].x) || !std::isfinite(w.grains.x[i].y) || !std::isfinite(w.grains.v[i].x) ||
        !std::isfinite(w.grains.v[i].y))
      return false;
  if (w.gas)
    for (double p : w.gas->pressure())
      if (!std::isfinite(p)) return false;
  return true;
}

double maxAbsPressure(const World &w) {
  double m = 0;
  if (w.gas)
    for (double p : w.gas->pressure()) m = std::max(m, std::abs(p));
  return m;
}

// Largest overlap over the contact rows at the current positions, each divided by the diameter of
// the smaller grain of its pair (a grain alone for a wall): the measure of a polydisperse packing.
double maxRelativeOverlap(const World &w) {
  const Grains &g = w.grains;
  const CellBox &b = w.scene.cell;
  double worst = 0;
  for (const ContactRow &r : w.contacts.rows) {
    const Vec2 xi = g.x[r.i];
    const double ri = g.radius[r.i];
    double gap, d = 2 * ri;
    switch (r.j) {
      case kWallLeft: gap = xi.x - ri; break;
      case kWallRight: gap = b.width - xi.x - ri; break;
      case kWallBottom: gap = xi.y - ri; break;
      case kWallTop: gap = b.height - xi.y - ri; break;
      default:
        gap = norm(g.x[r.j] - xi) - ri - g.radius[r.j];
        d = 2 * std::min(ri, g.radius[r.j]);
    }
    worst = std::max(worst, -gap / d);
  }
  return worst;
}

// What a run of steps must report: every sweep-cap hit is flagged (converged = false with the cap's
// sweep count and a finite residual above tolerance), every converged solve is below tolerance.
struct SolveLog {
  int64_t steps = 0, cap_hits = 0, pressure_failures = 0, inconsistent = 0;
  int64_t first_cap_step = -1;
  int max_sweeps_seen = 0;
  double max_overlap = 0;  // absolute (m), from observe()
  void record(const World &w) {
    const StepProfile &p = w.profile;
    ++steps;
    max_sweeps_seen = std::max(max_sweeps_seen, p.sweeps);
    const bool cap = p.sweeps >= w.scene.contacts.max_sweeps;
    if (!p.contacts_converged) {
      ++cap_hits;
      if (first_cap_step < 0) first_cap_step = w.step;
      if (!cap || !std::isfinite(p.residual) || !(p.residual >= w.scene.contacts.tolerance)) ++inconsistent;
    } else if (!std::isfinite(p.residual) || p.residual >= w.scene.contacts.tolerance) {
      ++inconsistent;  // a converged solve above tolerance would be a silent failure
    }
    if (!p.pressure_ok) ++pressure_failures;
    max_overlap = std::max(max_overlap, observe(w).max_overlap);
  }
};

double meanHeight(const Grains &g) {
  double s = 0;
  for (const Vec2 &x : g.x) s += x.y;
  return g.size() ? s / static_cast<double>(g.size()) : 0.0;
}

// The settled packing of hard-pack-small, made once per test process (a few seconds).
const Packing &smallPacking() {
  static const Packing p = [] {
    const Scene s = loadScene("hard-pack-small");
    MadePacking m = makePacking(s, 0);
    EXPECT_TRUE(m.report.at_rest) << "hard-pack-small not at rest after " << m.report.t << " s";
    return std::move(m.packing);
  }();
  return p;
}

// hard-flip-small's world: the packing placed as the scene says (flipped), optionally changed first.
World flipWorld(Scene s) {
  Grains g = smallPacking().grains;
  placePacking(g, s);
  return makeWorld(s, std::move(g));
}

// ---- the tall pile ------------------------------------------------------------------------------

TEST(HardCases, TallPileHoldsWithoutCreep) {
  const Scene s = loadScene("hard-tall-pile");
  World w = makeWorld(s, generateGrains(s));
  const double d = w.d_mean;
  // Let the 1e-6 d gaps between layers close (4e-4 d over the column), then hold.
  const auto t0 = std::chrono::steady_clock::now();
  SolveLog settle;
  for (int n = 0; n < 300; ++n) {
    step(w);
    settle.record(w);
  }
  double frac = 0, top0 = 0, ylo = 1, yhi = 0;
  packingStats(w.grains, s.cell.width, frac, top0);
  for (const Vec2 &x : w.grains.x) { ylo = std::min(ylo, x.y); yhi = std::max(yhi, x.y); }
  const long layers = std::lround(1 + (yhi - ylo) / (d * std::sqrt(3.0) / 2));
  // CI holds 0.01 s (1000 steps); GASGRAIN_HARD_FULL=1 holds the 0.1 s.
  const double hold = std::getenv("GASGRAIN_HARD_FULL") ? 0.1 : 0.01;
  const int64_t n_steps = std::llround(hold / s.time.h);
  const double y0 = meanHeight(w.grains);
  double creep_top = 0, creep_mean = 0, rms_max = 0;
  SolveLog log;
  bool finite = true;
  for (int64_t n = 1; n <= n_steps; ++n) {
    step(w);
    log.record(w);
    if (n % 50 == 0 || n == n_steps) {
      double top = 0, v2 = 0;
      packingStats(w.grains, s.cell.width, frac, top);
      for (const Vec2 &v : w.grains.v) v2 += dot(v, v);
      rms_max = std::max(rms_max, std::sqrt(v2 / static_cast<double>(w.grains.size())));
      creep_top = std::max(creep_top, std::abs(top - top0));
      creep_mean = std::max(creep_mean, std::abs(meanHeight(w.grains) - y0));
      finite = finite && finiteState(w);
    }
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("hard case tall-pile: %zu grains, %ld layers (%.2f mm), %s solver, tol %.0e, cap %d; after 300 steps "
              "of settling, held %.3f s (%lld steps): creep top %.2e d, mean height %.2e d, max overlap %.2e d, "
              "rms speed <= %.2e m/s, sweeps max %d, sweep-cap hits %lld of %lld steps (reported), %.1f s wall\n",
              w.grains.size(), layers, top0 * 1e3, s.contacts.solver == ContactSolverKind::Strip ? "strip" : "other",
              s.contacts.tolerance, s.contacts.max_sweeps, hold, static_cast<long long>(n_steps), creep_top / d,
              creep_mean / d, log.max_overlap / d, rms_max, log.max_sweeps_seen, static_cast<long long>(log.cap_hits),
              static_cast<long long>(log.steps), wall);
  EXPECT_GE(layers, 400) << "the paper's column: at least 400 layers";
  EXPECT_TRUE(finite);
  EXPECT_EQ(log.inconsistent + settle.inconsistent, 0) << "a sweep-cap hit not reported, or a NaN residual";
  EXPECT_LT(creep_top, 1e-3 * d);
  EXPECT_LT(creep_mean, 1e-3 * d);
  EXPECT_LT(log.max_overlap, 1e-3 * d);
}

// ---- e = 1 --------------------------------------------------------------------------------------

TEST(HardCases, ElasticDenseBoxNeverGainsEnergy) {
  // Both activation rules of docs/MODEL.md §6: predictive (the default) and g + gamma h u <= 0.
  for (bool predictive : {true, false}) {
    Scene s = loadScene("hard-elastic");
    s.contacts.predictive = predictive;
    Grains g = generateGrains(s);
    std::mt19937_64 rng(7);
    std::normal_distribution<double> vel(0.0, 0.1 / std::numbers::sqrt2);  // 0.1 m/s rms speed
    for (Vec2 &v : g.v) v = {vel(rng), vel(rng)};
    World w = makeWorld(s, std::move(g));
    const int n_steps = 2000;
    const double ke0 = observe(w).kinetic_energy;
    double ke = ke0, max_growth = 0, max_loss = 0;
    int64_t impulses = 0;
    SolveLog log;
    for (int n = 0; n < n_steps; ++n) {
      step(w);
      log.record(w);
      for (const ContactRow &r : w.contacts.rows) impulses += r.p > 0;
      const double k = observe(w).kinetic_energy;
      max_growth = std::max(max_growth, (k - ke) / ke);
      max_loss = std::max(max_loss, (ke - k) / ke);
      ke = k;
    }
    std::printf("hard case elastic: %s activation, %zu grains, %d steps, %lld contact impulses (%.0f per grain): "
                "kinetic energy overall %+.3e, largest step-to-step growth %.2e, largest loss %.2e (relative); "
                "max overlap %.2e d, sweep-cap hits %lld\n",
                predictive ? "predictive" : "gamma", w.grains.size(), n_steps, static_cast<long long>(impulses),
                static_cast<double>(impulses) / static_cast<double>(w.grains.size()), (ke - ke0) / ke0, max_growth,
                max_loss, log.max_overlap / w.d_mean, static_cast<long long>(log.cap_hits));
    EXPECT_TRUE(finiteState(w));
    EXPECT_EQ(log.inconsistent, 0);
    EXPECT_GT(impulses, 20 * static_cast<int64_t>(w.grains.size())) << "too few collisions to test anything";
    // Round-off of the float rows (1e-7 relative) and the 1e-10 stopping test: 1e-6 per step.
    EXPECT_LT(max_growth, 1e-6);
    EXPECT_LT(ke, ke0 * (1 + 1e-6));
  }
}

// A head-on pair with e = 1 that starts apart, at a gap that closes within a step: Newton's law asks
// for the approach speed back. The measured ratio, over gaps at several fractions of one step's travel.
// FAILS with the engine as it is: measured 1.0000 (touching), 0, 0, 0.5, 0.7, 0.9, 0, 0.5 for gaps of
// 0, 0.1, 0.3, 0.5, 0.7, 0.9, 1.3, 2.5 steps of travel. An open row (g > 0) is solved as u+ >= -g/h,
// which stops the grain exactly at contact; the next step applies e to u- = -g/h instead of the
// approach speed, or nothing when round-off leaves g > 0. The proposed two-line fix in
// RowMaker::activate (docs/HARD_CASES.md, "Findings") makes every ratio 1.0000. Disabled until the
// lead decides on it (it changes every run with e > 0); run with --gtest_also_run_disabled_tests.
TEST(HardCases, ElasticPairFromAGapKeepsItsSpeed) {
  Scene s;
  s.cell = {2e-3, 2e-3};
  s.grains.source = GrainSource::List;
  s.gravity.enabled = false;
  s.contacts.restitution = 1.0;
  s.contacts.tolerance = 1e-10;
  s.time.h = 1e-5;
  const double d = 140e-6, v = 0.2;  // each moves 2e-6 m = 1.4 % d per step
  double worst = 1.0, best = 0.0;
  std::string ratios;
  for (double frac : {0.0, 0.1, 0.3, 0.5, 0.7, 0.9, 1.3, 2.5}) {
    const double gap = frac * 2 * v * s.time.h;  // in units of one step's closing distance
    s.grains.list = {{1e-3 - d / 2 - gap / 2, 1e-3, d, v, 0}, {1e-3 + d / 2 + gap / 2, 1e-3, d, -v, 0}};
    World w = makeWorld(s, generateGrains(s));
    for (int n = 0; n < 20; ++n) step(w);
    const double ratio = (w.grains.v[1].x - w.grains.v[0].x) / (2 * v);  // separating / approaching
    worst = std::min(worst, ratio);
    best = std::max(best, ratio);
    ratios += fmt::format(" {:.2f}:{:.4f}", frac, ratio);
  }
  std::printf("hard case elastic-pair: e = 1, separation / approach speed by initial gap (in steps of travel):%s\n",
              ratios.c_str());
  EXPECT_LE(best, 1.0 + 1e-6) << "energy gained in a binary collision";
  EXPECT_GE(worst, 1.0 - 1e-6) << "a collision that starts apart loses energy with e = 1";
}

// ---- polydispersity, heavy grains, corners --------------------------------------------------------

TEST(HardCases, PolydisperseHeavyDepositStaysBounded) {
  const Scene s = loadScene("hard-polydisperse");
  World w = makeWorld(s, generateGrains(s));
  double dmin = 1, dmax = 0;
  for (double r : w.grains.radius) { dmin = std::min(dmin, 2 * r); dmax = std::max(dmax, 2 * r); }
  const int64_t n_steps = std::llround(s.time.end / s.time.h);
  SolveLog log;
  double max_rel = 0, pmax = 0, late_rel = 0;
  bool finite = true;
  for (int64_t n = 1; n <= n_steps; ++n) {
    step(w);
    log.record(w);
    const double rel = maxRelativeOverlap(w);
    max_rel = std::max(max_rel, rel);
    if (n > n_steps / 2) late_rel = std::max(late_rel, rel);
    pmax = std::max(pmax, maxAbsPressure(w));
    if (n % 100 == 0) finite = finite && finiteState(w);
  }
  const Observables o = observe(w);
  std::printf("hard case polydisperse: %zu grains, d %.0f-%.0f um (ratio %.1f), density %.0f kg/m^3, %lld steps: "
              "max overlap %.2e of the smaller d (last half %.2e), max|p| %.2f Pa, max speed at end %.2e m/s, "
              "sweeps max %d, sweep-cap hits %lld, pressure failures %lld\n",
              w.grains.size(), dmin * 1e6, dmax * 1e6, dmax / dmin, s.grains.density, static_cast<long long>(n_steps),
              max_rel, late_rel, pmax, o.max_speed, log.max_sweeps_seen, static_cast<long long>(log.cap_hits),
              static_cast<long long>(log.pressure_failures));
  EXPECT_GE(dmax / dmin, 9.0);
  EXPECT_TRUE(finite && finiteState(w));
  EXPECT_EQ(log.inconsistent, 0);
  EXPECT_EQ(log.pressure_failures, 0);
  EXPECT_LT(max_rel, 1e-2);   // while it compacts: impacts within 1 % of the smaller grain
  EXPECT_LT(late_rel, 1e-3);  // settled: docs/MODEL.md §10's static bound, of the smaller grain
}

// Big heavy grains on the floor with small grains wedged exactly into every pocket (both corners and
// under each contact of the floor row), loaded by a falling stack: hyperstatic supports.
TEST(HardCases, GrainsJammedInCornersStayBounded) {
  Scene s = loadScene("hard-polydisperse");
  s.gas.enabled = false;
  s.cell = {2.0e-3, 3.0e-3};
  s.grains.source = GrainSource::List;
  const double rb = 200e-6;
  const double rc = rb * (std::numbers::sqrt2 - 1) / (std::numbers::sqrt2 + 1) * (1 - 1e-6);  // corner pocket
  const double rf = rb / 4 * (1 - 1e-6);  // pocket under two touching floor discs
  s.grains.list.clear();
  for (int k = 0; k < 5; ++k) s.grains.list.push_back({rb + 2 * rb * k, rb, 2 * rb});
  s.grains.list.push_back({rc, rc, 2 * rc});
  s.grains.list.push_back({s.cell.width - rc, rc, 2 * rc});
  for (int k = 1; k < 5; ++k) s.grains.list.push_back({2 * rb * k, rf, 2 * rf});
  for (int row = 0; row < 4; ++row)
    for (int k = 0; k < 4; ++k)
      s.grains.list.push_back({0.22e-3 + 0.5e-3 * k + (row % 2) * 0.06e-3, 0.75e-3 + 0.5e-3 * row, 2 * rb});
  World w = makeWorld(s, generateGrains(s));
  const int n_steps = 3000;
  SolveLog log;
  double max_rel = 0, late_rel = 0;
  for (int n = 1; n <= n_steps; ++n) {
    step(w);
    log.record(w);
    const double rel = maxRelativeOverlap(w);
    max_rel = std::max(max_rel, rel);
    if (n > n_steps / 2) late_rel = std::max(late_rel, rel);
  }
  // The pocket grains stay in their pockets (none squeezed out through a wall or a neighbour).
  double escaped = 0;
  for (std::size_t i = 0; i < w.grains.size(); ++i) {
    if (w.grains.radius[i] > 0.5 * rb) continue;
    escaped = std::max(escaped, w.grains.x[i].y - w.grains.radius[i]);
  }
  std::printf("hard case corners: %zu grains (pockets d = %.1f and %.1f um under 400 um discs, density %.0f kg/m^3), "
              "%d steps: max overlap %.2e of the smaller d (last half %.2e), pocket grains off the floor by at most "
              "%.2e m, sweeps max %d, sweep-cap hits %lld\n",
              w.grains.size(), 2e6 * rc, 2e6 * rf, s.grains.density, n_steps, max_rel, late_rel, escaped,
              log.max_sweeps_seen, static_cast<long long>(log.cap_hits));
  EXPECT_TRUE(finiteState(w));
  EXPECT_EQ(log.inconsistent, 0);
  EXPECT_LT(max_rel, 1e-2);
  EXPECT_LT(late_rel, 1e-3);
  EXPECT_LT(escaped, 1e-3 * 2 * rc);
}

// ---- the air gap ----------------------------------------------------------------------------------

// hard-flip-small's packing, unflipped, with every grain above 1.2 mm lifted by 2 mm: a band on the
// floor, ~5 empty grid rows at the permeability cutoff, a band above that falls into the gap.
TEST(HardCases, AirGapWithEmptyRowsStaysBounded) {
  Scene s = loadScene("hard-flip-small");
  s.grains.transform = PackingTransform::None;
  Grains g = smallPacking().grains;
  placePacking(g, s);
  const double cut = 1.2e-3, lift = 2.0e-3;
  double gap_lo = 0, gap_hi = 1;
  for (std::size_t i = 0; i < g.size(); ++i)
    if (g.x[i].y > cut) g.x[i].y += lift;
  for (std::size_t i = 0; i < g.size(); ++i) {
    if (g.x[i].y > cut + lift) gap_hi = std::min(gap_hi, g.x[i].y - g.radius[i]);
    else gap_lo = std::max(gap_lo, g.x[i].y + g.radius[i]);
  }
  World w = makeWorld(s, std::move(g));
  ASSERT_NE(w.gas, nullptr);
  const GasGrid &grid = w.gas->grid();
  int empty_rows = 0;
  for (int j = 0; j < grid.ny; ++j) {
    bool empty = true;
    for (int i = 0; i < grid.nx; ++i) empty = empty && w.gas->rho2()[j * grid.nx + i] == 0.0;
    empty_rows += empty;
  }
  const double m0 = observe(w).gas_mass, p0 = s.gas.p0;
  const int n_steps = 400;
  SolveLog log;
  double pmax = 0, drop = 0;
  std::vector<double> y_start(w.grains.size());
  for (std::size_t i = 0; i < w.grains.size(); ++i) y_start[w.grains.id[i]] = w.grains.x[i].y;
  int cutoff_nodes = 0;
  for (int n = 1; n <= n_steps; ++n) {
    step(w);
    log.record(w);
    pmax = std::max(pmax, maxAbsPressure(w));
    if (n == 1) {
      const double rho_min = (2.0 / 3.0) * s.gas.rho2_min;
      for (double r : w.gas->rhoEff()) cutoff_nodes += r == rho_min;
    }
  }
  for (std::size_t i = 0; i < w.grains.size(); ++i) drop = std::max(drop, y_start[w.grains.id[i]] - w.grains.x[i].y);
  const Observables o = observe(w);
  // Mean p over the grid rows that were empty at the start: the gap is compressed from above.
  double p_gap = 0;
  int gap_nodes = 0;
  for (int j = 0; j < grid.ny; ++j) {
    const double yc = (j + 0.5) * grid.l;
    if (yc < gap_lo + grid.l || yc > gap_hi - grid.l) continue;
    for (int i = 0; i < grid.nx; ++i, ++gap_nodes) p_gap += w.gas->pressure()[j * grid.nx + i];
  }
  p_gap /= std::max(1, gap_nodes);
  // Isothermal compression with no leak bounds the gap pressure: p <= P0 dV / (V - dV) with dV at most
  // the largest fall times the width over the gap height; leaks through the bands only lower it.
  const double bound = p0 * drop / (gap_hi - gap_lo - drop);
  std::printf("hard case air-gap: %zu grains, gap %.2f mm, %d empty grid rows, %d nodes at the cutoff, %d steps: "
              "max|p| %.2f Pa (no-leak bound %.2f Pa), mean p in the gap %.2f Pa, largest fall %.2e m, gas mass drift %.2e, "
              "pressure failures %lld\n",
              w.grains.size(), (gap_hi - gap_lo) * 1e3, empty_rows, cutoff_nodes, n_steps, pmax, bound, p_gap, drop,
              (o.gas_mass - m0) / m0, static_cast<long long>(log.pressure_failures));
  EXPECT_GE(empty_rows, 4);
  EXPECT_GE(cutoff_nodes, 4 * grid.nx);
  EXPECT_TRUE(finiteState(w));
  EXPECT_EQ(log.pressure_failures, 0);
  EXPECT_EQ(log.inconsistent, 0);
  EXPECT_LT(pmax, bound);
  EXPECT_GT(p_gap, 0.0) << "the gap under the falling band must be compressed";
  EXPECT_LT(std::abs(o.gas_mass - m0) / m0, 1e-6);
  EXPECT_LT(log.max_overlap, 1e-2 * w.d_mean);
}

// Grains crossing the empty cell at 5 m/s (and 50 m/s: 3.6 d per step) onto a resting grain, a wall
// and a slot narrower than themselves in a floor row that cannot open wider: none may pass through.
TEST(HardCases, FastGrainsDoNotTunnel) {
  for (double scale : {1.0, 10.0}) {
    Scene s = loadScene("hard-fast-grain");
    for (GrainInit &gi : s.grains.list) { gi.vx *= scale; gi.vy *= scale; }
    World w = makeWorld(s, generateGrains(s));
    const double d = 140e-6, r = d / 2;
    // Ids: 0 falls onto floor grain 8; 1 flies at the right wall; 2 falls onto the slot between
    // floor grains 17 and 18; 3..22 are the floor row.
    std::vector<Vec2> x(w.grains.size());
    auto update = [&] {
      for (std::size_t i = 0; i < w.grains.size(); ++i) x[w.grains.id[i]] = w.grains.x[i];
    };
    double worst_pair = 1, worst_wall = 1;
    bool sides = true;
    // A falling grain is still above every floor grain it overlaps horizontally.
    auto above = [&](uint32_t f) {
      for (uint32_t k = 3; k < 23; ++k)
        if (std::abs(x[f].x - x[k].x) < r + 67e-6 && !(x[f].y > x[k].y)) return false;
      return true;
    };
    SolveLog log;
    const int n_steps = static_cast<int>(std::llround(s.time.end / s.time.h));
    for (int n = 0; n < n_steps; ++n) {
      step(w);
      log.record(w);
      update();
      worst_pair = std::min({worst_pair, (norm(x[0] - x[8]) - 0.5 * (d + 134e-6)) / d,
                             (norm(x[2] - x[17]) - 0.5 * (d + 134e-6)) / d, (norm(x[2] - x[18]) - 0.5 * (d + 134e-6)) / d});
      worst_wall = std::min(worst_wall, (s.cell.width - x[1].x - r) / d);
      sides = sides && above(0) && above(2) && x[1].x < s.cell.width;
    }
    std::printf("hard case fast-grain: %.0f m/s (%.2f d per step), %d steps: closest approach to a grain %+.2e d, "
                "to the wall %+.2e d (negative = overlap), all on their side: %s, max overlap %.2e d, "
                "pressure failures %lld\n",
                5.0 * scale, 5.0 * scale * s.time.h / d, n_steps, worst_pair, worst_wall, sides ? "yes" : "NO",
                log.max_overlap / d, static_cast<long long>(log.pressure_failures));
    EXPECT_TRUE(sides) << scale * 5 << " m/s: a grain passed through";
    EXPECT_GT(worst_pair, -1e-2) << scale * 5 << " m/s";
    EXPECT_GT(worst_wall, -1e-2) << scale * 5 << " m/s";
    EXPECT_LT(log.max_overlap, 1e-2 * d) << scale * 5 << " m/s";
    EXPECT_TRUE(finiteState(w));
    EXPECT_EQ(log.pressure_failures, 0);
  }
}

// ---- large time steps -----------------------------------------------------------------------------

TEST(HardCases, LargeTimeStepsStayFiniteAndDegradeMeasurably) {
  struct Result {
    double h, t, mean_vy, p_bottom, max_overlap, pmax;
    int64_t cap_hits, pressure_failures;
    bool finite, inside;
  };
  std::vector<Result> res;
  for (double h : {1e-5, 1e-4, 1e-3}) {
    Scene s = loadScene("hard-flip-small");
    s.time.h = h;
    World w = flipWorld(s);
    const int64_t n_steps = std::llround(s.time.end / h);
    SolveLog log;
    double pmax = 0;
    for (int64_t n = 0; n < n_steps; ++n) {
      step(w);
      log.record(w);
      pmax = std::max(pmax, maxAbsPressure(w));
    }
    bool inside = true;
    for (std::size_t i = 0; i < w.grains.size(); ++i) {
      const Vec2 x = w.grains.x[i];
      const double slack = 0.1 * w.grains.radius[i];
      inside = inside && x.x > -slack && x.x < s.cell.width + slack && x.y > -slack && x.y < s.cell.height + slack;
    }
    const Observables o = observe(w);
    res.push_back({h, o.t, o.mean_vy, o.p_bottom, log.max_overlap / w.d_mean, pmax, log.cap_hits, log.pressure_failures,
                   finiteState(w), inside});
  }
  const Result &ref = res[0];
  for (const Result &r : res) {
    std::printf("hard case large-step: h = %.0e s to t = %.3g s: mean vy %.4e m/s (%+.1f %% vs h = 1e-5), "
                "p_bottom %.2f Pa (%+.1f %%), max|p| %.2f Pa, max overlap %.2e d, sweep-cap hits %lld, "
                "pressure failures %lld, finite %s\n",
                r.h, r.t, r.mean_vy, 100 * (r.mean_vy / ref.mean_vy - 1), r.p_bottom, 100 * (r.p_bottom / ref.p_bottom - 1),
                r.pmax, r.max_overlap, static_cast<long long>(r.cap_hits), static_cast<long long>(r.pressure_failures),
                r.finite ? "yes" : "NO");
    EXPECT_TRUE(r.finite) << r.h;
    EXPECT_TRUE(r.inside) << r.h;
    EXPECT_EQ(r.pressure_failures, 0) << r.h;
    EXPECT_LT(r.max_overlap, 0.1) << r.h;
  }
  // First order in h: 10x the step stays within 10 % of the reference, 100x within 100 %.
  EXPECT_LT(std::abs(res[1].mean_vy / ref.mean_vy - 1), 0.1);
  EXPECT_LT(std::abs(res[2].mean_vy / ref.mean_vy - 1), 1.0);
}

// ---- the pressure solve at a 1e4 permeability contrast ---------------------------------------------

// A layer of overlapping grains (solid fraction clamped at gas.rho_max = 0.89) across an otherwise
// empty cell: kappa jumps by > 1e4 from the layer to the cutoff. Frozen grains: backward Euler with
// an M-matrix keeps max|p| from growing, gas mass is conserved and the four solvers agree.
TEST(HardCases, PermeabilityContrast1e4) {
  const CellBox box{0.0042, 0.0056};
  Grains g;
  const double r = 70e-6, a = 0.6 * 2 * r;
  for (double y = 2.0e-3; y <= 2.8e-3; y += a)
    for (double x = r; x <= box.width - r; x += a) g.add({x, y}, r);
  std::vector<std::vector<double>> finals;
  const PressureSolverKind kinds[] = {PressureSolverKind::Cholmod, PressureSolverKind::Umfpack, PressureSolverKind::Cg,
                                      PressureSolverKind::CgLagged};
  double contrast = 0;
  for (PressureSolverKind kind : kinds) {
    GasSettings s;
    s.enabled = true;
    s.nodes_across = 12;
    s.rho_max = 0.89;
    s.solver = kind;
    s.max_iterations = 5000;
    GasPhase gas(s, box, g);
    const auto [kmin, kmax] = std::minmax_element(gas.kappa().begin(), gas.kappa().end());
    contrast = *kmax / *kmin;
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (double &p : gas.pressureMutable()) p = 500.0 * u(rng);
    double pmax0 = 0, pmax = 0;
    for (double p : gas.pressure()) pmax0 = std::max(pmax0, std::abs(p));
    const double m0 = gas.gasMass();
    bool grew = false, ok = true;
    int iters = 0;
    double prev = pmax0;
    for (int n = 0; n < 20; ++n) {
      const PressureSolveStatus st = gas.solvePressure(1e-5);
      ok = ok && st.ok;
      iters = std::max(iters, st.iterations);
      pmax = 0;
      for (double p : gas.pressure()) pmax = std::isfinite(p) ? std::max(pmax, std::abs(p)) : INFINITY;
      grew = grew || pmax > prev * (1 + 1e-9);
      prev = pmax;
    }
    std::printf("hard case contrast: %-9s kappa max/min %.2e, 20 steps of 1e-5 s: max|p| %.2f Pa (initial %.2f), "
                "gas mass drift %.2e, iterations max %d, ok %s\n",
                pressureSolverName(kind), contrast, pmax, pmax0, (gas.gasMass() - m0) / m0, iters, ok ? "yes" : "NO");
    EXPECT_TRUE(ok) << pressureSolverName(kind);
    EXPECT_FALSE(grew) << pressureSolverName(kind) << ": max|p| grew";
    EXPECT_LT(std::abs(gas.gasMass() - m0) / m0, 1e-12) << pressureSolverName(kind);
    finals.emplace_back(gas.pressure().begin(), gas.pressure().end());
  }
  EXPECT_GE(contrast, 1e4);
  double diff = 0, scale = 0;
  for (std::size_t k = 0; k < finals[0].size(); ++k) {
    scale = std::max(scale, std::abs(finals[0][k]));
    for (std::size_t m = 1; m < finals.size(); ++m) diff = std::max(diff, std::abs(finals[m][k] - finals[0][k]));
  }
  std::printf("hard case contrast: solvers agree to %.2e relative\n", diff / scale);
  EXPECT_LT(diff, 1e-6 * scale);
}

// ---- the first steps after the flip ----------------------------------------------------------------

TEST(HardCases, PressureShockAfterTheFlipIsBounded) {
  const Scene s = loadScene("hard-flip-small");
  World w = flipWorld(s);
  double gap = 1;
  for (std::size_t i = 0; i < w.grains.size(); ++i) gap = std::min(gap, w.grains.x[i].y - w.grains.radius[i]);
  std::vector<double> y_start(w.grains.size());
  for (std::size_t i = 0; i < w.grains.size(); ++i) y_start[w.grains.id[i]] = w.grains.x[i].y;
  SolveLog log;
  std::vector<double> pb;
  double pmax = 0;
  for (int n = 0; n < 100; ++n) {
    step(w);
    log.record(w);
    pb.push_back(w.gas->pBottom());
    pmax = std::max(pmax, maxAbsPressure(w));
  }
  int decreases = 0;
  for (std::size_t k = 1; k < pb.size(); ++k) decreases += pb[k] < pb[k - 1];
  double drop = 0;  // the largest fall of a grain: an upper bound on the piston's stroke
  for (std::size_t i = 0; i < w.grains.size(); ++i) drop = std::max(drop, y_start[w.grains.id[i]] - w.grains.x[i].y);
  const double bound = s.gas.p0 * drop / (gap - drop);  // no-leak isothermal compression of the gap
  std::printf("hard case flip-shock: %zu grains over a %.2f mm gap, p_bottom after steps 1, 2, 5, 10, 100: "
              "%.3g, %.3g, %.3g, %.3g, %.3g Pa; max|p| %.2f Pa (no-leak bound %.2f Pa); p_bottom decreases %d "
              "times; pressure failures %lld\n",
              w.grains.size(), gap * 1e3, pb[0], pb[1], pb[4], pb[9], pb[99], pmax, bound, decreases,
              static_cast<long long>(log.pressure_failures));
  EXPECT_TRUE(finiteState(w));
  EXPECT_EQ(log.pressure_failures, 0);
  EXPECT_EQ(pb[0], 0.0) << "grains at rest at t = 0 compress nothing in the first step";
  EXPECT_EQ(decreases, 0) << "the gap pressure rings instead of building up";
  EXPECT_LT(pmax, bound);
}

// ---- solves that do not converge --------------------------------------------------------------------

struct DriverRun {
  RunSummary sum;
  std::string log;
};

// A RunDriver of the flipped scene in a fresh run directory, logging into `log`, no progress lines.
struct QuietDriver {
  TempDir dir;
  fs::path run;
  std::ostringstream log;
  std::unique_ptr<RunDriver> d;
  QuietDriver(const Scene &s, const std::string &name) : dir(name), run(dir.path / "run") {
    prepareRunDirectory(run, false);
    RunOptions opts;
    opts.log = &log;
    opts.progress = false;
    d = std::make_unique<RunDriver>(flipWorld(s), run, opts);
  }
};

DriverRun runDriver(const Scene &s, const std::string &name) {
  QuietDriver q(s, name);
  const RunSummary sum = q.d->run();
  return {sum, q.log.str()};
}

Scene starvedScene() {
  Scene s = loadScene("hard-flip-small");
  s.time.end = 2e-4;  // 20 steps
  s.output.series_interval = 1e-5;
  s.output.checkpoint_interval = 0;
  return s;
}

TEST(HardCases, NonConvergedContactSolveIsReportedAndObeysStopOnCap) {
  Scene s = starvedScene();
  s.contacts.max_sweeps = 1;
  s.contacts.tolerance = 1e-12;
  const DriverRun go = runDriver(s, "cap_go");
  s.contacts.stop_on_cap = true;
  const DriverRun stop = runDriver(s, "cap_stop");
  std::printf("hard case cap: max_sweeps = 1: continue -> %s, %lld of %lld steps at the cap (first at step %lld, "
              "t = %.3g s); stop_on_cap -> %s at step %lld: \"%s\"\n",
              runEndName(go.sum.end), static_cast<long long>(go.sum.sweep_cap.count),
              static_cast<long long>(go.sum.steps), static_cast<long long>(go.sum.sweep_cap.first_step),
              go.sum.sweep_cap.first_t, runEndName(stop.sum.end), static_cast<long long>(stop.sum.final_step),
              stop.sum.stop_reason.c_str());
  EXPECT_EQ(go.sum.end, RunEnd::Completed);
  EXPECT_EQ(go.sum.steps, 20);
  EXPECT_EQ(go.sum.sweep_cap.count, 20);
  EXPECT_EQ(go.sum.sweep_cap.first_step, 1);
  EXPECT_NE(go.log.find("warning: contact solve hit the sweep cap at step 1, t = 1e-05 s"), std::string::npos) << go.log;
  EXPECT_NE(go.log.find("contact solves at the sweep cap (1 sweeps): 20 (first at step 1"), std::string::npos) << go.log;
  EXPECT_EQ(stop.sum.end, RunEnd::StoppedOnCap);
  EXPECT_EQ(stop.sum.final_step, 1);
  EXPECT_NE(stop.sum.stop_reason.find("at step 1, t = 1e-05 s"), std::string::npos) << stop.sum.stop_reason;
}

TEST(HardCases, NonConvergedPressureSolveIsReportedAndObeysStopOnFailure) {
  Scene s = starvedScene();
  s.gas.solver = PressureSolverKind::Cg;
  s.gas.max_iterations = 1;
  const DriverRun go = runDriver(s, "cg_go");
  s.gas.stop_on_failure = true;
  const DriverRun stop = runDriver(s, "cg_stop");
  std::printf("hard case cg: max_iterations = 1: continue -> %s, %lld of %lld solves failed (first at step %lld, "
              "t = %.3g s); stop_on_failure -> %s at step %lld: \"%s\"\n",
              runEndName(go.sum.end), static_cast<long long>(go.sum.pressure_failure.count),
              static_cast<long long>(go.sum.steps), static_cast<long long>(go.sum.pressure_failure.first_step),
              go.sum.pressure_failure.first_t, runEndName(stop.sum.end), static_cast<long long>(stop.sum.final_step),
              stop.sum.stop_reason.c_str());
  // At step 1 the grains are at rest and p = 0: b = 0 is solved exactly; the first failure comes when
  // the grains move.
  EXPECT_EQ(go.sum.end, RunEnd::Completed);
  EXPECT_EQ(go.sum.steps, 20);
  EXPECT_GT(go.sum.pressure_failure.count, 10);
  const int64_t first = go.sum.pressure_failure.first_step;
  EXPECT_NE(go.log.find(fmt::format("warning: pressure solve failed at step {}, t = {:.9g} s", first, first * 1e-5)),
            std::string::npos)
      << go.log;
  EXPECT_EQ(stop.sum.end, RunEnd::StoppedOnPressureFailure);
  EXPECT_EQ(stop.sum.final_step, first);
  EXPECT_NE(stop.sum.stop_reason.find(fmt::format("at step {}, t = {:.9g} s", first, first * 1e-5)), std::string::npos)
      << stop.sum.stop_reason;
}

// A time step far beyond docs/MODEL.md §6's 2-4 % of d per step fails no solver; the driver says so.
TEST(HardCases, TooLargeTimeStepIsWarnedAbout) {
  Scene s = starvedScene();
  const DriverRun usual = runDriver(s, "h_usual");
  s.time.h = 1e-3;  // grains start at rest: |v| h passes 10 % of d after a few steps of free fall
  s.time.end = 2e-2;
  s.output.series_interval = 1e-3;
  const DriverRun large = runDriver(s, "h_large");
  const std::size_t at = large.log.find("warning: time step too large for the grain speeds at step ");
  std::printf("hard case h = 1e-3 s: %s\n",
              at == std::string::npos ? "no warning" : large.log.substr(at, large.log.find('\n', at) - at).c_str());
  EXPECT_EQ(usual.log.find("time step too large"), std::string::npos) << usual.log;
  EXPECT_NE(at, std::string::npos) << large.log;
  EXPECT_EQ(large.sum.end, RunEnd::Completed);  // a warning, not a stop
}

// A state that goes NaN mid-run (here two grains' velocities overwritten after step 3, standing in for
// any stage that produced a NaN) stops the run after that step: the lowest such grain is named,
// nothing of the diverged step is written (no series row, no checkpoint), the earlier rows stay.
TEST(HardCases, NonFiniteStateStopsTheRunAndWritesNothingOfIt) {
  Scene s = starvedScene();
  s.output.checkpoint_interval = 0;  // finish() writes the only checkpoint: none must come
  QuietDriver q(s, "non_finite");
  RunDriver &d = *q.d;
  const fs::path &run = q.run;
  d.start();
  for (int k = 0; k < 3; ++k) ASSERT_TRUE(d.advance());
  ASSERT_TRUE(finiteState(d.world()));
  World &w = const_cast<World &>(d.world());  // the driver owns a non-const World: defined behaviour
  ASSERT_GT(w.grains.size(), 500u);
  w.grains.v[500].x = NAN;
  w.grains.v[100].y = INFINITY;
  const uint32_t id = w.grains.id[100];
  EXPECT_FALSE(d.advance());
  const RunSummary sum = d.finish();
  const std::string csv = slurp(run / "series.csv");
  std::printf("hard case non-finite: %s at step %lld: \"%s\"\n", runEndName(sum.end),
              static_cast<long long>(sum.final_step), sum.stop_reason.c_str());
  EXPECT_EQ(sum.end, RunEnd::StoppedOnNonFinite);
  EXPECT_EQ(sum.final_step, 4);
  EXPECT_NE(sum.stop_reason.find(fmt::format("after step 4, t = 4e-05 s: grain id {} (index 100)", id)), std::string::npos)
      << sum.stop_reason;
  EXPECT_EQ(sum.checkpoint_step, -1);
  EXPECT_FALSE(fs::exists(checkpointFile(run)));
  EXPECT_EQ(sum.series_rows, 4u) << "rows of steps 0-3 only";
  EXPECT_EQ(csv.find("nan"), std::string::npos) << csv;
  EXPECT_EQ(csv.find("inf"), std::string::npos) << csv;
  EXPECT_NE(q.log.str().find("stopped on a non-finite state"), std::string::npos) << q.log.str();
}

// The same through the CLI on a built-in scene: exit 3 on the stop rule, 0 with warnings without it.
TEST(HardCases, CliStopsCleanlyOnPressureFailure) {
  TempDir tmp("cli");
  auto gasgrain = [&](const std::string &args, std::string &err) {
    const fs::path e = tmp.path / "stderr.txt";
    const std::string cmd = "GASGRAIN_CACHE='" + (tmp.path / "cache").string() + "' '" GASGRAIN_CLI "' " + args +
                            " >/dev/null 2>'" + e.string() + "'";
    const int status = std::system(cmd.c_str());
    err = slurp(e);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  };
  const std::string starve = " --set gas.solver=cg --set gas.max_iterations=1 --set time.end=5e-4 --threads 2";
  std::string err_go, err_stop;
  const int rc_go = gasgrain("run hard-fast-grain --out '" + (tmp.path / "go").string() + "'" + starve, err_go);
  const int rc_stop = gasgrain("run hard-fast-grain --out '" + (tmp.path / "stop").string() + "'" + starve +
                                   " --set gas.stop_on_failure=true",
                               err_stop);
  const std::string csv = slurp(tmp.path / "stop" / "series.csv");
  std::printf("hard case cli: cg max_iterations = 1 on hard-fast-grain: exit %d without the stop rule, %d with "
              "gas.stop_on_failure; series.csv of the stopped run has %ld lines\n",
              rc_go, rc_stop, static_cast<long>(std::count(csv.begin(), csv.end(), '\n')));
  EXPECT_EQ(rc_go, 0) << err_go;
  EXPECT_NE(err_go.find("warning: pressure solve failed at step"), std::string::npos) << err_go;
  EXPECT_EQ(rc_stop, 3) << err_stop;
  EXPECT_NE(err_stop.find("warning: pressure solve failed at step"), std::string::npos) << err_stop;
  EXPECT_NE(err_stop.find("stop_on_failure"), std::string::npos) << err_stop;
  EXPECT_GE(std::count(csv.begin(), csv.end(), '\n'), 2) << "the stopping step's outputs were written";
}

// ---- NaN and other bad grains given to the engine directly --------------------------------------------
// (scene files: SceneFile.NaNIsRefusedNamingTheField and the others cited in docs/HARD_CASES.md)

TEST(HardCases, NonFiniteGrainsAreRefusedNamingTheGrain) {
  const Scene s = loadScene("hard-fast-grain");
  auto refused = [&](auto change) {
    Grains g = generateGrains(s);
    change(g);
    try {
      makeWorld(s, std::move(g));
    } catch (const SceneError &e) {
      std::printf("hard case bad-grain: %s\n", e.what());
      return e.field;
    }
    return std::string("(accepted)");
  };
  EXPECT_EQ(refused([](Grains &g) { g.x[2].x = NAN; }), "grains.list[2].x");
  EXPECT_EQ(refused([](Grains &g) { g.x[4].y = INFINITY; }), "grains.list[4].y");
  EXPECT_EQ(refused([](Grains &g) { g.v[1].y = NAN; }), "grains.list[1].v");
  EXPECT_EQ(refused([](Grains &g) { g.radius[0] = NAN; }), "grains.list[0].d");
  // A NaN given through --set is refused by the scene loader, naming the field.
  try {
    loadScene("hard-fast-grain", {"contacts.restitution=nan"});
    ADD_FAILURE() << "NaN restitution accepted";
  } catch (const SceneError &e) {
    std::printf("hard case bad-grain: %s\n", e.what());
    EXPECT_EQ(e.field, "contacts.restitution");
  }
}

}  // namespace
}  // namespace gg
