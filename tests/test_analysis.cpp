// The analysis on synthetic data with known answers [docs/MODEL.md §9]: spectra and their moments, the interface
// scan, growth rates, box averages, breakthrough, the grain binning and n(r).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "tools/analysis/grid.hpp"
#include "tools/analysis/growth.hpp"
#include "tools/analysis/interface_tracking.hpp"
#include "tools/analysis/spectra.hpp"

namespace ga = gg::analysis;
using std::numbers::pi;

namespace {

constexpr double kW = 0.056;  // the paper's width (m): k_n = n / 5.6 cm^-1
constexpr int kNx = 160;

// rho(x_i, y_j) = base + sum_m amp_m sin(2 pi n_m x_i / W + phase_m) on cell-centred nodes.
ga::Field2D modeField(int nx, int ny, double base, const std::vector<std::pair<int, double>> &modes,
                      double phase = 0.3) {
  ga::Field2D f(nx, ny, base);
  const double l = kW / nx;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const double x = (i + 0.5) * l;
      for (const auto &[n, a] : modes) f.at(j, i) += a * std::sin(2 * pi * n * x / kW + phase + 0.1 * j);
    }
  return f;
}

}  // namespace

TEST(AnalysisSpectra, WaveNumbersArePaperUnitsWithout2Pi) {
  const auto k = ga::waveNumbers(kNx, kW);
  ASSERT_EQ(k.size(), 80u);
  EXPECT_NEAR(k[0], 1.0 / 5.6, 1e-12);  // 0.18 cm^-1
  EXPECT_NEAR(k[1], 2.0 / 5.6, 1e-12);  // 0.36 cm^-1
  EXPECT_NEAR(k.back(), 80.0 / 5.6, 1e-12);
}

// A grid-aligned mode is an exact eigenvector of the DFT: every other bin is zero up to round-off
// (|F| ~ 1e-16 N a, so its power is ~1e-32 relative). <k> is exact to ~1e-14 relative; sigma_k, evaluated
// as the central second moment, is ~ k sqrt(1e-32) ~ 1e-15 cm^-1. 1e-9 leaves a wide margin and still
// fails for any leakage into a neighbouring bin (which would give sigma_k ~ 0.18 cm^-1 times its weight).
TEST(AnalysisSpectra, PureSineGivesItsWaveNumberAndNoSpread) {
  for (int n0 : {1, 7, 23, 79, 80}) {
    const double a = 0.05;
    // Nyquist (n0 = 80): sin is zero on the nodes, use a phase that makes it a cos.
    const auto rho = modeField(kNx, 12, 0.6, {{n0, a}}, n0 == 80 ? pi / 2 - 0.05 : 0.3);
    ga::DftCache dft;
    const auto s = ga::rowAveragedSpectrum(dft, rho, kW);
    EXPECT_EQ(s.rows_used, 12);
    const auto m = ga::spectralMoments(s.k, s.power);
    EXPECT_NEAR(m.mean_k, n0 / 5.6, 1e-12) << "n0 = " << n0;
    EXPECT_LT(m.sigma_k, 1e-9) << "n0 = " << n0;
    if (n0 < 80) {
      // One-sided amplitude: the sine's amplitude comes back (power a^2), whatever its phase per row.
      EXPECT_NEAR(s.power[std::size_t(n0 - 1)], a * a, 1e-15) << "n0 = " << n0;
    }
  }
}

// Two modes of amplitudes a, b: S(k1) = a^2, S(k2) = b^2, so
//   <k> = (a^2 k1 + b^2 k2) / (a^2 + b^2),  sigma_k = a b |k2 - k1| / (a^2 + b^2).
TEST(AnalysisSpectra, TwoModesGiveTheWeightedMoments) {
  const double a = 0.04, b = 0.1;
  const int n1 = 5, n2 = 22;
  const auto rho = modeField(kNx, 9, 0.5, {{n1, a}, {n2, b}});
  ga::DftCache dft;
  const auto s = ga::rowAveragedSpectrum(dft, rho, kW);
  const auto m = ga::spectralMoments(s.k, s.power);
  const double k1 = n1 / 5.6, k2 = n2 / 5.6, a2 = a * a, b2 = b * b;
  EXPECT_NEAR(m.mean_k, (a2 * k1 + b2 * k2) / (a2 + b2), 1e-12);
  EXPECT_NEAR(m.sigma_k, a * b * (k2 - k1) / (a2 + b2), 1e-12);
}

