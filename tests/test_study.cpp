// `gasgrain study` as a user runs it (GASGRAIN_CLI): --dry-run lists the member runs and writes
// nothing; bad input exits 2 and writes nothing; a tiny solver study (two members, a lattice instead
// of the packing, 0.5 ms) runs, writes run_summary.json and its table, is refused on a plain rerun,
// skips its complete members with --resume and continues them from their checkpoints when --until
// grows; a tiny accuracy study analyses its runs.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include "tests/test_support.hpp"

namespace {

namespace fs = std::filesystem;

using gg::testing_support::TempDir;
using gg::testing_support::slurp;
using gg::testing_support::gasgrain;
using gg::testing_support::q;
using Result = gg::testing_support::CliResult;

int count(const std::string &s, const std::string &what) {
  int n = 0;
  for (auto at = s.find(what); at != std::string::npos; at = s.find(what, at + what.size())) ++n;
  return n;
}

// A tiny gas scene in place of flip-small's packing: 200 grains on a lattice at the bottom of the
// same cell, so that the test needs no packing (none is made: the packing cache stays empty).
const char *kTinyScene = " --set grains.source=lattice --set grains.count=200 --threads 2 --no-plots ";

TEST(Study, DryRunListsTheMembersAndWritesNothing) {
  TempDir tmp("dry");
  const fs::path dir = tmp.path / "solvers";
  Result r = gasgrain("study solvers --dry-run --out " + q(dir), tmp);
  ASSERT_EQ(r.rc, 0) << r.err;
  for (const char *want : {"reference", "contact-sequential", "contact-coloured-1w", "contact-coloured-2w", "contact-strip",
                           "contact-jacobi", "contact-apgd", "--set contacts.solver=jacobi", "--set contacts.solver=apgd",
                           "17 runs for 18 table rows", "contact-banded", "--set contacts.solver=banded", "relax-1.0", "relax-1.5", "pressure-cholmod-supernodal", "pressure-umfpack", "pressure-cg ",
                           "pressure-cg-lagged-1 ", "pressure-cg-lagged-5", "pressure-cg-lagged-20", "--set gas.lag=20",
                           "--set contacts.solver=strip", "--set contacts.relaxation=1.5", "--set gas.supernodal=true",
                           "flip-small", "to t = 0.01 s", "(1000 steps)", "[to run]"})
    EXPECT_NE(r.out.find(want), std::string::npos) << want << "\n" << r.out;
  // Each run line says the equivalent `gasgrain run` command.
  EXPECT_NE(r.out.find("= gasgrain run flip-small --out " + (dir / "contact-strip").string()), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir));
  EXPECT_FALSE(fs::exists(tmp.path / "cache"));

  // The accuracy study: every knob's settings; rows with the baseline's settings share its run.
  r = gasgrain("study accuracy --dry-run --out " + q(tmp.path / "acc"), tmp);
  ASSERT_EQ(r.rc, 0) << r.err;
  for (const char *want : {"contact-tol-1e-2", "contact-tol-1e-6", "dt-2e-5", "dt-5e-6", "dt-2.5e-6", "grid-20", "grid-80",
                           "pressure-tol-1e-4", "pressure-tol-1e-10", "--set time.h=2.5e-06", "--set gas.nodes_across=80",
                           "--set gas.solver=cg --set gas.tolerance=1e-08", "to t = 0.05 s",
                           "row contact tolerance / tol 1e-4 is the run baseline", "row time step / h = 1e-5 s is the run baseline",
                           "row grid / 40 nodes across is the run baseline"})
    EXPECT_NE(r.out.find(want), std::string::npos) << want << "\n" << r.out;
  EXPECT_EQ(count(r.out, "= gasgrain run"), 15) << r.out;  // 18 rows, 15 runs
  EXPECT_FALSE(fs::exists(tmp.path / "acc"));

