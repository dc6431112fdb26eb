// Run-directory outputs: series.csv header and rows, snapshot round trip, PNG coverage, the output
// plan, atomic writes and the run-directory rules.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>

#include "io/atomic_file.hpp"
#include "io/png_frame.hpp"
#include "io/run_dir.hpp"
#include "tools/driver/run_driver.hpp"
#include "io/series.hpp"
#include "io/snapshot.hpp"
#include "engine/setup.hpp"
#include "engine/world.hpp"
#include "tests/test_support.hpp"
#include "tools/analysis/snapshot_io.hpp"

namespace gg {
namespace {

namespace fs = std::filesystem;

using gg::testing_support::TempDir;

std::vector<std::string> lines(const std::string &text) {
  std::vector<std::string> out;
  std::istringstream is(text);
  for (std::string l; std::getline(is, l);) out.push_back(l);
  return out;
}

TEST(Series, HeaderDocumentsEveryColumn) {
  const auto dry = lines(seriesHeader(false));
  ASSERT_EQ(dry.size(), 13u);
  EXPECT_EQ(dry.back(), "t,step,n_grains,n_contacts,sweeps,residual,kinetic_energy,mean_vy,max_overlap,"
                        "contact_error_max,contact_error_rms,contact_error_rel_l2");
  EXPECT_EQ(dry[0].rfind("# t: s, ", 0), 0u) << dry[0];
  EXPECT_EQ(dry[6].rfind("# kinetic_energy: J, ", 0), 0u) << dry[6];
  const auto gas = lines(seriesHeader(true));
  ASSERT_EQ(gas.size(), 17u);
  EXPECT_EQ(gas.back(), dry.back() + ",p_bottom,p_top,gas_mass_drift,pressure_iters");
  EXPECT_EQ(dry[9].rfind("# contact_error_max: m/s, ", 0), 0u) << dry[9];
  EXPECT_EQ(dry[11].rfind("# contact_error_rel_l2: -, ", 0), 0u) << dry[11];
  EXPECT_EQ(gas[12].rfind("# p_bottom: Pa, ", 0), 0u) << gas[12];
}

TEST(Series, RowsReadBackExactly) {
  Observables o;
  o.t = 0.1 + 0.2;
  o.step = 30000;
  o.n_grains = 160000;
  o.n_contacts = 320001;
  o.sweeps = 77;
  o.residual = 1.0 / 3.0 * 1e-4;
  o.kinetic_energy = 2.0 / 7.0 * 1e-9;
  o.mean_vy = -1.0 / 9.0;
  o.max_overlap = 1e-7 / 3.0;
  o.contact_error = {1e-6 / 7.0, 1e-8 / 11.0, 1e-3 / 13.0};
  o.gas_mass = 1.5;
  o.p_bottom = 12.25;
  const auto fields = [](const std::string &row) {
    std::vector<double> v;
    std::istringstream is(row);
    for (std::string f; std::getline(is, f, ',');) v.push_back(std::strtod(f.c_str(), nullptr));
    return v;
  };
  const auto v = fields(seriesRow(o, true, 1.0));
  ASSERT_EQ(v.size(), 16u);
  EXPECT_EQ(v[0], o.t);
  EXPECT_EQ(v[1], 30000);
  EXPECT_EQ(v[5], o.residual);
  EXPECT_EQ(v[6], o.kinetic_energy);
  EXPECT_EQ(v[7], o.mean_vy);
  EXPECT_EQ(v[8], o.max_overlap);
  EXPECT_EQ(v[9], o.contact_error.max_abs);
  EXPECT_EQ(v[10], o.contact_error.rms);
  EXPECT_EQ(v[11], o.contact_error.rel_l2);
  EXPECT_EQ(v[12], 12.25);
  EXPECT_DOUBLE_EQ(v[14], 0.5);  // gas_mass_drift = 1.5 / 1 - 1
  EXPECT_EQ(fields(seriesRow(o, false, 0)).size(), 12u);
}

Scene smallDryScene() {
  Scene s;
  s.name = "io-test";
  s.cell = {2e-3, 2e-3};
  s.grains.source = GrainSource::Lattice;
  s.grains.count = 60;
  s.grains.band_height = 3e-4;
  s.time.h = 1e-5;
  s.time.end = 1e-4;
  return s;
}

TEST(Snapshot, RoundTripInIdOrder) {
  TempDir dir("snapshot");
  World w = makeWorld(smallDryScene(), generateGrains(smallDryScene()));
  for (int k = 0; k < 5; ++k) step(w);
  // Scramble the array order: the snapshot must still list grains by id.
  std::vector<uint32_t> order(w.grains.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = static_cast<uint32_t>(order.size() - 1 - k);
  w.grains.permute(order);
  const SnapshotRecord rec = writeSnapshot(dir.path, 7, w);
  EXPECT_EQ(rec.file, "snap_000007.h5");
  EXPECT_TRUE(fs::exists(dir.path / "snap_000007.xmf"));
  const Snapshot s = readSnapshot(dir.path / rec.file);
  EXPECT_EQ(s.t, w.t);
  EXPECT_EQ(s.step, 5);
  EXPECT_FALSE(s.has_fields);  // dry: no /fields group
  ASSERT_EQ(s.x.size(), w.grains.size());
  for (std::size_t k = 0; k < s.x.size(); ++k) {
    const std::size_t i = w.grains.size() - 1 - k;  // grain with id k sits at array index n-1-k
    ASSERT_EQ(s.id[k], k);
    EXPECT_EQ(s.x[k], w.grains.x[i].x);
    EXPECT_EQ(s.y[k], w.grains.x[i].y);
    EXPECT_EQ(s.vx[k], w.grains.v[i].x);
    EXPECT_EQ(s.vy[k], w.grains.v[i].y);
    EXPECT_EQ(s.r[k], w.grains.radius[i]);
    EXPECT_EQ(s.label[k], w.grains.label[i]);
  }
  const SnapshotRecord recs[] = {rec, rec};
  writeSnapshotSeries(dir.path, recs);
  std::ifstream in(dir.path / "series.xmf");
  std::stringstream xml;
  xml << in.rdbuf();
  EXPECT_NE(xml.str().find("CollectionType=\"Temporal\""), std::string::npos);
}

// A distributed run's snapshot: two "ranks" write their grains (each array holding its own grains
// first, then ghosts that must not be written) and a third none, the index maps them; both readers see the
// one-process snapshot of the same state, column for column and field for field, in id order.
TEST(Snapshot, PartsReadAsTheOneProcessSnapshot) {
  TempDir dir("snapshot-parts");
  Scene scene = smallDryScene();
  scene.gas.enabled = true;
  World w = makeWorld(scene, generateGrains(scene));
  for (int k = 0; k < 5; ++k) step(w);
  const SnapshotRecord whole = writeSnapshot(dir.path, 0, w);
  const std::size_t n = w.grains.size();
  std::vector<uint64_t> sizes;
  for (int q = 0; q < 2; ++q) {
    // Rank q owns the grains on its side of the middle, stored in reverse id order; then all others as ghosts.
    auto mine = [&](std::size_t k) { return (w.grains.x[k].x < 0.5 * scene.cell.width) == (q == 0); };
    std::vector<uint32_t> order;
    for (std::size_t k = n; k-- > 0;)
      if (mine(k)) order.push_back(static_cast<uint32_t>(k));
    sizes.push_back(order.size());
    for (std::size_t k = n; k-- > 0;)
      if (!mine(k)) order.push_back(static_cast<uint32_t>(k));
    World rank;
    rank.scene = w.scene;
    rank.t = w.t;
    rank.step = w.step;
    rank.grains = w.grains;
    rank.grains.permute(order);
    writeSnapshotPart(dir.path, 1, q, rank, sizes.back());
  }
  ASSERT_GT(sizes[0], 0u);
  ASSERT_GT(sizes[1], 0u);
  {  // a third rank that owns no grain at the moment: an empty part, mapped by nothing
    World none;
    none.scene = w.scene;
    writeSnapshotPart(dir.path, 1, 2, none, 0);
    sizes.push_back(0);
  }
  const SnapshotRecord rec = writeSnapshotIndex(dir.path, 1, w, sizes);
  EXPECT_EQ(rec.n_grains, n);
  EXPECT_TRUE(fs::exists(dir.path / "parts" / "snap_000001.r00001.h5"));
  const Snapshot a = readSnapshot(dir.path / whole.file), b = readSnapshot(dir.path / rec.file);
  EXPECT_EQ(b.id, a.id);
  EXPECT_EQ(b.x, a.x);
  EXPECT_EQ(b.y, a.y);
  EXPECT_EQ(b.vx, a.vx);
  EXPECT_EQ(b.vy, a.vy);
  EXPECT_EQ(b.r, a.r);
  EXPECT_EQ(b.label, a.label);
  ASSERT_TRUE(b.has_fields);
  EXPECT_EQ(b.p, a.p);
  EXPECT_EQ(b.rho2, a.rho2);
  const analysis::Snapshot c = analysis::readSnapshot(dir.path / whole.file), d = analysis::readSnapshot(dir.path / rec.file);
  EXPECT_EQ(d.grains.id, c.grains.id);
  EXPECT_EQ(d.grains.x, c.grains.x);
  EXPECT_EQ(d.grains.vy, c.grains.vy);
  EXPECT_EQ(d.fields.p.v, c.fields.p.v);

  // A part that is not there is an error naming it, not fill values.
  fs::rename(dir.path / "parts" / "snap_000001.r00001.h5", dir.path / "elsewhere.h5");
  for (auto read : {+[](const fs::path &f) { readSnapshot(f); }, +[](const fs::path &f) { analysis::readSnapshot(f); }}) {
    try {
      read(dir.path / rec.file);
      ADD_FAILURE() << "a snapshot with a missing part was read";
    } catch (const std::runtime_error &e) {
      EXPECT_NE(std::string(e.what()).find("parts/snap_000001.r00001.h5"), std::string::npos) << e.what();
    }
  }
  fs::rename(dir.path / "elsewhere.h5", dir.path / "parts" / "snap_000001.r00001.h5");

  // The same snapshot number written again over fewer parts (a resume on fewer ranks) leaves none of the old behind.
  const uint64_t one[] = {n};
  World all;
  all.scene = w.scene;
  all.grains = w.grains;
  writeSnapshotPart(dir.path, 1, 0, all, n);
  writeSnapshotIndex(dir.path, 1, w, one);
  EXPECT_FALSE(fs::exists(dir.path / "parts" / "snap_000001.r00001.h5"));
  EXPECT_FALSE(fs::exists(dir.path / "parts" / "snap_000001.r00002.h5"));
  EXPECT_EQ(readSnapshot(dir.path / rec.file).id, a.id);
}

TEST(PngFrame, DiscCoverageMatchesArea) {
  // One disc of radius 10.3 px in a 100 x 100 px frame: the ink sums to pi R^2 within 1 %.
  Grains g;
  const CellBox box{1e-3, 1e-3};
  const double px = box.width / 100, R = 10.3;
  g.add({40.3 * px, 55.7 * px}, R * px);
  const Image img = renderGrains(g, box, 100, ColourBy::None);
  ASSERT_EQ(img.width, 100);
  ASSERT_EQ(img.height, 100);
  double ink = 0;
  for (int k = 0; k < img.width * img.height; ++k) ink += 1.0 - img.rgb[3 * k] / 255.0;
  EXPECT_NEAR(ink, std::numbers::pi * R * R, 0.01 * std::numbers::pi * R * R);
  // Centre black, far corner white, an edge pixel grey (anti-aliased).
  auto at = [&](int x, int y_up) { return img.rgb[3 * ((img.height - 1 - y_up) * img.width + x)]; };
  EXPECT_EQ(at(40, 55), 0);
  EXPECT_EQ(at(99, 0), 255);
  int grey = 0;
  for (int k = 0; k < img.width * img.height; ++k) grey += img.rgb[3 * k] > 10 && img.rgb[3 * k] < 245;
  EXPECT_GT(grey, 20);
}

TEST(PngFrame, ColourByLabelAndWriteRead) {
  TempDir dir("png");
  Grains g;
  const CellBox box{1e-3, 2e-3};
  g.add({0.25e-3, 0.5e-3}, 0.2e-3, {}, 0);
  g.add({0.75e-3, 1.5e-3}, 0.2e-3, {}, 1);
  const Image img = renderGrains(g, box, 50, ColourBy::Label);
  EXPECT_EQ(img.height, 100);  // follows the cell's aspect
  writePng(dir.path / "f.png", img);
  const Image back = readPng(dir.path / "f.png");
  ASSERT_EQ(back.width, 50);
  ASSERT_EQ(back.height, 100);
  EXPECT_EQ(back.rgb, img.rgb);
  auto rgb = [&](int x, int y_up) {
    const int k = 3 * ((img.height - 1 - y_up) * img.width + x);
    return std::array<int, 3>{img.rgb[k], img.rgb[k + 1], img.rgb[k + 2]};
  };
  EXPECT_NE(rgb(12, 25), rgb(37, 75));           // two labels, two colours
  EXPECT_NE(rgb(12, 25), (std::array<int, 3>{0, 0, 0}));
}

// A distributed run's frame: each rank draws its grains as a layer of the columns they reach, and
// the layers drawn over each other in rank order give the frame that draws the same grains in the
// same order at once, to the float rounding of the composition (at most 1 of 255 per channel).
TEST(PngFrame, LayersDrawnOverEachOtherAreOneDrawing) {
  Scene scene = smallDryScene();
  scene.grains.count = 140;
  scene.grains.band_height = 2e-3;
  Grains g = generateGrains(scene);
  for (std::size_t i = 0; i < g.size(); ++i) {
    g.label[i] = static_cast<int32_t>(i % 3);
    g.radius[i] *= 1.6;  // discs of different colours overlap, also across the split: the order shows
  }
  const int width = 120;
  std::vector<uint32_t> left, right;
  for (uint32_t i = 0; i < g.size(); ++i) (g.x[i].x < 0.5 * scene.cell.width ? left : right).push_back(i);
  ASSERT_FALSE(left.empty());
  ASSERT_FALSE(right.empty());
  for (ColourBy by : {ColourBy::None, ColourBy::Label, ColourBy::Velocity}) {
    const double vmax = largestSpeed(g, g.size());
    FrameLayer frame = emptyLayer(scene.cell, width);
    const FrameLayer a = renderLayer(g, left, scene.cell, width, by, vmax), b = renderLayer(g, right, scene.cell, width, by, vmax);
    EXPECT_LT(a.x1 - a.x0, 0.6 * width);  // a strip's layer holds about its strip's columns
    EXPECT_LT(b.x1 - b.x0, 0.6 * width);
    drawOver(frame, a);
    drawOver(frame, b);
    const Image layered = onWhite(frame);
    std::vector<uint32_t> order = left;
    order.insert(order.end(), right.begin(), right.end());
    Grains in_order = g;
    in_order.permute(order);
    const Image once = renderGrains(in_order, scene.cell, width, by);
    ASSERT_EQ(layered.rgb.size(), once.rgb.size());
    int worst = 0, dark = 0;
    for (std::size_t k = 0; k < once.rgb.size(); ++k) {
      worst = std::max(worst, std::abs(int(layered.rgb[k]) - int(once.rgb[k])));
      dark += once.rgb[k] < 128;
    }
    EXPECT_LE(worst, 1) << "colour mode " << static_cast<int>(by);
    EXPECT_GT(dark, 100);  // grains were drawn
  }
}

TEST(OutputPlan, WholeStepsAndExtraTimes) {
  Scene s;
  s.time.h = 1e-5;
  s.time.end = 0.05;
  s.output.series_interval = 1e-3;
  s.output.snapshot_interval = 0.01;
  s.output.snapshot_times = {0.02, 0.005, 0.07};
  s.output.frame_interval = 0;
  const OutputPlan p = OutputPlan::fromScene(s);
  EXPECT_EQ(p.end_step, 5000);
  EXPECT_EQ(p.series_every, 100);
  EXPECT_EQ(p.snapshot_every, 1000);
  EXPECT_EQ(p.snapshot_steps, (std::vector<int64_t>{500, 2000}));  // 0.07 s is after the end
  EXPECT_TRUE(p.snapshotDue(500));
  EXPECT_TRUE(p.snapshotDue(3000));
  EXPECT_FALSE(p.snapshotDue(2500));
  EXPECT_FALSE(p.framesOn());
}

TEST(AtomicFile, FailedWriteLeavesTargetUntouched) {
  TempDir dir("atomic");
  const fs::path f = dir.path / "a.txt";
  writeTextAtomically(f, "old\n");
  EXPECT_THROW(writeAtomically(f,
                               [](const fs::path &tmp) {
                                 std::ofstream(tmp) << "half";
                                 throw std::runtime_error("disk full");
                               }),
               std::runtime_error);
  std::ifstream in(f);
  std::string s;
  std::getline(in, s);
  EXPECT_EQ(s, "old");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir.path), fs::directory_iterator()), 1);  // no temp left
}