// Rows are averaged: rows of amplitude a and b at one mode give S = (a^2 + b^2) / 2, and empty rows are
// left out by default (RowSelection::WithGrains) but counted with RowSelection::All.
TEST(AnalysisSpectra, RowAverageSkipsRowsWithoutGrains) {
  ga::Field2D rho(kNx, 4, 0.0);
  const auto r1 = modeField(kNx, 1, 0.5, {{10, 0.1}}), r2 = modeField(kNx, 1, 0.5, {{10, 0.2}});
  for (int i = 0; i < kNx; ++i) {
    rho.at(0, i) = r1.at(0, i);
    rho.at(2, i) = r2.at(0, i);
  }
  ga::DftCache dft;
  const auto s = ga::rowAveragedSpectrum(dft, rho, kW);
  EXPECT_EQ(s.rows_used, 2);
  EXPECT_NEAR(s.power[9], (0.01 + 0.04) / 2, 1e-15);
  const auto all = ga::rowAveragedSpectrum(dft, rho, kW, ga::RowSelection::All);
  EXPECT_EQ(all.rows_used, 4);
  EXPECT_NEAR(all.power[9], (0.01 + 0.04) / 4, 1e-15);
}

TEST(AnalysisSpectra, PlansAreMadeOncePerLength) {
  ga::DftCache dft;
  ga::RealDft &p1 = dft.get(160);
  ga::RealDft &p2 = dft.get(160);
  ga::RealDft &p3 = dft.get(40);
  EXPECT_EQ(&p1, &p2);
  EXPECT_NE(&p1, &p3);
  EXPECT_EQ(p3.size(), 40);
}

// A step: dense (0.8) from the interface row up, empty below; the scan must find h within one node of
// the true step height, in every column, with the step height varying across columns.
TEST(AnalysisInterface, StepInterfaceIsFoundWithinOneNode) {
  const int nx = 40, ny = 60;
  const auto g = ga::makeGrid(0.014, 0.021, nx);
  ASSERT_EQ(g.ny, ny);
  ga::Field2D rho(nx, ny, 0.0);
  std::vector<double> y_step(nx);
  for (int i = 0; i < nx; ++i) {
    y_step[std::size_t(i)] = 0.006 + 0.003 * std::sin(2 * pi * 3 * g.x[std::size_t(i)] / g.width);
    for (int j = 0; j < ny - 2; ++j)  // two empty rows under the lid: the scan must pass them
      if (g.y[std::size_t(j)] >= y_step[std::size_t(i)]) rho.at(j, i) = 0.8;
  }
  const auto ip = ga::findInterface(rho, g.y, 0.3);
  for (int i = 0; i < nx; ++i) {
    EXPECT_LE(std::abs(ip.h[std::size_t(i)] - y_step[std::size_t(i)]), g.l) << "column " << i;
    EXPECT_LT(ip.h[std::size_t(i)], y_step[std::size_t(i)]);  // the first dilute node lies below the step
    EXPECT_DOUBLE_EQ(ip.y_enter[std::size_t(i)], g.y[std::size_t(ny - 3)]);
  }
  // The interface spectrum of this sinusoidal step peaks at its mode, n = 3.
  ga::DftCache dft;
  const auto a = ga::interfaceSpectrum(dft, ip.h);
  std::size_t best = 0;
  for (std::size_t n = 0; n < a.size(); ++n)
    if (a[n] > a[best]) best = n;
  EXPECT_EQ(best + 1, 3u);
  EXPECT_NEAR(a[2], 0.003, g.l);  // amplitude within one node
}