  // The physics studies: scenes and overrides, small and full.
  r = gasgrain("study restitution --small --dry-run --out " + q(tmp.path / "e"), tmp);
  ASSERT_EQ(r.rc, 0) << r.err;
  for (const char *want : {"e-1.0", "e-0.95", "e-0.8", "e-0.5", "e-0.2", "e-0.05", "flip-small-long",
                           "--set contacts.restitution=0.05", "to t = 0.15 s"})
    EXPECT_NE(r.out.find(want), std::string::npos) << want << "\n" << r.out;
  r = gasgrain("study restitution --dry-run --out " + q(tmp.path / "e-full"), tmp);
  ASSERT_EQ(r.rc, 0) << r.err;
  for (const char *want : {"flip ", "--set contacts.restitution=1.0", "to t = 0.25 s"})
    EXPECT_NE(r.out.find(want), std::string::npos) << want << "\n" << r.out;
  r = gasgrain("study interfaces --dry-run", tmp);
  ASSERT_EQ(r.rc, 0) << r.err;
  for (const char *want : {"flip-a", "flip-b", "studies/interfaces/C", "to t = 0.7 s"})
    EXPECT_NE(r.out.find(want), std::string::npos) << want << "\n" << r.out;
  for (const char *study : {"main", "density", "bands"}) {
    r = gasgrain(std::string("study ") + study + " --small --dry-run", tmp);
    EXPECT_EQ(r.rc, 0) << study << ": " << r.err;
    // The small comparison studies end at the small main run's breakthrough, the main run at 0.3 s.
    const std::string end = std::string(study) == "main" ? "to t = 0.3 s" : "to t = 0.15 s";
    EXPECT_NE(r.out.find(end), std::string::npos) << study << ": " << r.out;
  }
  EXPECT_FALSE(fs::exists("studies/interfaces"));
}

TEST(Study, BadInputExitsTwoAndWritesNothing) {
  TempDir tmp("bad");
  const fs::path dir = tmp.path / "s";
  Result r = gasgrain("study nonsense --out " + q(dir), tmp);
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("no such study"), std::string::npos) << r.err;
  r = gasgrain("study solvers --only reference,nope --out " + q(dir), tmp);
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("--only nope"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("contact-strip"), std::string::npos) << r.err;  // the valid names are listed
  r = gasgrain("study solvers --set contacts.nonsense=1 --out " + q(dir), tmp);
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("contacts.nonsense"), std::string::npos) << r.err;
  r = gasgrain("study solvers --until -1 --out " + q(dir), tmp);
  EXPECT_EQ(r.rc, 2);
  r = gasgrain("study solvers --resume --out " + q(dir), tmp);
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("no study to continue"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir));
  // A directory that is not a study is refused.
  fs::create_directories(dir);
  std::ofstream(dir / "notes.txt") << "mine\n";
  r = gasgrain("study solvers --out " + q(dir) + kTinyScene, tmp);
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("not a study directory"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "study.json"));
}

