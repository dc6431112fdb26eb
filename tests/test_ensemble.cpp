// Ensembles of equivalent runs: grains.perturbation moves each initial grain by at most perturbation * d
// per coordinate, deterministically from its seed, for generated grains and placed packings; at 0 it
// changes no bit of a run. The `ensemble` study's plan (GASGRAIN_CLI): N members with distinct seeds,
// and bad --members values refused before anything is written.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <cmath>
#include <filesystem>
#include <random>
#include <set>
#include <string>

#include "engine/setup.hpp"
#include "engine/world.hpp"
#include "io/scene_file.hpp"
#include "tools/driver/initial_grains.hpp"
#include "tests/test_support.hpp"

namespace gg {
namespace {

namespace fs = std::filesystem;
using testing_support::TempDir;
using testing_support::gasgrain;
using testing_support::q;
using testing_support::slurp;

Scene latticeScene(double perturbation, uint64_t seed) {
  Scene s;
  s.name = "perturbed lattice";
  s.grains.source = GrainSource::Lattice;
  s.grains.count = 400;
  s.grains.perturbation = perturbation;
  s.grains.perturbation_seed = seed;
  return s;
}

// Largest |x' - x| / (perturbation d_i) over both coordinates of every grain.
double largestRelativeMove(const Grains &a, const Grains &b, double perturbation) {
  double worst = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const double bound = perturbation * 2 * a.radius[i];
    worst = std::max({worst, std::abs(b.x[i].x - a.x[i].x) / bound, std::abs(b.x[i].y - a.x[i].y) / bound});
  }
  return worst;
}

bool samePositions(const Grains &a, const Grains &b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (a.x[i].x != b.x[i].x || a.x[i].y != b.x[i].y) return false;
  return true;
}

TEST(Perturbation, MovesEveryGrainByAtMostItsBoundInEachCoordinate) {
  const double p = 1e-3;
  const Grains base = generateGrains(latticeScene(0, 1));
  const Grains moved = generateGrains(latticeScene(p, 1));
  ASSERT_EQ(base.size(), moved.size());
  // The bound, up to the rounding of x + dx (an ulp of a position ~1e-2 m is ~2e-18 m, 1e-11 of the bound).
  const double worst = largestRelativeMove(base, moved, p);
  EXPECT_LE(worst, 1 + 1e-9);
  EXPECT_GT(worst, 0.95);  // uniform over [-1, 1): 800 draws reach near the bound
  // Every grain moves, in both coordinates, and the radii and order stay.
  for (std::size_t i = 0; i < base.size(); ++i) {
    EXPECT_NE(base.x[i].x, moved.x[i].x) << i;
    EXPECT_NE(base.x[i].y, moved.x[i].y) << i;
    EXPECT_EQ(base.radius[i], moved.radius[i]) << i;
  }
  // At 1e-9 d the move is still resolved in double precision.
  const Grains tiny = generateGrains(latticeScene(1e-9, 1));
  EXPECT_LE(largestRelativeMove(base, tiny, 1e-9), 1 + 1e-3);
  EXPECT_FALSE(samePositions(base, tiny));
}

TEST(Perturbation, IsDeterministicAndDiffersBetweenSeeds) {
  const Grains a = generateGrains(latticeScene(1e-6, 3));
  const Grains b = generateGrains(latticeScene(1e-6, 3));
  const Grains c = generateGrains(latticeScene(1e-6, 4));
  EXPECT_TRUE(samePositions(a, b));
  EXPECT_FALSE(samePositions(a, c));
  std::size_t same = 0;
  for (std::size_t i = 0; i < a.size(); ++i) same += a.x[i].x == c.x[i].x;
  EXPECT_EQ(same, 0u);  // not a shifted copy: every grain's draw differs
  // The draws are fixed by the seed alone (mt19937_64's raw bits): the first grain's move is pinned.
  const Grains base = generateGrains(latticeScene(0, 3));
  const double d0 = 2 * base.radius[0];
  std::mt19937_64 rng(3);
  const double ax = static_cast<double>(rng() >> 11) * 0x1.0p-52 - 1.0;
  const double ay = static_cast<double>(rng() >> 11) * 0x1.0p-52 - 1.0;
  EXPECT_EQ(a.x[0].x, base.x[0].x + 1e-6 * d0 * ax);
  EXPECT_EQ(a.x[0].y, base.x[0].y + 1e-6 * d0 * ay);
}

TEST(Perturbation, AppliesToAPlacedPackingAfterItsTransform) {
  Scene s = latticeScene(0, 1);
  s.grains.source = GrainSource::Packing;
  s.grains.packing_file = "unused.h5";
  s.grains.transform = PackingTransform::Flip;
  Grains stored = generateGrains(latticeScene(0, 1));
  Grains flipped = stored, perturbed = stored;
  placePacking(flipped, s);
  s.grains.perturbation = 1e-4;
  placePacking(perturbed, s);
  const double worst = largestRelativeMove(flipped, perturbed, 1e-4);
  EXPECT_LE(worst, 1 + 1e-9);
  EXPECT_GT(worst, 0.9);
}

uint64_t hashAfterSteps(const Scene &s, int steps) {
  World w = makeWorld(s, generateGrains(s));
  for (int k = 0; k < steps; ++k) step(w);
  return stateHash(w);
}

TEST(Perturbation, ZeroChangesNoBitOfARun) {
  // The default scene against an explicit 0 with another seed: the seed is not even read.
  Scene base = latticeScene(0, 1);
  base.gas.enabled = true;
  base.gas.nodes_across = 16;
  Scene zero = base;
  zero.grains.perturbation_seed = 12345;
  const uint64_t h = hashAfterSteps(base, 20);
  EXPECT_EQ(hashAfterSteps(zero, 20), h);
  // ... while the smallest perturbation the study uses does reach the state.
  Scene on = base;
  on.grains.perturbation = 1e-9;
  EXPECT_NE(hashAfterSteps(on, 20), h);
}

// ---- ensembles over packings: grains.packing_seed ---------------------------------------------------

TEST(PackingSeed, DrawsAnotherPackingOfTheSameSceneCachedApart) {
  // hard-pack-small (600 grains, seconds) with grains.seed = 2 and 3: two packings of the same
  // distribution that differ, each made once into its own cache file and read back the same; 0 is
  // the scene's own packing. The cache is a temporary one.
  TempDir tmp("packing_seed");
  const std::string cache = (tmp.path / "cache").string();
  const char *old = std::getenv("GASGRAIN_CACHE");
  const std::string saved = old ? old : "";
  ::setenv("GASGRAIN_CACHE", cache.c_str(), 1);
  const std::string text =
      "name = \"ps\"\n[cell]\nwidth = 0.0042\nheight = 0.0056\n[grains]\nsource = \"packing\"\n"
      "packing_file = \"@hard-pack-small\"\nd_min = 126e-6\nd_max = 154e-6\n";
  auto grains = [&](int seed) {
    return initialGrains(parseScene(text + "packing_seed = " + std::to_string(seed) + "\n", "ps"), nullptr);
  };
  const Grains a = grains(2), b = grains(3), a2 = grains(2), own = grains(0);
  EXPECT_TRUE(std::filesystem::exists(tmp.path / "cache" / "packings" / "hard-pack-small-seed2.h5"));
  EXPECT_TRUE(std::filesystem::exists(tmp.path / "cache" / "packings" / "hard-pack-small-seed3.h5"));
  EXPECT_TRUE(std::filesystem::exists(tmp.path / "cache" / "packings" / "hard-pack-small.h5"));
  ASSERT_EQ(a.size(), 600u);
  ASSERT_EQ(b.size(), 600u);
  std::size_t moved = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a.x[i].x, a2.x[i].x);  // read back from its cache file bit for bit
    moved += a.x[i].x != b.x[i].x || a.x[i].y != b.x[i].y;
  }
  EXPECT_GT(moved, 500u);  // another draw, not a perturbation of the same packing
  bool same_as_own = true;
  for (std::size_t i = 0; i < a.size(); ++i) same_as_own = same_as_own && a.x[i].x == own.x[i].x;
  EXPECT_FALSE(same_as_own);
  // A packing file is one packing: a seed there is refused, as for generated grains.
  EXPECT_THROW(initialGrains(parseScene("name = \"p\"\n[grains]\nsource = \"packing\"\npacking_file = \"x.h5\"\n"
                                        "packing_seed = 2\n", "p"), nullptr),
               SceneError);
  EXPECT_THROW(initialGrains(parseScene("name = \"p\"\n[grains]\nsource = \"lattice\"\ncount = 10\npacking_seed = 2\n", "p"),
                            nullptr),
               SceneError);
  if (old) ::setenv("GASGRAIN_CACHE", saved.c_str(), 1); else ::unsetenv("GASGRAIN_CACHE");
}