TEST(AnalysisInterface, ColumnsWithoutDenseMaterialAndDenseToTheBottom) {
  const auto g = ga::makeGrid(0.01, 0.01, 10);
  ga::Field2D rho(10, 10, 0.0);
  for (int j = 0; j < 10; ++j) rho.at(j, 3) = 0.9;       // dense top to bottom
  for (int j = 5; j < 10; ++j) rho.at(j, 4) = 0.9;       // dense above y = 5 l
  const auto ip = ga::findInterface(rho, g.y, 0.3);
  EXPECT_DOUBLE_EQ(ip.h[3], 0.0);                        // interface on the bottom wall
  EXPECT_DOUBLE_EQ(ip.h[4], g.y[4]);
  EXPECT_DOUBLE_EQ(ip.h[0], g.y.back());                 // no dense node: dilute to the top
  EXPECT_TRUE(std::isnan(ip.y_enter[0]));
  const auto cap = ga::thinnestCap(ip);
  EXPECT_EQ(cap.min_cap, 0.0);                           // column 0: nothing above the dilute region
  EXPECT_EQ(cap.column, 0);
}

// A dense block whose lower edge rises one node per snapshot under a lid: breakthrough is the first
// snapshot where at most two lattice constants of dense material are left above the dilute region.
TEST(AnalysisInterface, BreakthroughWhenTheCapThinsToTheDepth) {
  const auto g = ga::makeGrid(0.01, 0.01, 10);
  std::vector<double> t, caps;
  for (int s = 0; s < 8; ++s) {  // s = 8 would leave no dense row at all (cap 0)
    ga::Field2D rho(10, 10, 0.0);
    for (int j = 2 + s; j < 10; ++j)
      for (int i = 0; i < 10; ++i) rho.at(j, i) = 0.85;
    t.push_back(0.01 * s);
    caps.push_back(ga::thinnestCap(ga::findInterface(rho, g.y, 0.3)).min_cap);
  }
  // cap(s) = (8 - s) l: 2.5 l is first reached at s = 6 (cap 2 l); 0.5 l never (the last cap is l).
  int index = -2;
  const double tb = ga::breakthroughTime(t, caps, 2.5 * g.l, &index);
  EXPECT_EQ(index, 6);
  EXPECT_DOUBLE_EQ(tb, 0.06);
  EXPECT_TRUE(std::isnan(ga::breakthroughTime(t, caps, 0.5 * g.l)));
}

// A = A0 exp(s t) for every mode, with different s per mode: the least-squares slope gives s back to
// round-off (ln A is exactly linear). Points outside the window follow another law and must be ignored.
TEST(AnalysisGrowth, ExponentialGrowthGivesBackItsRate) {
  std::vector<double> t;
  for (int s = 0; s <= 40; ++s) t.push_back(0.0025 * s);
  const int modes = 20;
  std::vector<double> rate(modes);
  std::vector<std::vector<double>> ln_a(t.size(), std::vector<double>(modes));
  for (int n = 0; n < modes; ++n) rate[std::size_t(n)] = 20.0 + 3.0 * n;
  for (std::size_t s = 0; s < t.size(); ++s)
    for (int n = 0; n < modes; ++n) {
      const double a0 = 1e-3 * (n + 1);
      const double tt = std::min(t[s], 0.06);  // growth stops at 0.06 s (saturation, outside the window)
      ln_a[s][std::size_t(n)] = std::log(a0 * std::exp(rate[std::size_t(n)] * tt));
    }
  const auto got = ga::growthRates(t, ln_a, 0.01, 0.06);
  for (int n = 0; n < modes; ++n) EXPECT_NEAR(got[std::size_t(n)], rate[std::size_t(n)], 1e-9) << "mode " << n;
  // Including the saturated part must change the answer (the window is honoured).
  const auto whole = ga::growthRates(t, ln_a, 0.0, 0.1);
  EXPECT_LT(whole[0], 0.9 * rate[0]);
}