// A write killed between the temporary file and the rename leaves "NAME.tmp.PID"; --resume removes
// those and nothing else.
TEST(AtomicFile, LeftoversOfKilledWritesAreRemovedAndNothingElse) {
  TempDir dir("leftovers");
  const std::vector<std::string> keep = {"frame_000001.png", "x.tmp", "x.tmp.", "x.tmp.12a", "tmp.42.png"};
  const std::vector<std::string> gone = {"frame_000001.png.tmp.17120", "checkpoint.prev.tmp.7"};
  for (const auto &n : keep) std::ofstream(dir.path / n) << "k";
  for (const auto &n : gone) std::ofstream(dir.path / n) << "g";
  EXPECT_EQ(removeAtomicLeftovers(dir.path), static_cast<int>(gone.size()));
  for (const auto &n : keep) EXPECT_TRUE(fs::exists(dir.path / n)) << n;
  for (const auto &n : gone) EXPECT_FALSE(fs::exists(dir.path / n)) << n;
  EXPECT_EQ(removeAtomicLeftovers(dir.path / "missing"), 0);
}

TEST(RunDir, Rules) {
  TempDir dir("rundir");
  const fs::path run = dir.path / "run";
  EXPECT_NO_THROW(checkRunDirectory(run, false));  // absent
  fs::create_directories(run);
  EXPECT_NO_THROW(checkRunDirectory(run, false));  // empty
  std::ofstream(run / "notes.txt") << "mine\n";
  EXPECT_THROW(checkRunDirectory(run, false), RunDirError);
  EXPECT_THROW(checkRunDirectory(run, true), RunDirError);  // not a run directory: --force refuses too
  std::ofstream(run / "scene.toml") << "name = \"x\"\n";
  fs::create_directories(run / "snapshots");
  std::ofstream(run / "snapshots" / "snap_000000.h5") << "x";
  EXPECT_THROW(checkRunDirectory(run, false), RunDirError);
  EXPECT_NO_THROW(checkRunDirectory(run, true));
  prepareRunDirectory(run, true);
  EXPECT_FALSE(fs::exists(run / "scene.toml"));
  EXPECT_FALSE(fs::exists(run / "snapshots"));
  EXPECT_TRUE(fs::exists(run / "notes.txt"));  // only gasgrain's outputs are removed
  std::ofstream(dir.path / "file") << "x";
  EXPECT_THROW(checkRunDirectory(dir.path / "file", true), RunDirError);
}

