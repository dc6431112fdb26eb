// Gas phase, grid side [docs/MODEL.md §3, §4, §10]: smoothing conserves area (also at walls and corners), the
// cutoffs and averages, determinism across worker counts, and the pressure force back on the grains.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <numbers>
#include <random>

#include "engine/gas/gas_phase.hpp"
#include "engine/world.hpp"

namespace gg {
namespace {

GasSettings gasSettings(int nodes_across) {
  GasSettings s;
  s.enabled = true;
  s.nodes_across = nodes_across;
  return s;
}

double totalArea(const Grains &g) {
  double a = 0;
  for (double r : g.radius) a += std::numbers::pi * r * r;
  return a;
}

// sum_k rho2_k times the node's control area (l^2; the top row's l h_top).
double smoothedArea(const GasPhase &gas) {
  const GasGrid &g = gas.grid();
  double a = 0;
  for (int j = 0; j < g.ny; ++j) {
    double row = 0;
    for (int i = 0; i < g.nx; ++i) row += gas.rho2()[static_cast<std::size_t>(j) * g.nx + i];
    a += row * g.cellArea(j);
  }
  return a;
}

// Random grains anywhere in the cell (overlaps allowed: smoothing does not care).
Grains randomGrains(const CellBox &box, std::size_t n, uint64_t seed, double rmin = 63e-6, double rmax = 77e-6) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Grains g;
  for (std::size_t k = 0; k < n; ++k) {
    const double r = rmin + (rmax - rmin) * u(rng);
    g.add({r + (box.width - 2 * r) * u(rng), r + (box.height - 2 * r) * u(rng)}, r,
          {0.01 * (u(rng) - 0.5), 0.01 * (u(rng) - 0.5)});
  }
  return g;
}

TEST(GasSmoothing, GridShapeFollowsWidth) {
  // Paper grid: 160 across 56 mm -> l = 0.35 mm, ny = round(68 / 0.35) = round(194.29) = 194.
  Grains g;
  GasPhase gas(gasSettings(160), CellBox{0.056, 0.068}, g);
  EXPECT_EQ(gas.grid().nx, 160);
  EXPECT_EQ(gas.grid().ny, 194);
  EXPECT_DOUBLE_EQ(gas.grid().l, 0.056 / 160);
}

TEST(GasSmoothing, ConservesAreaWithWallsAndCorners) {
  // 17 mm / 0.35 mm = 48.57 -> 49 rows (grid 17.15 mm > H); 16.9 mm -> 48 rows (16.8 mm < H, so some
  // grains sit above the grid's top face). Both must conserve area exactly through the fold-back.
  for (double H : {0.017, 0.0169}) {
    const CellBox box{0.014, H};
    Grains g = randomGrains(box, 3000, 7);
    const double r = 70e-6;
    // Grains touching each wall and sitting in each corner.
    for (double x : {r, box.width / 3, box.width - r})
      for (double y : {r, box.height / 2, box.height - r}) g.add({x, y}, r);
    for (double y : {0.2e-3, 5e-3, box.height - 0.1e-3}) {
      g.add({r, y}, r);
      g.add({box.width - r, y}, r);
    }
    GasPhase gas(gasSettings(40), box, g);
    const double a = totalArea(g), s = smoothedArea(gas);
    // Round-off: ~3000 terms of relative error 1e-16 each summed twice (nodes, grains) -> a few 1e-14
    // at worst; a missing fold-back loses O(0.1-1) of each wall grain's area, i.e. ~1e-4 relative here.
    EXPECT_NEAR(s / a - 1.0, 0.0, 1e-12) << "H = " << H;
  }
}

TEST(GasSmoothing, TopRowSeesTheSolidFractionOfAUniformPackingWhenTheGridDoesNotFitTheCell) {
  // 17 mm / 0.35 mm = 48.57 -> 49 rows, the top one 0.2 mm high; 16.9 mm -> 48 rows, the top one
  // 0.45 mm. Grain centres on a lattice of pitch 25 um (l / 14) filling the cell to the lid: every
  // row, the top one included, must show the same solid fraction. Dividing the top row by l^2 instead
  // of its control area gives 0.57x (17 mm) and 1.29x (16.9 mm); the midpoint rule of the lattice on
  // the bilinear weights errs by ~(pitch / l)^2 ~ 0.5 %, so 2 % separates the two.
  const double pitch = 25e-6, r = 10e-6;
  for (double H : {0.017, 0.0169}) {
    const CellBox box{0.014, H};
    Grains g;
    const int na = static_cast<int>(std::lround(box.width / pitch)), nb = static_cast<int>(std::lround(H / pitch));
    for (int b = 0; b < nb; ++b)
      for (int a = 0; a < na; ++a) g.add({(a + 0.5) * pitch, (b + 0.5) * pitch}, r);
    GasPhase gas(gasSettings(40), box, g);
    const GasGrid &gr = gas.grid();
    auto rowMean = [&](int j) {
      double s = 0;
      for (int i = 0; i < gr.nx; ++i) s += gas.rho2()[static_cast<std::size_t>(j) * gr.nx + i];
      return s / gr.nx;
    };
    const double expected = std::numbers::pi * r * r / (pitch * pitch);
    EXPECT_NEAR(rowMean(gr.ny / 2) / expected, 1.0, 0.02) << "H = " << H;
    EXPECT_NEAR(rowMean(gr.ny - 1) / expected, 1.0, 0.02) << "H = " << H << ", top row " << gr.rowHeight(gr.ny - 1) << " m";
    // 380 000 grains: the sums' round-off grows to ~N eps_mach ~ 1e-11 relative at worst.
    EXPECT_NEAR(smoothedArea(gas) / totalArea(g), 1.0, 1e-10);
  }
}

TEST(GasSmoothing, CornerGrainPutsAllItsAreaOnTheCornerNode) {
  // H = 48 l exactly, so that the grid's top face is the top wall (with H = 17 mm the grid would
  // reach 17.15 mm and a grain touching the lid would sit below the top row's centre).
  const CellBox box{0.014, 48 * (0.014 / 40)};
  for (int corner = 0; corner < 4; ++corner) {
    const double r = 70e-6;
    const double x = (corner & 1) ? box.width - r : r, y = (corner & 2) ? box.height - r : r;
    Grains g;
    g.add({x, y}, r);
    GasPhase gas(gasSettings(40), box, g);
    const GasGrid &gr = gas.grid();
    const int i = (corner & 1) ? gr.nx - 1 : 0, j = (corner & 2) ? gr.ny - 1 : 0;
    const double expected = std::numbers::pi * r * r / (gr.l * gr.l);
    // Exactly one node carries the grain: the weights along both axes fold to 1 (r = 70 um lies in
    // the 175 um half cell next to each wall); 1e-15 relative is the round-off of one product.
    EXPECT_NEAR(gas.rho2()[static_cast<std::size_t>(j) * gr.nx + i] / expected, 1.0, 1e-14) << "corner " << corner;
    EXPECT_NEAR(smoothedArea(gas) / totalArea(g), 1.0, 1e-14);
  }
}

TEST(GasSmoothing, BilinearWeightsInTheInterior) {
  // A grain a quarter cell right of and half a cell above node (10, 10): weights 3/4, 1/4 in x and
  // 1/2, 1/2 in y. Exact in binary arithmetic up to the position's rounding (1e-12 is generous).
  const CellBox box{0.014, 0.017};
  Grains g;
  const double l = 0.014 / 40, r = 50e-6;
  g.add({(10.5 + 0.25) * l, (10.5 + 0.5) * l}, r);
  GasPhase gas(gasSettings(40), box, g);
  const double a = std::numbers::pi * r * r / (l * l);
  const int nx = gas.grid().nx;
  auto at = [&](int i, int j) { return gas.rho2()[static_cast<std::size_t>(j) * nx + i] / a; };
  EXPECT_NEAR(at(10, 10), 0.375, 1e-12);
  EXPECT_NEAR(at(11, 10), 0.125, 1e-12);
  EXPECT_NEAR(at(10, 11), 0.375, 1e-12);
  EXPECT_NEAR(at(11, 11), 0.125, 1e-12);
}

TEST(GasSmoothing, CutoffBasesAndPermeability) {
  // An empty grid: rho2 = 0 everywhere, so rho_eff is the cutoff: (2/3) 0.25 = 1/6 (2d basis) or
  // 0.25 (3d basis); kappa follows Carman-Kozeny with d the mean diameter. Single-expression
  // arithmetic: 1e-14 relative.
  const CellBox box{0.014, 0.017};
  Grains g;
  g.add({0.007, 0.0165}, 70e-6);  // sets d = 140 um; far from node 0
  for (CutoffBasis basis : {CutoffBasis::TwoD, CutoffBasis::ThreeD}) {
    GasSettings s = gasSettings(40);
    s.cutoff_basis = basis;
    GasPhase gas(s, box, g);
    const double re = basis == CutoffBasis::TwoD ? 1.0 / 6.0 : 0.25;
    EXPECT_NEAR(gas.rhoEff()[0], re, 1e-15);
    EXPECT_NEAR(gas.phi()[0], 1.0, 1e-15);  // un-cut capacity: phi = 1 - rho = 1
    const double d = 140e-6;
    EXPECT_NEAR(gas.kappa()[0] / (d * d / 180.0 * std::pow(1 - re, 3) / (re * re)), 1.0, 1e-14);
  }
  GasSettings s = gasSettings(40);
  s.cutoff_in_capacity = true;
  GasPhase gas(s, box, g);
  EXPECT_NEAR(gas.phi()[0], 1.0 - 1.0 / 6.0, 1e-15);
}

TEST(GasSmoothing, SauterDiameter) {
  const CellBox box{0.014, 0.017};
  Grains g;
  g.add({0.003, 0.003}, 50e-6);
  g.add({0.006, 0.006}, 100e-6);
  GasSettings s = gasSettings(40);
  GasPhase mean(s, box, g);
  EXPECT_NEAR(mean.diameter(), 150e-6, 1e-18);
  s.diameter_basis = DiameterBasis::Sauter;
  GasPhase sauter(s, box, g);
  const double d3 = 1e-12 + 8e-12, d2 = 1e-8 + 4e-8;  // (100 um)^3 + (200 um)^3, squares
  EXPECT_NEAR(sauter.diameter() / (d3 / d2), 1.0, 1e-14);
}

TEST(GasSmoothing, VelocityAverages) {
  // Two grains on the same node (node centre: weight 1), radii 50 and 100 um, velocities 1 and 0.
  const CellBox box{0.014, 0.017};
  const double l = 0.014 / 40;
  Grains g;
  g.add({5.5 * l, 5.5 * l}, 50e-6, {1.0, -2.0});
  g.add({5.5 * l, 5.5 * l}, 100e-6, {0.0, 0.0});
  const std::size_t k = 5 * 40 + 5;
  GasSettings s = gasSettings(40);
  GasPhase mass(s, box, g);
  // Mass weights r^3: 1 / (1 + 8).
  EXPECT_NEAR(mass.ux()[k], 1.0 / 9.0, 1e-15);
  EXPECT_NEAR(mass.uy()[k], -2.0 / 9.0, 1e-15);
  EXPECT_EQ(mass.ux()[0], 0.0);  // no grain: 0
  s.velocity_average = VelocityAverage::Flux;
  GasPhase flux(s, box, g);
  // Flux: sum A v / (l^2 rho2_eff); rho2 here > cutoff, so rho2_eff = rho2 = (A1 + A2) / l^2.
  const double a1 = std::numbers::pi * 50e-6 * 50e-6, a2 = 4 * a1;
  EXPECT_NEAR(flux.ux()[k], a1 / (a1 + a2), 1e-14);
}

TEST(GasSmoothing, SameBitsForAnyWorkerCount) {
  // The scatter order must not depend on scheduling: compare 1 and 2 workers bit for bit, for the
  // fields and for a pressure step and a force update on top of them.
  const CellBox box{0.014, 0.017};
  Grains g = randomGrains(box, 20000, 11);
  auto run = [&](int workers, std::vector<double> &fields, Grains &out) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, workers);
    GasPhase gas(gasSettings(40), box, g);
    gas.smooth(g);
    gas.solvePressure(1e-5);
    out = g;
    gas.applyPressureForce(out, 1e-5);
    fields.clear();
    for (auto f : {gas.rho2(), gas.ux(), gas.uy(), gas.pressure()}) fields.insert(fields.end(), f.begin(), f.end());
  };
  std::vector<double> f1, f2;
  Grains g1, g2;
  run(1, f1, g1);
  run(2, f2, g2);
  ASSERT_EQ(f1.size(), f2.size());
  for (std::size_t k = 0; k < f1.size(); ++k) ASSERT_EQ(f1[k], f2[k]) << "field entry " << k;
  for (std::size_t i = 0; i < g.size(); ++i) {
    ASSERT_EQ(g1.v[i].x, g2.v[i].x);
    ASSERT_EQ(g1.v[i].y, g2.v[i].y);
  }
}