// Boxes of 8: rates s_n = 10 + n give box means 10 + 4.5 + 8b and the sample std of 8 consecutive
// integers, sqrt(6); a partial last box of 4 has mean of its 4 and std sqrt(5/3).
TEST(AnalysisGrowth, BoxAveragesAndStandardDeviations) {
  std::vector<double> k, v;
  for (int n = 1; n <= 20; ++n) {
    k.push_back(n / 5.6);
    v.push_back(10.0 + n);
  }
  const auto boxes = ga::boxAverages(k, v, 8);
  ASSERT_EQ(boxes.size(), 3u);
  EXPECT_NEAR(boxes[0].mean, 14.5, 1e-12);
  EXPECT_NEAR(boxes[1].mean, 22.5, 1e-12);
  EXPECT_NEAR(boxes[0].k_centre, 4.5 / 5.6, 1e-12);
  EXPECT_NEAR(boxes[0].stddev, std::sqrt(6.0), 1e-12);
  EXPECT_EQ(boxes[2].count, 4);
  EXPECT_NEAR(boxes[2].mean, 28.5, 1e-12);
  EXPECT_NEAR(boxes[2].stddev, std::sqrt(5.0 / 3.0), 1e-12);
  // NaN rates (modes with zero amplitude) are skipped.
  v[0] = std::nan("");
  EXPECT_EQ(ga::boxAverages(k, v, 8)[0].count, 7);
  EXPECT_NEAR(ga::boxAverages(k, v, 8)[0].mean, 15.0, 1e-12);
}

TEST(AnalysisGrowth, FitNeedsTwoPoints) {
  const std::vector<double> t{0.0, 0.1}, y{1.0, 2.0};
  EXPECT_TRUE(std::isnan(ga::fitLine(t, y, 0.05, 0.2).slope));
  EXPECT_NEAR(ga::fitLine(t, y, 0.0, 0.2).slope, 10.0, 1e-12);
}

// The paper's numbers (Sec. IV D 3, Fig. 21): 229 impacts at r = 0.99, 10 at 0.8, 5 at 0.6 for F = 90 %.
TEST(AnalysisDissipation, ImpactsToRemoveNinetyPercent) {
  EXPECT_NEAR(ga::impactsToDissipate(0.99, 0.9), 229.1, 0.05);
  EXPECT_NEAR(ga::impactsToDissipate(0.8, 0.9), 10.3, 0.05);
  EXPECT_NEAR(ga::impactsToDissipate(0.6, 0.9), 4.5, 0.05);
  EXPECT_NEAR(ga::impactsToDissipate(0.5, 0.75), 2.0, 1e-12);  // r^n = 1 - F exactly
  EXPECT_THROW(ga::impactsToDissipate(1.0, 0.9), std::invalid_argument);
}

// The binning of grain areas conserves area, walls and corners included (ghost weights folded back).
TEST(AnalysisGrid, BinnedSolidFractionConservesArea) {
  const auto g = ga::makeGrid(0.014, 0.017, 40);
  ga::GrainsData gr;
  double area = 0;
  for (int p = 0; p < 500; ++p) {
    const double r = 70e-6 * (0.9 + 0.2 * ((p * 37) % 11) / 10.0);
    gr.x.push_back(std::fmod(p * 0.000731, 0.014 - 2 * r) + r);
    gr.y.push_back(std::fmod(p * 0.000413, 0.017 - 2 * r) + r);
    gr.r.push_back(r);
    area += pi * r * r;
  }
  gr.x.push_back(0.0);  // on the corner
  gr.y.push_back(0.0);
  gr.r.push_back(70e-6);
  area += pi * 70e-6 * 70e-6;
  const auto rho = ga::binSolidFraction(gr, g);
  double sum = 0;
  // Each node times its control area: l^2, the top row's l h_top (17 mm / 0.35 mm: 0.2 mm high).
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) sum += rho.at(j, i) * g.cellArea(j);
  EXPECT_NEAR(sum, area, 1e-12 * area);
}

// A uniform square lattice fills its rows with the lattice's packing fraction (pi r^2 / a^2).
TEST(AnalysisGrid, UniformLatticeGivesItsPackingFraction) {
  const double a = 0.00035 / 2, r = 0.8 * a / 2;  // two grains per lattice constant of the grid
  const auto g = ga::makeGrid(0.014, 0.014, 40);
  ga::GrainsData gr;
  for (int iy = 0; iy < 80; ++iy)
    for (int ix = 0; ix < 80; ++ix) {
      gr.x.push_back((ix + 0.25) * a);
      gr.y.push_back((iy + 0.25) * a);
      gr.r.push_back(r);
    }
  const auto rho = ga::binSolidFraction(gr, g);
  const double expect = pi * r * r / (a * a);
  for (int j = 1; j < g.ny - 1; ++j)
    for (int i = 1; i < g.nx - 1; ++i) EXPECT_NEAR(rho.at(j, i), expect, 1e-12);
}
