// The distributed step on MPI ranks (parallel/): ctest runs this binary under mpiexec on 1, 2 and 3
// ranks (oversubscribed where the machine has fewer cores). Every test is collective: all ranks run
// it and agree on the verdict.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>

#include "core/workers.hpp"
#include "engine/world.hpp"
#include "io/scene_file.hpp"
#include "parallel/distributed_world.hpp"
#include "io/run_dir.hpp"
#include "io/png_frame.hpp"
#include "io/snapshot.hpp"
#include "tools/driver/distributed_run.hpp"
#include "tools/driver/initial_grains.hpp"

#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

namespace gg {
namespace {

// dry-small's 2000 grains, with the gas phase on where asked, and a sideways velocity of
// +-0.3 m/s in alternate lattice columns so that grains cross the strips' borders within steps.
struct Case {
  Scene scene;
  Grains grains;
};

Case smallCase(bool gas) {
  Case c;
  std::vector<std::string> sets = {"output.snapshot_interval=0", "output.frame_interval=0"};
  if (gas) sets.push_back("gas.enabled=true");
  c.scene = loadScene("dry-small", sets);
  c.grains = initialGrains(c.scene, nullptr);
  for (std::size_t i = 0; i < c.grains.size(); ++i) c.grains.v[i].x = (i % 2 ? 0.3 : -0.3);
  return c;
}

// Every rank's verdict: true only where all ranks hold it.
bool everywhere(const RankComm &comm, bool ok) { return comm.max(ok ? 0.0 : 1.0) == 0.0; }

// RankComm::sum adds in rank order on both of its paths (all-gather for short arrays, chunks added
// where they are owned for long ones): each element is the same bits as the sum a single process
// forms from rank 0's value onward.
TEST(Distributed, SumsAddInRankOrderOnBothPaths) {
  RankComm comm;
  auto value = [](int r, int k) { return std::sin(1000.0 * r + 0.37 * k) * std::pow(10.0, (k % 7) - 3); };
  for (int n : {100, 4096 * comm.size() + 13}) {
    std::vector<double> v(n);
    for (int k = 0; k < n; ++k) v[k] = value(comm.rank(), k);
    comm.sum(v);
    bool same = true;
    for (int k = 0; k < n; ++k) {
      double s = value(0, k);
      for (int r = 1; r < comm.size(); ++r) s += value(r, k);
      same &= v[k] == s;
    }
    EXPECT_TRUE(everywhere(comm, same)) << n << " values";
  }
}

// The smoothing's node sums added column band by column band are RankComm::sum's bits: bands that
// overlap the neighbours' (the strips' case), every rank over the whole grid and a rank with no
// band (both RankComm::sum itself).
TEST(Distributed, NodeColumnSumsAreTheRankOrderSums) {
  RankComm comm;
  const int nx = 41, ny = 7, rec = 4, R = comm.size(), q = comm.rank();
  auto value = [](int r, std::size_t k) { return std::sin(1000.0 * r + 0.37 * static_cast<double>(k)) * std::pow(10.0, int(k % 7) - 3); };
  for (int layout = 0; layout < 3; ++layout) {
    const int lo = layout == 0 ? std::max(0, q * nx / R - 1) : 0;
    const int hi = layout == 0 ? std::min(nx - 1, (q + 1) * nx / R) : nx - 1;
    const bool empty = layout == 2 && R > 1 && q == 1;
    std::vector<double> v(static_cast<std::size_t>(nx) * ny * rec, 0.0);
    for (int j = 0; j < ny; ++j)
      for (int i = lo; i <= hi && !empty; ++i)
        for (int c = 0; c < rec; ++c) {
          const std::size_t k = (static_cast<std::size_t>(j) * nx + i) * rec + c;
          v[k] = value(q, k);
        }
    std::vector<double> expected = v;
    comm.sum(expected);
    sumNodeColumns(comm, v, nx, ny, rec);
    EXPECT_TRUE(everywhere(comm, v == expected)) << "layout " << layout;
  }
}

TEST(Distributed, EveryGrainIsOnExactlyOneRankInItsStrip) {
  RankComm comm;
  Case c = smallCase(false);
  const std::size_t n = c.grains.size();
  DistributedWorld dw = makeDistributedWorld(c.scene, c.grains, comm);
  int64_t migrated = 0;
  for (int s = 0; s < 60; ++s) {
    stepDistributed(dw);
    migrated += comm.sum(static_cast<int64_t>(dw.stats.migrated_out));
  }
  bool in_strip = true;
  for (std::size_t i = 0; i < dw.n_owned; ++i) in_strip &= dw.strips.ownerOf(dw.w.grains.x[i].x) == comm.rank();
  // Owned ones only; the ghosts are the last step's and lie beyond the left border.
  EXPECT_TRUE(everywhere(comm, in_strip));
  const Grains all = gatherGrains(dw);
  if (comm.rank() == 0) {
    ASSERT_EQ(all.size(), n);
    for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(all.id[i], i) << "a grain lost or duplicated";
  }
  if (comm.size() > 1) {
    EXPECT_GT(migrated, 0) << "the case must move grains across a border";
  }
}

TEST(Distributed, GhostsAreTheLeftNeighboursGrainsNearTheBorder) {
  RankComm comm;
  Case c = smallCase(false);
  DistributedWorld dw = makeDistributedWorld(c.scene, c.grains, comm);
  for (int s = 0; s < 20; ++s) stepDistributed(dw);
  // After a step the ghosts are those sent before the integration, both sides moved alike: the
  // ghosts' ids must be the left neighbour's to_right grains, in that order, at the same state.
  std::vector<GrainRecord> sent;
  for (uint32_t i : dw.to_right) {
    const Grains &g = dw.w.grains;
    sent.push_back({g.x[i], g.v[i], g.radius[i], g.inv_mass[i], g.label[i], g.id[i]});
  }
  const int left = comm.rank() > 0 ? comm.rank() - 1 : -1, right = comm.rank() + 1 < comm.size() ? comm.rank() + 1 : -1;
  const auto from_left = comm.exchange<GrainRecord>(right, sent, left, 99);
  const Grains &g = dw.w.grains;
  bool same = from_left.size() == g.size() - dw.n_owned;
  for (std::size_t k = 0; same && k < from_left.size(); ++k) {
    const std::size_t i = dw.n_owned + k;
    same = from_left[k].id == g.id[i] && from_left[k].x.x == g.x[i].x && from_left[k].x.y == g.x[i].y &&
           from_left[k].v.x == g.v[i].x && from_left[k].v.y == g.v[i].y;
  }
  EXPECT_TRUE(everywhere(comm, same)) << "ghosts differ from their owners' grains";
  const int64_t ghosts = comm.sum(static_cast<int64_t>(dw.stats.ghosts));
  if (comm.size() > 1) {
    EXPECT_GT(ghosts, 0);
  }
}

uint64_t hashAfter(const Case &c, const RankComm &comm, int steps, int workers) {
  return withWorkers(workers, [&] {
    DistributedWorld dw = makeDistributedWorld(c.scene, c.grains, comm);
    for (int s = 0; s < steps; ++s) stepDistributed(dw);
    return distributedStateHash(dw);
  });
}

TEST(Distributed, SameStateForTheSameRanksWhateverTheWorkers) {
  RankComm comm;
  const Case c = smallCase(true);
  const uint64_t a = hashAfter(c, comm, 40, 1), b = hashAfter(c, comm, 40, 1), d = hashAfter(c, comm, 40, 2);
  if (comm.rank() == 0) {
    EXPECT_EQ(a, b) << "two runs on the same ranks";
    EXPECT_EQ(a, d) << "1 and 2 TBB workers per rank";
  }
}

// contacts.active_set (on in the full-size flip scenes) is a speed knob of the one-process sweep: a
// distributed run takes such a scene and its ranks sweep every row, so the state is the same bits as
// without it.
TEST(Distributed, TheActiveSetIsOffOnTheRanks) {
  RankComm comm;
  const Case plain = smallCase(true);
  Case with = plain;
  with.scene.contacts.active_set = true;
  ASSERT_NO_THROW(checkDistributable(with.scene, comm.size()));
  const uint64_t a = hashAfter(plain, comm, 30, 1), b = hashAfter(with, comm, 30, 1);
  if (comm.rank() == 0) {
    EXPECT_EQ(a, b);
  }
}

// On one rank the distributed step is the one-process step with the coloured sweep: it must give
// the engine's bits. On more ranks the sweep order differs; the state then agrees to the solver's
// tolerance: mean_vy within 1 % after a fall with collisions and gas (the contact tolerance 1e-4
// on the impulses bounds the velocity difference far below that).
TEST(Distributed, AgreesWithTheOneProcessStep) {
  RankComm comm;
  Case c = smallCase(true);
  c.scene.contacts.solver = ContactSolverKind::Coloured;
  DistributedWorld dw = makeDistributedWorld(c.scene, c.grains, comm);
  World one = makeWorld(c.scene, c.grains);
  for (int s = 0; s < 150; ++s) {
    stepDistributed(dw);
    step(one);
  }
  const Observables od = observeDistributed(dw), o1 = observe(one);
  const uint64_t hd = distributedStateHash(dw);
  if (comm.rank() == 0) {
    if (comm.size() == 1) {
      EXPECT_EQ(hd, stateHash(one));
    }
    EXPECT_NEAR(od.mean_vy, o1.mean_vy, 0.01 * std::abs(o1.mean_vy));
    EXPECT_NEAR(od.kinetic_energy, o1.kinetic_energy, 0.01 * o1.kinetic_energy);
    EXPECT_NEAR(od.p_bottom, o1.p_bottom, 0.01 * std::abs(o1.p_bottom) + 1e-6);
    EXPECT_NEAR(od.gas_mass, o1.gas_mass, 1e-9 * o1.gas_mass);
    EXPECT_EQ(od.n_grains, o1.n_grains);
  }
}

// gas.form = "conservative" on the ranks: the gas mass stays at its initial value to the pressure
// solve's residual (the bound of GasPressure.ConservativeFormKeepsTheGasMassWithMovingGrains,
// 2e-11 over 200 steps), with grains crossing the strip borders, so every rank's phi^(n-1) is the
// whole grid's.
TEST(Distributed, ConservativeGasFormKeepsTheGasMass) {
  RankComm comm;
  Case c = smallCase(true);
  c.scene.contacts.solver = ContactSolverKind::Coloured;
  c.scene.gas.form = GasForm::Conservative;
  DistributedWorld dw = makeDistributedWorld(c.scene, c.grains, comm);
  const double m0 = observeDistributed(dw).gas_mass;
  double worst = 0;
  for (int s = 0; s < 150; ++s) {
    stepDistributed(dw);
    worst = std::max(worst, std::abs(observeDistributed(dw).gas_mass - m0) / m0);
  }
  if (comm.rank() == 0) {
    std::printf("[ conserve ] %d ranks: largest relative gas mass drift over 150 steps %.3e\n", comm.size(), worst);
    EXPECT_LT(worst, 2e-11);
  }
}

std::string slurp(const std::filesystem::path &p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A run stopped at 20 steps and resumed to 60 on the same ranks ends with the uninterrupted run's
// state hash and series.csv, grains having crossed borders before and after the stop.
TEST(Distributed, ResumeOnTheSameRanksIsBitIdentical) {
  RankComm comm;
  Case c = smallCase(true);
  c.scene.output.series_interval = 10 * c.scene.time.h;
  // One directory name for all ranks: rank 0's pid is not known to the others, the largest pid is.
  const auto base = std::filesystem::temp_directory_path() /
                    ("gasgrain-mpi-resume-" + std::to_string(static_cast<long>(comm.max(static_cast<double>(::getpid())))));
  const auto full = base / "full", half = base / "half";
  if (comm.rank() == 0) {
    prepareRunDirectory(full, true);
    prepareRunDirectory(half, true);
  }
  comm.barrier();
  Scene to60 = c.scene, to20 = c.scene;
  to60.time.end = 60 * c.scene.time.h;
  to20.time.end = 20 * c.scene.time.h;
  const DistributedRunResult a = runDistributed(to60, c.grains, full, comm, {});
  const DistributedRunResult b0 = runDistributed(to20, c.grains, half, comm, {});
  const DistributedRunResult b = resumeDistributed(to60, half, comm, {});
  EXPECT_EQ(b0.checkpoint_step, 20);
  if (comm.rank() == 0) {
    EXPECT_EQ(a.state_hash, b.state_hash);
    EXPECT_EQ(slurp(full / "series.csv"), slurp(half / "series.csv"));
    std::filesystem::remove_all(base);
  }
}

// Snapshots and frames without a gather: on more than one rank every rank writes its own grains as a
// part and rank 0 the index over them; read back, every snapshot holds each grain id exactly once,
// inside the cell. Every rank draws its grains as a layer, and rank 0 the layers into the frame.
TEST(Distributed, SnapshotsAndFramesComeFromTheRanksParts) {
  RankComm comm;
  Case c = smallCase(true);
  c.scene.output.snapshot_interval = 10 * c.scene.time.h;
  c.scene.output.frame_interval = 10 * c.scene.time.h;
  c.scene.output.colour_by = ColourBy::None;
  c.scene.time.end = 30 * c.scene.time.h;
  const auto dir = std::filesystem::temp_directory_path() /
                   ("gasgrain-mpi-snapshots-" + std::to_string(static_cast<long>(comm.max(static_cast<double>(::getpid())))));
  if (comm.rank() == 0) prepareRunDirectory(dir, true);
  comm.barrier();
  runDistributed(c.scene, c.grains, dir, comm, {});
  bool ok = true;
  if (comm.rank() == 0) {
    int snapshots = 0;
    for (int k = 0; std::filesystem::exists(dir / "snapshots" / snapshotFileName(k)); ++k, ++snapshots) {
      const Snapshot snap = readSnapshot(dir / "snapshots" / snapshotFileName(k));
      std::vector<uint32_t> expected(c.grains.size());
      std::iota(expected.begin(), expected.end(), 0u);
      EXPECT_EQ(snap.id, expected) << "snapshot " << k;
      for (std::size_t i = 0; i < snap.x.size(); ++i)
        ok = ok && snap.x[i] > 0 && snap.x[i] < c.scene.cell.width && snap.y[i] > 0 && snap.y[i] < c.scene.cell.height;
      for (int q = 0; q < comm.size(); ++q)
        EXPECT_EQ(std::filesystem::exists(dir / "snapshots" / snapshotPartName(k, q)), comm.size() > 1) << k << " " << q;
    }
    EXPECT_EQ(snapshots, 4);  // t = 0, 10, 20, 30 h
    EXPECT_TRUE(ok) << "a grain outside the cell";
    // The first frame, drawn by the ranks in layers, is the one-process drawing of the same grains:
    // black discs, so the order shows only in the rounding (1 of 255).
    const World one = makeWorld(c.scene, c.grains);
    const Image expected = renderGrains(one.grains, c.scene.cell, c.scene.output.frame_width, ColourBy::None);
    const Image frame = readPng(dir / "frames" / "frame_000000.png");
    ASSERT_EQ(frame.rgb.size(), expected.rgb.size());
    int worst = 0;
    for (std::size_t k = 0; k < frame.rgb.size(); ++k) worst = std::max(worst, std::abs(int(frame.rgb[k]) - int(expected.rgb[k])));
    EXPECT_LE(worst, 1);
    EXPECT_TRUE(std::filesystem::exists(dir / "frames" / "frame_000003.png"));
    std::filesystem::remove_all(dir);
  }
  EXPECT_TRUE(everywhere(comm, !::testing::Test::HasFailure()));
}

}  // namespace
}  // namespace gg

int main(int argc, char **argv) {
  gg::MpiSession session;
  ::testing::InitGoogleTest(&argc, argv);
  // Only rank 0 prints; the others' failures reach it through the collective verdicts.
  if (gg::RankComm().rank() != 0) {
    auto &listeners = ::testing::UnitTest::GetInstance()->listeners();
    delete listeners.Release(listeners.default_result_printer());
  }
  return RUN_ALL_TESTS();
}