TEST(Study, TinySolverStudyRunsSkipsCompleteMembersAndWritesItsTable) {
  TempDir tmp("solvers");
  const fs::path dir = tmp.path / "s";
  const std::string args = "study solvers --out " + q(dir) + " --until 0.0005 --only reference,contact-sequential" + kTinyScene;
  Result r = gasgrain(args, tmp);
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.err.find("[1/2] reference: running"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("[2/2] contact-sequential: running"), std::string::npos) << r.err;
  for (const char *m : {"reference", "contact-sequential"}) {
    const std::string s = slurp(dir / m / "run_summary.json");
    EXPECT_NE(s.find("\"completed\": true"), std::string::npos) << m << ": " << s;
    EXPECT_NE(s.find("\"steps\": 50,"), std::string::npos) << m << ": " << s;  // 0.5 ms at h = 1e-5 s
    EXPECT_NE(s.find("\"contact_solve\":"), std::string::npos) << s;
    EXPECT_TRUE(fs::exists(dir / m / "series.csv"));
    EXPECT_TRUE(fs::exists(dir / m / "checkpoints" / "checkpoint.bin"));
  }
  EXPECT_NE(slurp(dir / "reference" / "scene.toml").find("tolerance = 1e-07"), std::string::npos);
  EXPECT_NE(slurp(dir / "study.json").find("\"study\": \"solvers\""), std::string::npos);

  // The table: a header, the two rows; the reference's differences from itself are 0.
  const std::string csv = slurp(dir / "table.csv");
  ASSERT_NE(csv.find("group,label,dir,status,threads,steps,wall_s,cpu_s,step_ms,"), std::string::npos) << csv;
  EXPECT_NE(csv.find("d_p_bottom_max"), std::string::npos);
  EXPECT_NE(csv.find("reference,\"sequential GS, tol 1e-7\",reference,complete,2,50,"), std::string::npos) << csv;
  EXPECT_NE(csv.find("contact solver,sequential GS,contact-sequential,complete,2,50,"), std::string::npos) << csv;
  const std::string md = slurp(dir / "table.md");
  EXPECT_NE(md.find("| group | label | dir | threads | wall_s | step_ms |"), std::string::npos) << md;
  EXPECT_NE(r.out.find("| contact solver | sequential GS | contact-sequential |"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("2 runs made, 0 skipped"), std::string::npos) << r.out;

  // A plain rerun is refused; --dry-run shows the state; --resume skips the complete runs.
  r = gasgrain(args, tmp);
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("add --resume"), std::string::npos) << r.err;
  r = gasgrain(args + " --dry-run", tmp);
  EXPECT_EQ(r.rc, 0) << r.err;
  EXPECT_EQ(count(r.out, "[complete]"), 2) << r.out;
  EXPECT_NE(r.out.find("0 steps to run"), std::string::npos) << r.out;
  const auto stamp = fs::last_write_time(dir / "reference" / "run_summary.json");
  fs::remove(dir / "table.csv");
  r = gasgrain("study solvers --resume --no-plots --out " + q(dir), tmp);  // the options come from study.json
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_EQ(count(r.err, "complete, skipped"), 2) << r.err;
  EXPECT_NE(r.out.find("0 runs made, 2 skipped"), std::string::npos) << r.out;
  EXPECT_EQ(fs::last_write_time(dir / "reference" / "run_summary.json"), stamp);
  EXPECT_TRUE(fs::exists(dir / "table.csv"));

  // A longer --until continues both runs from their checkpoints.
  r = gasgrain("study solvers --resume --until 0.0008 --no-plots --out " + q(dir), tmp);
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_EQ(count(r.err, "continuing"), 2) << r.err;
  const std::string s = slurp(dir / "contact-sequential" / "run_summary.json");
  EXPECT_NE(s.find("\"steps\": 80,"), std::string::npos) << s;
  EXPECT_NE(s.find("\"segments\": 2,"), std::string::npos) << s;
  EXPECT_NE(s.find("\"counted_steps\": 80,"), std::string::npos) << s;
  EXPECT_NE(slurp(dir / "table.csv").find("complete,2,80,"), std::string::npos);
  // A shorter one would need the runs to go back in time: refused.
  r = gasgrain("study solvers --resume --until 0.0003 --no-plots --out " + q(dir), tmp);
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("beyond this study's end time"), std::string::npos) << r.err;
}

TEST(Study, TinyAccuracyStudyAnalysesItsRuns) {
  TempDir tmp("accuracy");
  const fs::path dir = tmp.path / "a";
  Result r = gasgrain("study accuracy --out " + q(dir) + " --until 0.0005 --only reference,dt-2e-5" + kTinyScene, tmp);
  ASSERT_EQ(r.rc, 0) << r.err;
  for (const char *m : {"reference", "dt-2e-5"}) {
    EXPECT_TRUE(fs::exists(dir / m / "analysis" / "summary.json")) << m;
    EXPECT_TRUE(fs::exists(dir / m / "analysis" / "spectrum_moments.csv")) << m;
  }
  const std::string csv = slurp(dir / "table.csv");
  EXPECT_NE(csv.find("err_mean_k"), std::string::npos) << csv;
  // 0.5 ms: 400 steps of the reference's 1.25e-6 s, 25 of 2e-5 s.
  EXPECT_NE(csv.find("reference,complete,2,400,"), std::string::npos) << csv;
  EXPECT_NE(csv.find("dt-2e-5,complete,2,25,"), std::string::npos) << csv;
  // The time-step row has finite errors against the reference (common times every 1 ms: t = 0 and the end).
  const auto at = csv.find("time step,");
  ASSERT_NE(at, std::string::npos) << csv;
  const std::string row = csv.substr(at, csv.find('\n', at) - at);
  EXPECT_EQ(row.find(",nan,nan,nan,nan,"), std::string::npos) << row;
}

}  // namespace