// ---- the ensemble study's plan ---------------------------------------------------------------------

TEST(EnsembleStudy, PlanHasNMembersWithDistinctSeeds) {
  TempDir tmp("ensemble_plan");
  testing_support::CliResult r = gasgrain("study ensemble --small --members 3 --dry-run --out " + q(tmp.path / "e"), tmp);
  ASSERT_EQ(r.rc, 0) << r.err;
  for (const char *want : {"3 runs for 3 table rows", "flip-small-long", "to t = 0.3 s", "--set grains.perturbation=1e-09"})
    EXPECT_NE(r.out.find(want), std::string::npos) << want << "\n" << r.out;
  std::set<std::string> seeds;
  for (int k = 1; k <= 3; ++k) {
    const std::string dir = "m0" + std::to_string(k);
    EXPECT_NE(r.out.find("  " + dir + " "), std::string::npos) << dir << "\n" << r.out;
    const std::string seed = "--set grains.perturbation_seed=" + std::to_string(k) + " ";
    EXPECT_NE(r.out.find(seed), std::string::npos) << seed << "\n" << r.out;
    seeds.insert(seed);
  }
  EXPECT_EQ(seeds.size(), 3u);
  EXPECT_EQ(r.out.find("m04"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(tmp.path / "e"));

  // The default: 8 members; full size on flip to 0.7 s; --until ends them elsewhere.
  r = gasgrain("study ensemble --dry-run --out " + q(tmp.path / "f"), tmp);
  ASSERT_EQ(r.rc, 0) << r.err;
  for (const char *want : {"8 runs for 8 table rows", "m08", "flip ", "to t = 0.7 s", "perturbation_seed=8 "})
    EXPECT_NE(r.out.find(want), std::string::npos) << want << "\n" << r.out;
  r = gasgrain("study ensemble --small --members 2 --until 0.01 --dry-run --out " + q(tmp.path / "g"), tmp);
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.out.find("to t = 0.01 s"), std::string::npos) << r.out;
}

