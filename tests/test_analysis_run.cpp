// `gasgrain analyze` end to end on synthetic run directories written in the run driver's format: a gas
// run with a known growing mode, a rising interface and a known early series, and a dry run whose solid
// fraction the analysis bins from the grains itself.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>

#include <sys/wait.h>
#include <unistd.h>

#include <fmt/format.h>

#include "tools/analysis/analyze_run.hpp"
#include "tools/analysis/snapshot_io.hpp"

namespace fs = std::filesystem;
namespace ga = gg::analysis;
using std::numbers::pi;

namespace {

constexpr double kW = 0.014, kL = 0.014 / 40;
constexpr int kNx = 40, kNy = 48;
constexpr int kMode = 4;         // growing mode: k = 4 / 1.4 cm = 2.857 cm^-1
constexpr double kRate = 30.0;   // its growth rate (1/s)

fs::path freshDir(const std::string &name) {
  const fs::path d = fs::temp_directory_path() / fmt::format("gasgrain_test_{}_{}", name, ::getpid());
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string readText(const fs::path &p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The number after "key": inside the object that follows "section" in a JSON text (NaN if absent).
double jsonNumber(const std::string &json, const std::string &section, const std::string &key) {
  auto at = json.find("\"" + section + "\"");
  if (at == std::string::npos) return std::nan("");
  at = json.find("\"" + key + "\":", at);
  if (at == std::string::npos) return std::nan("");
  return std::strtod(json.c_str() + at + key.size() + 3, nullptr);
}

// A gas run: 11 snapshots t = 0 ... 0.1 s. Dense rows (rho2 = 0.8 + eps(t) sin(...)) from row
// 7 + 4 s up to the lid, empty below; eps = 0.01 exp(30 t) at mode 4. p = 100 (1 - y / H) Pa.
fs::path writeGasRun() {
  const fs::path dir = freshDir("gasrun");
  std::ofstream(dir / "scene.toml") << "name = \"synthetic\"\n[cell]\nwidth = 0.014\nheight = 0.0168\n"
                                       "[gas]\nenabled = true\nnodes_across = 40\n";
  {
    std::ofstream s(dir / "series.csv");
    s << "# synthetic series\n# units: SI\nt,step,n_grains,mean_vy,p_bottom,p_top\n";
    for (int i = 0; i <= 30; ++i) {
      const double t = 0.001 * i;
      s << fmt::format("{},{},{},{},{},{}\n", t, i * 100, 50, -0.5 * t, t <= 0.01 ? 100 * std::sin(pi * t / 0.01) : 0.0,
                       -20.0);
    }
  }
  for (int s = 0; s <= 10; ++s) {
    ga::Snapshot snap;
    snap.t = 0.01 * s;
    snap.step = 1000 * s;
    for (int p = 0; p < 50; ++p) {
      snap.grains.x.push_back(0.0002 + 0.00027 * p);
      snap.grains.y.push_back(0.012);
      snap.grains.r.push_back(7e-5);
      snap.grains.vy.push_back(-0.01);
      snap.grains.vx.push_back(0.0);
      snap.grains.label.push_back(p % 2);
      snap.grains.id.push_back(uint32_t(p));
    }
    auto &f = snap.fields;
    f.present = true;
    f.l = kL;
    f.width = kW;
    f.height = kNy * kL;
    for (int i = 0; i < kNx; ++i) f.x.push_back((i + 0.5) * kL);
    for (int j = 0; j < kNy; ++j) f.y.push_back((j + 0.5) * kL);
    f.rho2 = ga::Field2D(kNx, kNy, 0.0);
    f.p = ga::Field2D(kNx, kNy, 0.0);
    const double eps = 0.01 * std::exp(kRate * snap.t);
    for (int j = 0; j < kNy; ++j)
      for (int i = 0; i < kNx; ++i) {
        if (j >= 7 + 4 * s) f.rho2.at(j, i) = 0.8 + eps * std::sin(2 * pi * kMode * f.x[i] / kW + 0.2 * j);
        f.p.at(j, i) = 100.0 * (1.0 - f.y[j] / f.height);
      }
    ga::writeSnapshot(dir / "snapshots" / fmt::format("snap_{:06d}.h5", s), snap);
  }
  return dir;
}

}  // namespace

TEST(AnalysisRun, SyntheticGasRunGivesKnownAnswers) {
  const fs::path dir = writeGasRun();
  ga::AnalyzeOptions opt;
  opt.run_dir = dir;
  opt.window_t0 = 0.0;
  opt.window_t1 = 0.1;
  const auto res = ga::analyzeRun(opt);
  EXPECT_EQ(res.snapshots, 11);
  const fs::path out = dir / "analysis";
  for (const char *f : {"spectrum_moments.csv", "spectra.csv", "interface.csv", "interface_spectra.csv", "modes.csv",
                        "growth_rates.csv", "growth_rates_modes.csv", "profiles.csv", "series_early.csv", "n_of_r.csv",
                        "summary.json", "grains/index.csv"})
    EXPECT_TRUE(fs::exists(out / f)) << f;

  // The growing mode's rate comes back (ln A_S is exactly linear in t).
  const auto rates = ga::readSeriesCsv(out / "growth_rates_modes.csv");
  EXPECT_NEAR(rates.columns.at("rate_bulk")[kMode - 1], kRate, 1e-6);
  // <k> is the mode's wave number at every time.
  const auto mom = ga::readSeriesCsv(out / "spectrum_moments.csv");
  for (double mk : mom.columns.at("mean_k")) EXPECT_NEAR(mk, kMode / 1.4, 1e-9);
  // The interface: first dilute node below the dense rows, y = (7 + 4 s - 1 + 1/2) l, at t = 0 row 6.
  const auto itf = ga::readSeriesCsv(out / "interface.csv");
  EXPECT_NEAR(itf.columns.at("h")[0], 6.5 * kL * 1e3, 1e-9);
  // Breakthrough: the cap (41 - 4 s) l is first <= 2 l at s = 10.
  const std::string json = readText(out / "summary.json");
  EXPECT_NEAR(jsonNumber(json, "breakthrough", "t_s"), 0.1, 1e-12) << json;
  EXPECT_NEAR(jsonNumber(json, "mean_k_plateau", "value_cm"), kMode / 1.4, 1e-9);
  EXPECT_NEAR(jsonNumber(json, "bulk", "max_rate_per_s"), kRate, 1e-6);
  // Early series from series.csv: p_bottom peaks at 100 Pa at 5 ms; mean_vy = -0.5 t -> -10 mm/s at 20 ms.
  EXPECT_NEAR(jsonNumber(json, "early", "p_bottom_max_kPa"), 0.1, 1e-9);
  EXPECT_NEAR(jsonNumber(json, "early", "t_p_bottom_max_s"), 0.005, 1e-12);
  EXPECT_NEAR(jsonNumber(json, "early", "mean_vy_end_mm_s"), -10.0, 1e-9);
  // Profiles: p(y) = 100 (1 - y/H) Pa at the bottom row.
  const auto prof = ga::readSeriesCsv(out / "profiles.csv");
  EXPECT_NEAR(prof.columns.at("p")[0], 0.1 * (1 - 0.5 / kNy), 1e-12);
  fs::remove_all(dir);
}

// A dry run: grains only (no /fields). A square lattice of grains fills y >= 8 mm; the analysis bins it on
// the scene's 40-node grid and finds the interface just below 8 mm.
TEST(AnalysisRun, DryRunBinsGrainsOnTheScenesGrid) {
  const fs::path dir = freshDir("dryrun");
  std::ofstream(dir / "scene.toml") << "[cell]\nwidth = 0.014\nheight = 0.014\n[gas]\nenabled = false\nnodes_across = 40\n";
  for (int s = 0; s < 3; ++s) {
    ga::Snapshot snap;
    snap.t = 0.01 * s;
    const double a = kL / 2;
    for (int iy = 0; iy < 80; ++iy)
      for (int ix = 0; ix < 80; ++ix) {
        const double y = (iy + 0.25) * a;
        if (y < 0.008) continue;
        snap.grains.x.push_back((ix + 0.25) * a);
        snap.grains.y.push_back(y);
        snap.grains.r.push_back(0.4 * a);
      }
    ga::writeSnapshot(dir / "snapshots" / fmt::format("snap_{:06d}.h5", s), snap);
  }
  ga::AnalyzeOptions opt;
  opt.run_dir = dir;
  opt.out_dir = dir / "ana";
  const auto res = ga::analyzeRun(opt);
  EXPECT_EQ(res.snapshots, 3);
  const std::string json = readText(dir / "ana" / "summary.json");
  EXPECT_NE(json.find("\"source\": \"binned grains\""), std::string::npos) << json;
  EXPECT_NEAR(jsonNumber(json, "grid", "nx"), 40, 0);
  const auto itf = ga::readSeriesCsv(dir / "ana" / "interface.csv");
  for (double h : itf.columns.at("h")) EXPECT_LE(std::abs(h - 8.0), kL * 1e3 + 1e-9);
  fs::remove_all(dir);
}

TEST(AnalysisRun, DirectoryWithoutSnapshotsIsBadInput) {
  const fs::path dir = freshDir("empty");
  ga::AnalyzeOptions opt;
  opt.run_dir = dir;
  EXPECT_THROW(ga::analyzeRun(opt), std::invalid_argument);
  fs::remove_all(dir);
}

// The command line: `gasgrain analyze DIR --out ADIR` writes the files, a missing directory is exit 2.
TEST(AnalysisRun, CommandLine) {
  const fs::path dir = writeGasRun();
  const std::string cmd = fmt::format("'{}' analyze '{}' --out '{}' --window 0 0.1 --threshold 0.3 > '{}' 2>&1",
                                      GASGRAIN_CLI, dir.string(), (dir / "cli").string(), (dir / "log").string());
  const int rc = std::system(cmd.c_str());
  EXPECT_EQ(rc, 0) << readText(dir / "log");
  EXPECT_TRUE(fs::exists(dir / "cli" / "summary.json"));
  EXPECT_TRUE(fs::exists(dir / "cli" / "growth_rates.csv"));
  // The main numbers on stdout, with units: the synthetic run breaks through at 0.1 s.
  const std::string log = readText(dir / "log");
  EXPECT_NE(log.find("breakthrough: t = 0.1000 s at x = "), std::string::npos) << log;
  EXPECT_NE(log.find("<k> plateau: "), std::string::npos) << log;
  EXPECT_NE(log.find(" cm^-1"), std::string::npos) << log;
  const int bad = std::system(fmt::format("'{}' analyze '{}' >/dev/null 2>&1", GASGRAIN_CLI,
                                          (dir / "no_such_dir").string()).c_str());
  EXPECT_EQ(WEXITSTATUS(bad), 2);
  fs::remove_all(dir);
}

// The figures: plot_run.py draws every PNG from the analysis folder (skipped without matplotlib).
TEST(AnalysisRun, PlotsAreDrawn) {
  const std::string py = ga::findPlotPython();
  if (py.empty()) GTEST_SKIP() << "no python3 with matplotlib and numpy";
  const fs::path dir = writeGasRun();
  ga::AnalyzeOptions opt;
  opt.run_dir = dir;
  opt.window_t0 = 0.0;
  opt.window_t1 = 0.1;
  ga::analyzeRun(opt);
  const fs::path out = dir / "analysis";
  const std::string cmd = fmt::format("'{}' '{}' '{}' > '{}' 2>&1", py, (ga::plotsDir() / "plot_run.py").string(),
                                      out.string(), (dir / "plot.log").string());
  ASSERT_EQ(std::system(cmd.c_str()), 0) << readText(dir / "plot.log");
  for (const char *png : {"snapshots.png", "closeups.png", "profiles.png", "series_early.png", "k_moments.png",
                          "interfaces.png", "interface_spectra.png", "lnA_interface.png", "lnA_bulk.png",
                          "dispersion.png", "n_of_r.png"}) {
    EXPECT_TRUE(fs::exists(out / png)) << png;
    if (fs::exists(out / png)) {
      EXPECT_LT(fs::file_size(out / png), 200u * 1024) << png;
    }
  }
  fs::remove_all(dir);
}

// Scale check, not run by default (--gtest_also_run_disabled_tests): ten snapshots of the paper's size,
// 160k grains and a 160 x 194 grid, analysed with grain exports; prints the time per snapshot.
TEST(AnalysisRun, DISABLED_PaperSizeTiming) {
  const fs::path dir = freshDir("papersize");
  const int nx = 160, ny = 194;
  const double l = 0.056 / nx;
  for (int s = 0; s < 10; ++s) {
    ga::Snapshot snap;
    snap.t = 0.01 * s;
    for (int64_t p = 0; p < 160000; ++p) {  // scattered over the column by two coprime strides
      snap.grains.x.push_back(0.056 * double((p * 7919) % 160000) / 160000.0);
      snap.grains.y.push_back(0.015 + 0.053 * double((p * 104729) % 160000) / 160000.0);
      snap.grains.r.push_back(7e-5);
    }
    auto &f = snap.fields;
    f.present = true;
    f.l = l;
    f.width = 0.056;
    f.height = ny * l;
    for (int i = 0; i < nx; ++i) f.x.push_back((i + 0.5) * l);
    for (int j = 0; j < ny; ++j) f.y.push_back((j + 0.5) * l);
    f.rho2 = ga::Field2D(nx, ny, 0.0);
    for (int j = 45; j < ny; ++j)
      for (int i = 0; i < nx; ++i) f.rho2.at(j, i) = 0.8 + 0.05 * std::sin(0.3 * i * (s + 1) + j);
    ga::writeSnapshot(dir / "snapshots" / fmt::format("snap_{:06d}.h5", s), snap);
  }
  ga::AnalyzeOptions opt;
  opt.run_dir = dir;
  const auto t0 = std::chrono::steady_clock::now();
  const auto res = ga::analyzeRun(opt);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("paper size: %d snapshots in %.2f s (%.3f s each)\n", res.snapshots, secs, secs / res.snapshots);
  EXPECT_EQ(res.snapshots, 10);
  fs::remove_all(dir);
}
