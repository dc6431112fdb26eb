// The gasgrain CLI as a user runs it (GASGRAIN_CLI): a tiny run writes every output; bad input exits
// 2 and writes nothing; an existing directory is refused without --force; scenes and pack work.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "io/packing_file.hpp"
#include "io/png_frame.hpp"
#include "io/scene_file.hpp"
#include "io/series.hpp"
#include "io/snapshot.hpp"
#include "tests/test_support.hpp"

namespace gg {
namespace {

namespace fs = std::filesystem;

using gg::testing_support::TempDir;
using gg::testing_support::slurp;
using gg::testing_support::gasgrain;
using gg::testing_support::q;
using Result = gg::testing_support::CliResult;

const char *kTiny = " --set grains.count=50 --set time.end=0.002 --set output.snapshot_interval=0.001"
                    " --set output.frame_interval=0.001 --threads 2 ";

TEST(Cli, TinyRunWritesEveryOutput) {
  TempDir tmp("tiny");
  const fs::path run = tmp.path / "run";
  const Result r = gasgrain("run dry-small --out " + q(run) + kTiny, tmp);
  ASSERT_EQ(r.rc, 0) << r.err;
  // The resolved scene reads back as the scene that ran.
  const Scene s = loadScene((run / "scene.toml").string());
  EXPECT_EQ(s.grains.count, 50u);
  EXPECT_EQ(s.time.end, 0.002);
  // series.csv: the documented header, then one row per 1 ms (t = 0, 1, 2 ms).
  const std::string csv = slurp(run / "series.csv");
  ASSERT_EQ(csv.rfind(seriesHeader(false), 0), 0u) << csv;
  EXPECT_NE(csv.find("\nt,step,n_grains,n_contacts,sweeps,residual,kinetic_energy,mean_vy,max_overlap,contact_error_max,contact_error_rms,contact_error_rel_l2\n"), std::string::npos);
  std::istringstream rows(csv.substr(seriesHeader(false).size()));
  int n = 0;
  for (std::string l; std::getline(rows, l); ++n) EXPECT_EQ(std::count(l.begin(), l.end(), ','), 11) << l;
  EXPECT_EQ(n, 3);
  // Snapshots at 0, 1, 2 ms with every grain; XDMF beside them; frames of the documented width.
  const Snapshot snap = readSnapshot(run / "snapshots" / "snap_000002.h5");
  EXPECT_EQ(snap.x.size(), 50u);
  EXPECT_EQ(snap.step, 100);
  EXPECT_TRUE(fs::exists(run / "snapshots" / "snap_000000.xmf"));
  EXPECT_TRUE(fs::exists(run / "snapshots" / "series.xmf"));
  const Image frame = readPng(run / "frames" / "frame_000000.png");
  EXPECT_EQ(frame.width, 600);
  EXPECT_TRUE(fs::exists(run / "frames" / "frame_000002.png"));
  // The summary on stderr.
  EXPECT_NE(r.err.find("completed at t = 0.002 s (step 100)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("sweep cap"), std::string::npos) << r.err;
}

// Adaptive relaxation says what it did: w on the progress lines, the range and moves in the summary;
// without it neither appears.
TEST(Cli, AdaptiveRelaxationIsReported) {
  TempDir tmp("adaptive");
  const Result on = gasgrain("run dry-small --out " + q(tmp.path / "on") + kTiny +
                                 " --set contacts.adaptive_relaxation=true --set output.progress_interval=1e-9",
                             tmp);
  ASSERT_EQ(on.rc, 0) << on.err;
  EXPECT_NE(on.err.find(" (w 1.8)  ETA"), std::string::npos) << on.err;
  EXPECT_NE(on.err.find("adaptive relaxation: w "), std::string::npos) << on.err;
  EXPECT_NE(on.err.find(" moves\n"), std::string::npos) << on.err;
  const Result off = gasgrain("run dry-small --out " + q(tmp.path / "off") + kTiny, tmp);
  ASSERT_EQ(off.rc, 0) << off.err;
  EXPECT_EQ(off.err.find("adaptive relaxation"), std::string::npos) << off.err;
  EXPECT_EQ(off.err.find("(w "), std::string::npos) << off.err;
}

// Bad input: exit code 2, one error line naming the field, and the output directory never created.
void expectRefused(const std::string &args, const std::string &field, const TempDir &tmp) {
  const fs::path run = tmp.path / "bad_run";
  const Result r = gasgrain("run --out " + q(run) + " " + args, tmp);
  EXPECT_EQ(r.rc, 2) << args << "\n" << r.err;
  EXPECT_FALSE(fs::exists(run)) << args;
  EXPECT_NE(r.err.find(field), std::string::npos) << args << "\n" << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

TEST(Cli, BadInputExits2AndWritesNothing) {
  TempDir tmp("bad");
  expectRefused("--set grains.cuont=50", "grains.cuont", tmp);
  expectRefused("--set contacts.restitution=nan", "contacts.restitution", tmp);
  expectRefused("--set time.h=-1e-5", "time.h", tmp);
  expectRefused("no-such-scene", "no-such-scene", tmp);
  expectRefused("--until 0", "--until", tmp);
  {
    std::ofstream(tmp.path / "syntax.toml") << "[grains\ncount = 3\n";
  }
  expectRefused(q(tmp.path / "syntax.toml"), "syntax.toml", tmp);
  // A packing file with a grain outside the cell.
  Packing p;
  p.grains.add({1e-3, 1e-3}, 70e-6);
  p.grains.add({0.01399, 5e-3}, 70e-6);  // the cell is 14 mm wide: sticks out by 60 um
  p.meta.count = 2;
  savePacking(tmp.path / "outside.h5", p);
  expectRefused("--set grains.source=packing --set grains.packing_file=" + q(tmp.path / "outside.h5"), "grain[1]", tmp);
  expectRefused("--set grains.source=packing --set grains.packing_file=" + q(tmp.path / "missing.h5"),
                "grains.packing_file", tmp);
  // Usage errors are bad input too.
  const Result u = gasgrain("run --out " + q(tmp.path / "bad_run") + " --no-such-option", tmp);
  EXPECT_EQ(u.rc, 2);
  EXPECT_FALSE(fs::exists(tmp.path / "bad_run"));
}

TEST(Cli, ExistingDirectoryNeedsForce) {
  TempDir tmp("force");
  const fs::path run = tmp.path / "run";
  fs::create_directories(run);
  std::ofstream(run / "keep.txt") << "precious\n";
  Result r = gasgrain("run dry-small --out " + q(run) + kTiny, tmp);
  EXPECT_EQ(r.rc, 2) << r.err;
  EXPECT_NE(r.err.find("--force"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(run / "series.csv"));
  r = gasgrain("run dry-small --out " + q(run) + kTiny + " --force", tmp);  // not a run directory: still refused
  EXPECT_EQ(r.rc, 2) << r.err;
  fs::remove(run / "keep.txt");
  ASSERT_EQ(gasgrain("run dry-small --out " + q(run) + kTiny + " --quiet", tmp).rc, 0);
  EXPECT_EQ(gasgrain("run dry-small --out " + q(run) + kTiny, tmp).rc, 2);  // a finished run is not overwritten
  r = gasgrain("run dry-small --out " + q(run) + kTiny + " --force --quiet --set output.snapshot_interval=0", tmp);
  EXPECT_EQ(r.rc, 0) << r.err;
  EXPECT_TRUE(r.err.empty()) << r.err;  // --quiet
  // --force replaced the earlier run's outputs: the snapshots of the first run are gone.
  EXPECT_FALSE(fs::exists(run / "snapshots"));
}

TEST(Cli, StopOnCapStopsCleanlyWithExit3) {
  TempDir tmp("cap");
  const fs::path run = tmp.path / "run";
  const Result r = gasgrain("run pile --out " + q(run) +
                                " --set grains.count=200 --set time.end=0.01 --set contacts.max_sweeps=1"
                                " --set contacts.stop_on_cap=true --set output.frame_interval=0 --set output.snapshot_interval=0.005",
                            tmp);
  EXPECT_EQ(r.rc, 3) << r.err;
  EXPECT_NE(r.err.find("warning: contact solve hit the sweep cap at step"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("stop_on_cap"), std::string::npos) << r.err;
  // Outputs of the stopping step were written: the last series row is that step.
  const std::string csv = slurp(run / "series.csv");
  EXPECT_GE(std::count(csv.begin(), csv.end(), '\n'), 11);
  EXPECT_TRUE(fs::exists(run / "snapshots" / "snap_000001.h5"));
}

TEST(Cli, ScenesListAndPrint) {
  TempDir tmp("scenes");
  Result r = gasgrain("scenes", tmp);
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.out.find("dry-small"), std::string::npos);
  r = gasgrain("scenes dry-small", tmp);
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_EQ(r.out, std::string(builtinSceneText("dry-small")));
  r = gasgrain("scenes dry-small --resolved --set grains.count=7", tmp);
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_EQ(parseScene(r.out, "resolved").grains.count, 7u);
  EXPECT_EQ(gasgrain("scenes no-such-scene", tmp).rc, 2);
}

TEST(Cli, HelpExplainsArguments) {
  TempDir tmp("help");
  for (const char *sub : {"run", "scenes", "pack"}) {
    const Result r = gasgrain(std::string(sub) + " --help", tmp);
    EXPECT_EQ(r.rc, 0) << sub;
    EXPECT_NE(r.out.find("Example"), std::string::npos) << sub << ":\n" << r.out;
  }
  const Result r = gasgrain("run --help", tmp);
  EXPECT_NE(r.out.find("(s)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--set"), std::string::npos);
  EXPECT_NE(r.out.find("--threads"), std::string::npos);
}

TEST(Cli, PackMakesALoadablePacking) {
  TempDir tmp("pack");
  {
    std::ofstream(tmp.path / "tiny-pack.toml") << "name = \"tiny-pack\"\n"
                                                  "[cell]\nwidth = 0.002\nheight = 0.002\n"
                                                  "[grains]\nsource = \"lattice\"\ncount = 40\nlattice_spacing = 1.02\n"
                                                  "[rain]\nrest_speed = 1.0\nmax_time = 0.01\n"
                                                  "[time]\nh = 1e-5\nend = 0.01\n";
  }
  const fs::path out = tmp.path / "out" / "tiny.h5";
  Result r = gasgrain("pack " + q(tmp.path / "tiny-pack.toml") + " --out " + q(out) + " --threads 1", tmp);
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.out.find("packing fraction:"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("column height:"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("wall time:"), std::string::npos) << r.out;
  const Packing p = loadPacking(out);
  EXPECT_EQ(p.grains.size(), 40u);
  EXPECT_EQ(p.meta.source_scene, "tiny-pack");
  EXPECT_GT(p.meta.packing_fraction, 0.5);
  EXPECT_EQ(gasgrain("pack " + q(tmp.path / "tiny-pack.toml") + " --out " + q(out), tmp).rc, 2);  // exists
  // A run from that packing.
  r = gasgrain("run " + q(tmp.path / "tiny-pack.toml") + " --out " + q(tmp.path / "run") +
                   " --quiet --set time.end=1e-4 --set grains.source=packing --set grains.packing_file=" + q(out),
               tmp);
  EXPECT_EQ(r.rc, 0) << r.err;
}

}  // namespace
}  // namespace gg