// Two members on a 200-grain lattice in place of the packing (no packing is made), 0.5 ms: the seeds
// reach the runs, and --resume keeps the stored --members.
TEST(EnsembleStudy, PackingPerturbationGivesEachMemberItsOwnPackingSeed) {
  TempDir tmp("ensemble_packings");
  testing_support::CliResult r =
      gasgrain("study ensemble --small --members 3 --perturb packing --dry-run --out " + q(tmp.path / "e"), tmp);
  ASSERT_EQ(r.rc, 0) << r.err;
  for (int k = 1; k <= 3; ++k) {
    const std::string seed = "--set grains.packing_seed=" + std::to_string(k) + " ";
    EXPECT_NE(r.out.find(seed), std::string::npos) << seed << "\n" << r.out;
  }
  EXPECT_EQ(r.out.find("grains.perturbation"), std::string::npos) << r.out;  // the positions are not moved
  EXPECT_NE(gasgrain("study ensemble --small --perturb grains --dry-run --out " + q(tmp.path / "f"), tmp).rc, 0);
}

TEST(EnsembleStudy, TinyEnsembleRunsDistinctMembersAndResumesWithItsMemberCount) {
  TempDir tmp("ensemble_tiny");
  const fs::path dir = tmp.path / "e";
  const std::string tiny = " --set grains.source=lattice --set grains.count=200 --threads 1 --no-plots --until 0.0005";
  // Split over two commands, as over two processes: each its own --only, the second with --resume.
  testing_support::CliResult r = gasgrain("study ensemble --small --members 2 --only m01 --out " + q(dir) + tiny, tmp);
  ASSERT_EQ(r.rc, 0) << r.err;
  r = gasgrain("study ensemble --small --members 2 --only m02 --resume --out " + q(dir) + tiny, tmp);
  ASSERT_EQ(r.rc, 0) << r.err;
  auto hashOf = [&](const char *m) {
    const std::string s = slurp(dir / m / "run_summary.json");
    EXPECT_NE(s.find("\"completed\": true"), std::string::npos) << m << ": " << s;
    const auto at = s.find("\"state_hash\"");
    return at == std::string::npos ? std::string() : s.substr(at, s.find(',', at) - at);
  };
  const std::string h1 = hashOf("m01"), h2 = hashOf("m02");
  EXPECT_FALSE(h1.empty());
  EXPECT_NE(h1, h2);
  EXPECT_NE(slurp(dir / "m02" / "scene.toml").find("perturbation_seed = 2"), std::string::npos);
  EXPECT_NE(slurp(dir / "study.json").find("\"members\": 2"), std::string::npos);
  // A plain --resume covers both shares (study.json holds their union) and finds them complete.
  EXPECT_NE(slurp(dir / "study.json").find("\"only\": [\"m02\", \"m01\"]"), std::string::npos) << slurp(dir / "study.json");
  r = gasgrain("study ensemble --small --resume --dry-run --out " + q(dir), tmp);
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.out.find("2 runs for 2 table rows"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("0 steps to run"), std::string::npos) << r.out;
  r = gasgrain("study ensemble --small --resume --no-plots --out " + q(dir), tmp);
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.out.find("0 runs made, 2 skipped"), std::string::npos) << r.out;
  // Another study in the directory is named as such, whatever the stored --members.
  r = gasgrain("study main --small --resume --out " + q(dir), tmp);
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("holds study 'ensemble'"), std::string::npos) << r.err;
}

TEST(EnsembleStudy, BadMembersAndUnknownOptionsAreRefused) {
  TempDir tmp("ensemble_bad");
  const fs::path dir = tmp.path / "e";
  testing_support::CliResult r = gasgrain("study ensemble --small --members 0 --out " + q(dir), tmp);
  EXPECT_EQ(r.rc, 2) << r.err;
  EXPECT_NE(r.err.find("--members 0"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("at least 1"), std::string::npos) << r.err;
  r = gasgrain("study main --small --members 4 --out " + q(dir), tmp);
  EXPECT_EQ(r.rc, 2) << r.err;
  EXPECT_NE(r.err.find("--members applies to the ensemble study only"), std::string::npos) << r.err;
  r = gasgrain("study ensemble --small --membres 4 --out " + q(dir), tmp);
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.err.find("--membres"), std::string::npos) << r.err;
  r = gasgrain("study ensemble --small --members 3 --only m04 --out " + q(dir), tmp);
  EXPECT_EQ(r.rc, 2) << r.err;
  EXPECT_NE(r.err.find("members: m01, m02, m03"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir));
}

}  // namespace
}  // namespace gg