// One grain at every node centre: uniform rho2 = pi r^2 / l^2 on every node.
Grains nodeLattice(const GasGrid &gr, double rho2) {
  const double r = gr.l * std::sqrt(rho2 / std::numbers::pi);
  Grains g;
  for (int j = 0; j < gr.ny; ++j)
    for (int i = 0; i < gr.nx; ++i) g.add({(i + 0.5) * gr.l, (j + 0.5) * gr.l}, r);
  return g;
}

TEST(GasCoupling, UniformPressureGivesNoForce) {
  const CellBox box{0.014, 0.014};
  Grains probe;
  GasPhase shape(gasSettings(20), box, probe);
  Grains g = nodeLattice(shape.grid(), 0.75);
  GasPhase gas(gasSettings(20), box, g);
  for (double &p : gas.pressureMutable()) p = 123.0;
  gas.applyPressureForce(g, 1e-3);
  // Differences of equal numbers are exactly 0: any nonzero velocity is a bug (no tolerance).
  for (const Vec2 &v : g.v) {
    ASSERT_EQ(v.x, 0.0);
    ASSERT_EQ(v.y, 0.0);
  }
}

TEST(GasCoupling, ForceIsMinusGradientOverRhoEff) {
  // Linear p = G y: central differences are exact at interior nodes, so a grain away from the
  // bottom and top rows gets dv_y = -h V/m G / rho_eff = -h G / (rho_g rho_eff), dv_x = 0.
  const CellBox box{0.014, 0.014};
  Grains probe;
  GasPhase shape(gasSettings(20), box, probe);
  const GasGrid gr = shape.grid();
  Grains g = nodeLattice(gr, 0.75);
  GasPhase gas(gasSettings(20), box, g);
  const double G = 2e4;  // Pa/m
  auto p = gas.pressureMutable();
  for (int j = 0; j < gr.ny; ++j)
    for (int i = 0; i < gr.nx; ++i) p[static_cast<std::size_t>(j) * gr.nx + i] = G * (j + 0.5) * gr.l;
  // A probe grain between nodes, off the walls.
  g.add({7.3 * gr.l, 9.8 * gr.l}, 1e-5);
  const std::size_t probe_i = g.size() - 1;
  const double h = 1e-5;
  const double rho_eff = (2.0 / 3.0) * 0.75;  // the lattice alone; the tiny probe adds 1e-3 of it
  gas.smooth(g);
  gas.applyPressureForce(g, h);
  for (std::size_t i : {std::size_t(5 * gr.nx + 5), probe_i}) {
    // rho_eff at the probe's four nodes differs from the lattice value by the probe's own area
    // (A_probe / (l^2 rho2) ~ 2.6e-3 / 4): 1e-2 relative covers it; a missing 1/rho_eff or V/m
    // factor or a wrong sign fails by O(1).
    EXPECT_NEAR(g.v[i].y / (-h * G / (g.density * rho_eff)), 1.0, 1e-2) << "grain " << i;
    EXPECT_NEAR(g.v[i].x, 0.0, 1e-15);
  }
  // The exact value for the lattice grain (its node's rho_eff is the lattice value to 1e-3 too).
  const std::size_t k = 5 * gr.nx + 5;
  EXPECT_NEAR(g.v[k].y / (-h * G / (g.density * gas.rhoEff()[k])), 1.0, 1e-12);
}

TEST(GasSettingsCheck, RejectsBadValues) {
  const CellBox box{0.014, 0.017};
  Grains g;
  GasSettings s = gasSettings(40);
  s.theta = 0.5;
  EXPECT_THROW(GasPhase(s, box, g), SceneError);
  s = gasSettings(1);
  EXPECT_THROW(GasPhase(s, box, g), SceneError);
  s = gasSettings(40);
  s.rho_max = 0.1;
  EXPECT_THROW(GasPhase(s, box, g), SceneError);
}

}  // namespace
}  // namespace gg
