// Checkpoints in the library: a round trip keeps the state hash; a run resumed from a checkpoint after
// N steps ends, after N more, in the state of an uninterrupted run of 2N steps (dry, raining, gas with
// each pressure solver, each contact solver); a truncated, corrupted or foreign checkpoint and one of
// another scene are refused. The CLI side (kill, SIGINT, --resume) is in test_checkpoint_cli.cpp.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <cstring>
#include <sstream>

#include "solvers/pressure/petsc_solver.hpp"
#include "core/hash.hpp"
#include "io/atomic_file.hpp"
#include "io/checkpoint.hpp"
#include "engine/setup.hpp"
#include "engine/world.hpp"
#include "tests/test_checkpoint_scenes.hpp"
#include "tests/test_support.hpp"

namespace gg {
namespace {

namespace fs = std::filesystem;

using gg::testing_support::TempDir;
using gg::testing_support::slurp;

// 300 stirred grains (tests/test_checkpoint_scenes.hpp), dry or with gas.
Scene smallScene(bool gas) { return testing_scenes::stirred(gas); }

// Raining: batches of 60 every 45 steps, so the checkpoint (step 130) falls between two batches and
// d_max, d_mean and `rained` must come from the checkpoint. (45, not 50: a batch released at a
// reordering step trips WarmStart::permute, which assumes the grain count of the stored impulses.)
Scene rainScene() {
  Scene s = smallScene(false);
  s.grains.source = GrainSource::Rain;
  s.grains.list.clear();
  s.rain.batch = 60;
  s.rain.interval = 4.5e-4;
  s.rain.speed = 0.2;
  return s;
}

World freshWorld(const Scene &s) { return makeWorld(s, generateGrains(s)); }

void steps(World &w, int n) {
  for (int k = 0; k < n; ++k) step(w);
}

// A World after `n` steps, through a checkpoint file and back.
World throughFile(const World &w, const fs::path &dir) {
  const fs::path file = dir / "checkpoints" / "checkpoint.bin";
  writeCheckpoint(file, dir / "checkpoints" / "checkpoint.prev", w, DriverState{}, 0);
  return restoreWorld(w.scene, readCheckpoint(file));
}

std::string checkpointBytes(const World &w) { return encodeCheckpoint(w, DriverState{}, 0); }

// --- round trip ----------------------------------------------------------------------------------

TEST(Checkpoint, RoundTripKeepsEveryArrayAndTheStateHash) {
  TempDir dir("roundtrip");
  World w = freshWorld(smallScene(true));
  steps(w, 137);  // contacts, two reorderings, a non-zero pressure
  ASSERT_FALSE(w.contacts.warm.p.empty());
  ASSERT_GT(*std::max_element(w.contacts.warm.p.begin(), w.contacts.warm.p.end()), 0.0);
  const auto pr = w.gas->pressure();
  ASSERT_GT(std::abs(*std::max_element(pr.begin(), pr.end(), [](double a, double b) { return std::abs(a) < std::abs(b); })), 0.0);
  DriverState d;
  d.frames = 3;
  d.series_step = 130;
  d.series_rows = 14;
  d.gas_mass0 = 1.25;
  d.totals.steps = 137;
  d.totals.stage_seconds[2] = 0.5;
  d.totals.sweep_cap.count = 2;
  d.snapshots.push_back({"snap_000000.h5", 0.0, 0, 300, true, w.gas->grid()});
  const std::string bytes = encodeCheckpoint(w, d, 4321);
  const Checkpoint c = decodeCheckpoint(bytes, "memory");
  EXPECT_EQ(c.step, 137);
  EXPECT_EQ(c.t, w.t);
  EXPECT_EQ(c.grains.x.size(), w.grains.size());
  for (std::size_t i = 0; i < w.grains.size(); ++i) {
    EXPECT_EQ(c.grains.x[i].x, w.grains.x[i].x);
    EXPECT_EQ(c.grains.v[i].y, w.grains.v[i].y);
    EXPECT_EQ(c.grains.id[i], w.grains.id[i]);
    EXPECT_EQ(c.grains.inv_mass[i], w.grains.inv_mass[i]);
  }
  EXPECT_EQ(c.warm.p, w.contacts.warm.p);
  EXPECT_EQ(c.warm.partner, w.contacts.warm.partner);
  EXPECT_EQ(c.pressure, std::vector<double>(pr.begin(), pr.end()));
  EXPECT_EQ(c.driver.frames, 3);
  EXPECT_EQ(c.driver.series_rows, 14u);
  EXPECT_EQ(c.driver.totals.stage_seconds[2], 0.5);
  EXPECT_EQ(c.driver.totals.sweep_cap.count, 2);
  ASSERT_EQ(c.driver.snapshots.size(), 1u);
  EXPECT_EQ(c.driver.snapshots[0].grid.nx, 12);
  EXPECT_EQ(c.series_bytes, 4321u);
  EXPECT_EQ(c.state_hash, stateHash(w));

  const World r = throughFile(w, dir.path);
  EXPECT_EQ(stateHash(r), stateHash(w));
  EXPECT_EQ(r.rained, w.rained);
  EXPECT_EQ(r.d_max, w.d_max);
  EXPECT_EQ(checkpointBytes(r), checkpointBytes(w));  // everything stored, not only what the hash sees
}

TEST(Checkpoint, PreviousCheckpointIsKept) {
  TempDir dir("prev");
  World w = freshWorld(smallScene(false));
  const fs::path file = dir.path / "checkpoints" / "checkpoint.bin", prev = dir.path / "checkpoints" / "checkpoint.prev";
  writeCheckpoint(file, prev, w, DriverState{}, 0);
  const std::string first = slurp(file);
  EXPECT_FALSE(fs::exists(prev));
  steps(w, 5);
  writeCheckpoint(file, prev, w, DriverState{}, 0);
  EXPECT_EQ(slurp(prev), first);
  EXPECT_EQ(readCheckpoint(file).step, 5);
  EXPECT_EQ(readCheckpoint(prev).step, 0);
  // No temporary file is left beside them.
  EXPECT_EQ(std::distance(fs::directory_iterator(dir.path / "checkpoints"), fs::directory_iterator()), 2);
}

// --- resume = uninterrupted ------------------------------------------------------------------------

struct ResumeCase {
  const char *name;
  Scene scene;
  int n;  // steps before and after the checkpoint
};
// Names the case in test listings and ctest's log (instead of gtest's raw bytes).
void PrintTo(const ResumeCase &c, std::ostream *os) { *os << c.name; }

class Resume : public ::testing::TestWithParam<ResumeCase> {};

TEST_P(Resume, AfterNStepsEndsWhereAnUninterruptedRunOf2NDoes) {
  const ResumeCase &rc = GetParam();
  TempDir dir(rc.name);
  World full = freshWorld(rc.scene);
  steps(full, 2 * rc.n);
  World half = freshWorld(rc.scene);
  steps(half, rc.n);
  World resumed = throughFile(half, dir.path);
  steps(resumed, rc.n);
  std::printf("[ resume   ] %-16s %d + %d steps: uninterrupted %#018llx, resumed %#018llx\n", rc.name, rc.n, rc.n,
              static_cast<unsigned long long>(stateHash(full)), static_cast<unsigned long long>(stateHash(resumed)));
  EXPECT_EQ(stateHash(resumed), stateHash(full));
  EXPECT_EQ(resumed.grains.size(), full.grains.size());
  EXPECT_EQ(checkpointBytes(resumed), checkpointBytes(full));
  // The comparison is sharp: the state has moved on since the checkpoint.
  EXPECT_NE(stateHash(half), stateHash(full));
}

Scene withGasSolver(PressureSolverKind k) {
  Scene s = smallScene(true);
  s.gas.solver = k;
  s.gas.lag = 7;  // cg-lagged: the checkpoint (step 130) falls inside a lag period
  return s;
}

Scene withContactSolver(ContactSolverKind k) {
  Scene s = smallScene(false);
  s.contacts.solver = k;
  s.contacts.bands = 4;
  return s;
}

// The conservative gas form: its phi^(n-1) is part of the state a resume needs.
Scene conservativeGasScene() {
  Scene s = withGasSolver(PressureSolverKind::CgLagged);
  s.gas.form = GasForm::Conservative;
  return s;
}

// Adaptive w: the checkpoint (step 130) falls after a probe step (8k - 1) and its decision state.
Scene adaptiveScene() {
  Scene s = smallScene(false);
  s.contacts.adaptive_relaxation = true;
  return s;
}

INSTANTIATE_TEST_SUITE_P(Scenes, Resume,
                         ::testing::Values(ResumeCase{"dry", smallScene(false), 130},
                                           ResumeCase{"dry_sequential", withContactSolver(ContactSolverKind::Sequential), 130},
                                           ResumeCase{"dry_strip", withContactSolver(ContactSolverKind::Strip), 130},
                                           ResumeCase{"dry_banded", withContactSolver(ContactSolverKind::Banded), 130},
                                           ResumeCase{"dry_jacobi", withContactSolver(ContactSolverKind::Jacobi), 130},
                                           ResumeCase{"dry_apgd", withContactSolver(ContactSolverKind::Apgd), 130},
                                           ResumeCase{"dry_adaptive", adaptiveScene(), 130},
                                           ResumeCase{"rain", rainScene(), 130},
                                           ResumeCase{"gas_cholmod", withGasSolver(PressureSolverKind::Cholmod), 130},
                                           ResumeCase{"gas_umfpack", withGasSolver(PressureSolverKind::Umfpack), 130},
                                           ResumeCase{"gas_cg", withGasSolver(PressureSolverKind::Cg), 130},
                                           ResumeCase{"gas_cg_lagged", withGasSolver(PressureSolverKind::CgLagged), 130},
                                           ResumeCase{"gas_conservative", conservativeGasScene(), 130}),
                         [](const auto &param_info) { return std::string(param_info.param.name); });

// gas.solver = "petsc" where this build has it: its hierarchy is rebuilt from the stored values of the
// last refresh (lag 7: the checkpoint falls inside a lag period).
std::vector<ResumeCase> petscCases() {
  if (!petscAvailable()) return {};
  return {ResumeCase{"gas_petsc", withGasSolver(PressureSolverKind::Petsc), 130}};
}
INSTANTIATE_TEST_SUITE_P(Petsc, Resume, ::testing::ValuesIn(petscCases()),
                         [](const auto &param_info) { return std::string(param_info.param.name); });

// What the checkpoint stores beyond positions, velocities and p matters: leaving out the warm start
// or the lagged preconditioner would not continue bit-identically (so the tests above can fail).
TEST(Checkpoint, WarmStartAndLaggedPreconditionerAreNeeded) {
  const Scene s = withGasSolver(PressureSolverKind::CgLagged);
  const int kSplit = 400;  // the lattice's bottom row has landed (~320 steps) and rests on the floor
  World full = freshWorld(s);
  steps(full, 2 * kSplit);
  World half = freshWorld(s);
  steps(half, kSplit);
  const Checkpoint c = decodeCheckpoint(checkpointBytes(half), "memory");
  const auto carried = std::count_if(half.contacts.warm.p.begin(), half.contacts.warm.p.end(),
                                     [](double p) { return p > 0.0; });
  std::printf("checkpoint at step %d carries %td non-zero contact impulses\n", kSplit, carried);
  ASSERT_GT(carried, 0) << "the test needs contacts that carry impulse across the checkpoint";

  World no_warm = restoreWorld(s, c);
  no_warm.contacts.warm.clear();
  steps(no_warm, kSplit);
  EXPECT_NE(stateHash(no_warm), stateHash(full));

  Checkpoint fresh_factor = c;
  fresh_factor.gas.solver_solves = 0;  // the next solve refactorises at once
  World refactored = restoreWorld(s, fresh_factor);
  steps(refactored, kSplit);
  EXPECT_NE(stateHash(refactored), stateHash(full));
}

// restoreState puts a checkpoint into a World made under other solver settings (what BM_Step does
// to time one stored state with each solver): the state hash comes out as stored. What does not fit
// is refused: another grid, gas on in one and off in the other, another pressure solver's restart
// fields (until they are cleared).
TEST(Checkpoint, StateGoesIntoAWorldOfOtherSolverSettings) {
  const Scene s = withGasSolver(PressureSolverKind::CgLagged);
  World w = freshWorld(s);
  steps(w, 130);  // inside a lag period: the restart fields hold a factor
  const Checkpoint c = decodeCheckpoint(checkpointBytes(w), "memory");

  Scene sequential = s;
  sequential.contacts.solver = ContactSolverKind::Sequential;
  World seq = makeWorld(sequential, Grains{});
  restoreState(seq, c);
  EXPECT_EQ(stateHash(seq), c.state_hash);
  // It steps on like the run it came from, to within the solvers' tolerance: positions within
  // 1e-6 of a diameter after 5 steps (contact impulses agree to ~1e-4 relative; h |dv| is far less).
  steps(seq, 5);
  steps(w, 5);
  ASSERT_EQ(seq.step, w.step);
  double dx = 0;
  for (std::size_t i = 0; i < w.grains.size(); ++i) dx = std::max(dx, norm(seq.grains.x[i] - w.grains.x[i]));
  EXPECT_LT(dx, 1e-6 * w.d_max);

  Scene cholmod = s;
  cholmod.gas.solver = PressureSolverKind::Cholmod;
  World direct = makeWorld(cholmod, Grains{});
  EXPECT_THROW(restoreState(direct, c), CheckpointError);
  Checkpoint cleared = c;
  cleared.gas.solver_solves = 0;
  cleared.gas.factor_values.clear();
  World direct2 = makeWorld(cholmod, Grains{});
  restoreState(direct2, cleared);
  EXPECT_EQ(stateHash(direct2), c.state_hash);

  Scene coarse = s;
  coarse.gas.nodes_across = s.gas.nodes_across / 2;
  World other_grid = makeWorld(coarse, Grains{});
  EXPECT_THROW(restoreState(other_grid, c), CheckpointError);
  Scene dry = s;
  dry.gas.enabled = false;
  World no_gas = makeWorld(dry, Grains{});
  EXPECT_THROW(restoreState(no_gas, c), CheckpointError);
}

// Adaptive w: the controller's state (level, pending probe, probe sums) is part of the run's state.
TEST(Checkpoint, RelaxationControllerStateIsNeeded) {
  const Scene s = adaptiveScene();
  const int kSplit = 300;
  World full = freshWorld(s);
  steps(full, 2 * kSplit);
  World half = freshWorld(s);
  steps(half, kSplit);
  const RelaxationControl &r = half.contacts.relax;
  std::printf("controller at step %d: level %d, %d moves, probes %d down / %d up, last sweeps %d\n", kSplit, r.level,
              r.moves, r.probes[0], r.probes[1], r.prev_sweeps);
  ASSERT_NE(r, RelaxationControl{}) << "the test needs a controller that has left its initial state";
  const Checkpoint c = decodeCheckpoint(checkpointBytes(half), "memory");
  EXPECT_EQ(c.relax, r);
  World resumed = restoreWorld(s, c);
  steps(resumed, kSplit);
  EXPECT_EQ(stateHash(resumed), stateHash(full));
  World reset = restoreWorld(s, c);
  reset.contacts.relax = RelaxationControl{};
  steps(reset, kSplit);
  EXPECT_NE(stateHash(reset), stateHash(full));
}

// A version-2 checkpoint (before the controller existed) is still read, with the controller in its
// initial state: the same bytes less the controller's block, version 2, checksum redone.
namespace {
// A checkpoint of an older format: `bytes` with [at, at + n) cut out, the version set, the payload
// length and the checksum redone.
std::string olderFormat(const std::string &bytes, std::size_t at, std::size_t n, uint32_t version) {
  std::string old = bytes.substr(0, at) + bytes.substr(at + n);
  old.resize(old.size() - 8);  // drop the checksum
  const uint64_t payload = old.size() - 24;
  std::memcpy(old.data() + 8, &version, sizeof version);
  std::memcpy(old.data() + 16, &payload, sizeof payload);
  const uint64_t sum = fnv1a(old);
  old.append(reinterpret_cast<const char *>(&sum), sizeof sum);
  return old;
}

// Offset of the relaxation controller's block in a checkpoint of `w`, located by changing its
// fourth int32 (level_hi).
std::size_t relaxBlockAt(const World &w, const std::string &bytes) {
  World marked = restoreWorld(w.scene, decodeCheckpoint(bytes, "memory"));
  marked.contacts.relax.level_hi = 7;
  const std::string m = checkpointBytes(marked);
  EXPECT_EQ(m.size(), bytes.size());
  const std::size_t at = std::mismatch(bytes.begin(), bytes.end(), m.begin()).first - bytes.begin();
  EXPECT_LT(at, bytes.size());
  return at - 3 * sizeof(int32_t);
}

// The current bytes as version 4 wrote them: without phi^(n-1) of the conservative gas form, an
// empty array (its 8-byte length) right after p^(n-2), which is located by its values.
std::string asVersionFour(const World &w, const std::string &bytes) {
  const std::vector<double> p2 = w.gas->restartState().p_prev2;
  EXPECT_FALSE(p2.empty());
  const std::size_t at = bytes.find(std::string(reinterpret_cast<const char *>(p2.data()), p2.size() * sizeof(double)));
  EXPECT_NE(at, std::string::npos);
  return olderFormat(bytes, at + p2.size() * sizeof(double), sizeof(uint64_t), 4);
}
}  // namespace

TEST(Checkpoint, VersionTwoIsReadWithAnInitialController) {
  World w = freshWorld(smallScene(true));
  steps(w, 20);
  const std::string current = checkpointBytes(w), now = asVersionFour(w, current);
  // The controller's block comes before the gas state: the same offset in both.
  const std::size_t block = relaxBlockAt(w, current), block_bytes = 8 * sizeof(int32_t) + 2 * (sizeof(double) + sizeof(int32_t));
  const std::string v2 = olderFormat(now, block, block_bytes, 2);
  const Checkpoint c = decodeCheckpoint(v2, "v2");
  EXPECT_EQ(c.relax, RelaxationControl{});
  EXPECT_EQ(stateHash(restoreWorld(w.scene, c)), stateHash(w));
  std::string v1 = v2;
  const uint32_t old = 1;
  std::memcpy(v1.data() + 8, &old, sizeof old);
  EXPECT_THROW(decodeCheckpoint(v1, "v1"), CheckpointError);
}

// Version 3 (commit 3dc071a) stored the controller without its count of capped solves in a row
// (the eighth int32 of the block since version 4): read with the count at 0, the rest as stored.
TEST(Checkpoint, VersionThreeIsReadWithoutTheCapCount) {
  World w = freshWorld(smallScene(true));
  steps(w, 20);
  w.contacts.relax.capped_in_row = 3;
  w.contacts.relax.moves = 2;
  const std::string current = checkpointBytes(w), now = asVersionFour(w, current);
  const std::size_t block = relaxBlockAt(w, current);  // before the gas state: the same in both
  const Checkpoint c = decodeCheckpoint(olderFormat(now, block + 7 * sizeof(int32_t), sizeof(int32_t), 3), "v3");
  RelaxationControl expected = w.contacts.relax;
  expected.capped_in_row = 0;
  EXPECT_EQ(c.relax, expected);
  EXPECT_EQ(decodeCheckpoint(current, "v5").relax, w.contacts.relax);
}

// Version 4 had no phi^(n-1) (gas.form = "conservative" came with version 5): read with it empty,
// which is what an advective scene stores; the state is the same.
TEST(Checkpoint, VersionFourIsReadWithoutThePreviousCapacity) {
  World w = freshWorld(smallScene(true));
  steps(w, 20);
  const Checkpoint c = decodeCheckpoint(asVersionFour(w, checkpointBytes(w)), "v4");
  EXPECT_TRUE(c.gas.phi_prev.empty());
  EXPECT_EQ(stateHash(restoreWorld(w.scene, c)), stateHash(w));
  EXPECT_EQ(checkpointBytes(restoreWorld(w.scene, c)), checkpointBytes(w));
}

// --- refusals ------------------------------------------------------------------------------------

TEST(Checkpoint, TruncatedIsRefused) {
  World w = freshWorld(smallScene(true));
  steps(w, 3);
  const std::string bytes = checkpointBytes(w);
  for (std::size_t len : {std::size_t(0), std::size_t(5), std::size_t(8), std::size_t(23), std::size_t(24),
                          std::size_t(31), std::size_t(40), bytes.size() / 2, bytes.size() - 9, bytes.size() - 8,
                          bytes.size() - 1}) {
    try {
      decodeCheckpoint(std::string_view(bytes).substr(0, len), "cut.bin");
      ADD_FAILURE() << "a checkpoint cut to " << len << " of " << bytes.size() << " bytes was accepted";
    } catch (const CheckpointError &e) {
      const std::string m = e.what();
      EXPECT_EQ(m.rfind("cut.bin: ", 0), 0u) << m;
      EXPECT_NE(m.find("truncated"), std::string::npos) << len << ": " << m;
    }
  }
  EXPECT_THROW(decodeCheckpoint(bytes + "x", "long.bin"), CheckpointError);
  EXPECT_NO_THROW(decodeCheckpoint(bytes, "whole.bin"));
}

TEST(Checkpoint, FlippedByteIsRefused) {
  World w = freshWorld(smallScene(true));
  steps(w, 3);
  const std::string bytes = checkpointBytes(w);
  std::vector<std::size_t> at;
  for (std::size_t k = 0; k < 32; ++k) at.push_back(k);                 // header and the scene's start
  for (std::size_t k = 1; k < 200; ++k) at.push_back(k * bytes.size() / 200);  // across the payload
  for (std::size_t k = 1; k <= 8; ++k) at.push_back(bytes.size() - k);  // the checksum itself
  for (std::size_t pos : at) {
    std::string bad = bytes;
    bad[pos] = static_cast<char>(bad[pos] ^ 0x10);
    try {
      decodeCheckpoint(bad, "flipped.bin");
      ADD_FAILURE() << "a checkpoint with byte " << pos << " flipped was accepted";
    } catch (const CheckpointError &e) {
      const std::string m = e.what();
      if (pos >= 24) {
        EXPECT_NE(m.find("checksum mismatch"), std::string::npos) << pos << ": " << m;
      }
    }
  }
}

TEST(Checkpoint, ForeignFileIsRefused) {
  TempDir dir("foreign");
  std::ofstream(dir.path / "notes.bin") << "these are not the bytes you are looking for\n";
  try {
    readCheckpoint(dir.path / "notes.bin");
    ADD_FAILURE() << "accepted";
  } catch (const CheckpointError &e) {
    EXPECT_NE(std::string(e.what()).find("not a gasgrain checkpoint"), std::string::npos) << e.what();
  }
  EXPECT_THROW(readCheckpoint(dir.path / "missing.bin"), CheckpointError);
}

TEST(Checkpoint, OtherSceneIsRefusedLaterEndAccepted) {
  const Scene s = smallScene(true);
  World w = freshWorld(s);
  steps(w, 3);
  const Checkpoint c = decodeCheckpoint(checkpointBytes(w), "memory");
  Scene other = s;
  other.contacts.restitution = 0.8;
  try {
    restoreWorld(other, c);
    ADD_FAILURE() << "accepted";
  } catch (const CheckpointError &e) {
    EXPECT_NE(std::string(e.what()).find("restitution = 0.8"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("[contacts]"), std::string::npos) << e.what();
  }
  Scene longer = s;
  longer.time.end = 2.0;
  longer.output.checkpoint_interval = 5;
  EXPECT_EQ(stateHash(restoreWorld(longer, c)), stateHash(w));
  EXPECT_EQ(resumeChanges(longer, c), "");
  // The preconditioner's refresh policy may change (a slow pressure solve late in a long run), and
  // the change is named: it alters the pressure within the CG tolerance.
  Scene refresh = withGasSolver(PressureSolverKind::CgLagged);
  World wl = freshWorld(refresh);
  steps(wl, 3);
  const Checkpoint cl = decodeCheckpoint(checkpointBytes(wl), "memory");
  refresh.gas.lag = 20;
  refresh.gas.refresh_iterations = 12;
  refresh.contacts.relaxation = 1.95;
  refresh.contacts.adaptive_relaxation = true;
  EXPECT_EQ(stateHash(restoreWorld(refresh, cl)), stateHash(wl));
  EXPECT_EQ(resumeChanges(refresh, cl), "contacts.relaxation 1.8 -> 1.95, contacts.adaptive_relaxation false -> true, "
                                        "gas.lag 7 -> 20, gas.refresh_iterations 0 -> 12");
  // A Gauss-Seidel solver may take over from another (its state is the warm start), with its band
  // and colour settings; a whole-vector solver may not.
  Scene banded = s;
  banded.contacts.solver = ContactSolverKind::Banded;
  banded.contacts.bands = 8;
  EXPECT_EQ(stateHash(restoreWorld(banded, c)), stateHash(w));
  EXPECT_EQ(resumeChanges(banded, c), "contacts.solver coloured -> banded, contacts.bands 16 -> 8");
  Scene jacobi = s;
  jacobi.contacts.solver = ContactSolverKind::Jacobi;
  EXPECT_THROW(restoreWorld(jacobi, c), CheckpointError);
  // A stored hash that the restored state does not reproduce is refused too.
  Checkpoint wrong = c;
  wrong.pressure[7] += 1.0;
  EXPECT_THROW(restoreWorld(s, wrong), CheckpointError);
}

}  // namespace
}  // namespace gg