TEST(RunDriver, WritesPlannedOutputsAndSummary) {
  TempDir dir("driver");
  Scene s = smallDryScene();
  s.output.series_interval = 2e-5;  // every 2 steps
  s.output.snapshot_interval = 5e-5;
  s.output.frame_interval = 0;
  s.output.frame_width = 64;
  const fs::path run = dir.path / "run";
  prepareRunDirectory(run, false);
  std::ostringstream log;
  RunOptions opts;
  opts.log = &log;
  RunDriver d(makeWorld(s, generateGrains(s)), run, opts);
  const RunSummary sum = d.run();
  EXPECT_EQ(sum.end, RunEnd::Completed);
  EXPECT_EQ(sum.steps, 10);
  EXPECT_EQ(sum.series_rows, 6u);  // steps 0, 2, 4, 6, 8, 10
  EXPECT_EQ(sum.snapshots, 3u);    // steps 0, 5, 10
  EXPECT_EQ(sum.frames, 0u);
  EXPECT_FALSE(fs::exists(run / "frames"));
  EXPECT_TRUE(fs::exists(run / "scene.toml"));
  EXPECT_NE(log.str().find("completed at t = 0.0001 s (step 10)"), std::string::npos) << log.str();
  EXPECT_NE(log.str().find("contact_solve"), std::string::npos) << log.str();
}

}  // namespace
}  // namespace gg
