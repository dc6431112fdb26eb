#include "tools/driver/distributed_run.hpp"

#include <chrono>
#include <fmt/format.h>
#include <memory>
#include <optional>
#include <ostream>
#include <vector>

#include "core/columns.hpp"
#include "io/atomic_file.hpp"
#include "io/checkpoint.hpp"
#include "io/json.hpp"
#include "io/png_frame.hpp"
#include "io/run_dir.hpp"
#include "io/scene_file.hpp"
#include "io/series.hpp"
#include "io/snapshot.hpp"
#include "parallel/distributed_world.hpp"
#include "tools/driver/run_driver.hpp"

namespace gg {

std::filesystem::path rankCheckpointFile(const std::filesystem::path &run_dir, int rank) {
  return run_dir / "checkpoints" / fmt::format("rank-{}.bin", rank);
}
std::filesystem::path rankCheckpointIndex(const std::filesystem::path &run_dir) {
  return run_dir / "checkpoints" / "ranks.json";
}

namespace {

using Clock = std::chrono::steady_clock;

// Collective: runs `write` on every rank and throws on every rank when it failed on any (with the
// rank's own message where it failed there, `elsewhere` on the others).
template <class Write>
void onEveryRank(const RankComm &comm, const char *elsewhere, Write write) {
  std::string error;
  try {
    write();
  } catch (const std::exception &e) {
    error = e.what();
  }
  if (comm.max(error.empty() ? 0.0 : 1.0) != 0.0) throw std::runtime_error(error.empty() ? elsewhere : error);
}

std::filesystem::path rankPrevFile(const std::filesystem::path &run_dir, int rank) {
  return run_dir / "checkpoints" / fmt::format("rank-{}.prev", rank);
}

// Where a resumed run picks its outputs up: rank 0's driver state and series.csv's length.
struct OutputsResume {
  DriverState state;
  uint64_t series_bytes = 0;
};

// Rank 0's outputs: the gathered grains stand in a World with rank 0's gas phase (the whole grid).
class RankZeroOutputs {
 public:
  RankZeroOutputs(DistributedWorld &dw, const std::filesystem::path &dir, std::optional<OutputsResume> resume)
      : dw_(dw), paths_(dir), plan_(OutputPlan::fromScene(dw.w.scene)), root_(dw.comm.rank() == 0) {
    if (!root_) return;
    writeTextAtomically(paths_.scene(), sceneToToml(dw.w.scene));
    if (plan_.snapshotsOn()) std::filesystem::create_directories(paths_.snapshots());
    if (plan_.framesOn()) std::filesystem::create_directories(paths_.frames());
    if (resume) {
      st_ = std::move(resume->state);
      series_ = std::make_unique<SeriesWriter>(paths_.series(), dw.w.gas != nullptr, resume->series_bytes, st_.series_rows);
    } else {
      series_ = std::make_unique<SeriesWriter>(paths_.series(), dw.w.gas != nullptr);
      if (dw.w.gas) st_.gas_mass0 = dw.w.gas->gasMass();
    }
    series_->setGasMass0(st_.gas_mass0);
  }
  const OutputPlan &plan() const { return plan_; }
  const DriverState &state() const { return st_; }
  uint64_t seriesBytes() const { return root_ ? std::filesystem::file_size(paths_.series()) : 0; }

  // Collective: every rank calls it after every step. Only rank 0 holds the real counters; the
  // others decide from the plan and the last step, which agree.
  void write(bool last) {
    const int64_t s = dw_.w.step;
    if ((plan_.seriesDue(s) || last || s == 0) && series_step_ != s && !(root_ && st_.series_step == s)) {
      const Observables o = observeDistributed(dw_);
      if (root_) {
        series_->append(o);
        st_.series_step = s;
        st_.series_rows = series_->rows();
      }
    }
    series_step_ = s;
    const bool snap = plan_.snapshotsOn() && (plan_.snapshotDue(s) || last) && snapshot_step_ != s;
    const bool frame = plan_.framesOn() && (plan_.frameDue(s) || last) && frame_step_ != s;
    snapshot_step_ = snap ? s : snapshot_step_;
    frame_step_ = frame ? s : frame_step_;
    if (snap && dw_.comm.size() > 1) writeSnapshotParts(s);
    if (frame && dw_.comm.size() > 1) writeFrameLayers(s);
    if (dw_.comm.size() > 1 || (!snap && !frame)) return;
    // One rank: the one-process outputs of its world.
    if (!root_) return;
    if (snap && st_.snapshot_step != s) recordSnapshot(writeSnapshot(paths_.snapshots(), nextSnapshot(), dw_.w));
    if (frame && st_.frame_step != s) {
      writePng(paths_.frame(st_.frames++), renderGrains(dw_.w.grains, dw_.w.scene.cell, dw_.w.scene.output.frame_width,
                                                         dw_.w.scene.output.colour_by));
      st_.frame_step = s;
    }
  }

  // The resumed run continues the last steps written.
  void resumeAt(int64_t step) { series_step_ = snapshot_step_ = frame_step_ = step; }

 private:
  int nextSnapshot() const { return static_cast<int>(st_.snapshots.size()); }
  void recordSnapshot(SnapshotRecord rec) {
    st_.snapshots.push_back(std::move(rec));
    writeSnapshotSeries(paths_.snapshots(), st_.snapshots);
    st_.snapshot_step = dw_.w.step;
  }

  // Collective: no grain travels; every rank draws its own grains (in id order) as a layer of the
  // columns they reach, and rank 0 draws the layers over each other in rank order.
  void writeFrameLayers(int64_t s) {
    const bool due = dw_.comm.max(root_ && st_.frame_step != s ? 1.0 : 0.0) > 0;
    if (!due) return;
    const Grains &g = dw_.w.grains;
    const OutputSettings &o = dw_.w.scene.output;
    const std::vector<uint32_t> order = orderByKey(std::span<const uint32_t>(g.id).first(dw_.n_owned));
    const double vmax = dw_.comm.max(largestSpeed(g, dw_.n_owned));
    const FrameLayer mine = renderLayer(g, order, dw_.w.scene.cell, o.frame_width, o.colour_by, vmax);
    std::vector<float> packed = {static_cast<float>(mine.x0), static_cast<float>(mine.x1)};
    packed.insert(packed.end(), mine.c.begin(), mine.c.end());
    packed.insert(packed.end(), mine.t.begin(), mine.t.end());
    const std::vector<float> all = dw_.comm.gather<float>(packed);
    if (!root_) return;
    FrameLayer frame = emptyLayer(dw_.w.scene.cell, o.frame_width);
    for (std::size_t at = 0; at < all.size();) {
      FrameLayer L;
      L.width = frame.width;
      L.height = frame.height;
      L.x0 = static_cast<int>(all[at]);
      L.x1 = static_cast<int>(all[at + 1]);
      const std::size_t px = static_cast<std::size_t>(L.x1 - L.x0) * L.height;
      L.c.assign(all.begin() + static_cast<std::ptrdiff_t>(at + 2), all.begin() + static_cast<std::ptrdiff_t>(at + 2 + 3 * px));
      L.t.assign(all.begin() + static_cast<std::ptrdiff_t>(at + 2 + 3 * px), all.begin() + static_cast<std::ptrdiff_t>(at + 2 + 4 * px));
      drawOver(frame, L);
      at += 2 + 4 * px;
    }
    writePng(paths_.frame(st_.frames++), onWhite(frame));
    st_.frame_step = s;
  }

  // Collective: no grain travels; every rank writes its part, rank 0 the index over them. Only rank
  // 0 knows the snapshot's number (and whether a resumed run has written this step already).
  void writeSnapshotParts(int64_t s) {
    const double index = dw_.comm.max(root_ && st_.snapshot_step != s ? static_cast<double>(nextSnapshot()) : -1.0);
    if (index < 0) return;
    onEveryRank(dw_.comm, "snapshot: another rank's part was not written",
                [&] { writeSnapshotPart(paths_.snapshots(), static_cast<int>(index), dw_.comm.rank(), dw_.w, dw_.n_owned); });
    const uint64_t mine = dw_.n_owned;
    const std::vector<uint64_t> sizes = dw_.comm.gather<uint64_t>(std::span(&mine, 1));
    if (root_) recordSnapshot(writeSnapshotIndex(paths_.snapshots(), static_cast<int>(index), dw_.w, sizes));
  }

  DistributedWorld &dw_;
  RunPaths paths_;
  OutputPlan plan_;
  bool root_;
  std::unique_ptr<SeriesWriter> series_;
  DriverState st_;
  int64_t series_step_ = -1, snapshot_step_ = -1, frame_step_ = -1;
};

// Collective: every rank writes its file, then rank 0 the index that names the set's step.
void writeRankCheckpoints(DistributedWorld &dw, const std::filesystem::path &dir, const RankZeroOutputs &out) {
  const int q = dw.comm.rank();
  onEveryRank(dw.comm, "checkpoint: another rank's file was not written", [&] {
    WarmStart live = std::move(dw.w.contacts.warm);
    dw.w.contacts.warm = localWarm(dw);
    struct Restore {
      DistributedWorld &dw;
      WarmStart &live;
      ~Restore() { dw.w.contacts.warm = std::move(live); }
    } restore{dw, live};
    const DriverState none;
    writeCheckpoint(rankCheckpointFile(dir, q), rankPrevFile(dir, q), dw.w, q == 0 ? out.state() : none, out.seriesBytes());
  });
  std::vector<double> owned = dw.comm.gather<double>(std::vector<double>{static_cast<double>(dw.n_owned)});
  if (q != 0) return;
  Json j = Json::object();
  j.set("format", "gasgrain-rank-checkpoints");
  j.set("ranks", dw.comm.size());
  j.set("step", static_cast<long long>(dw.w.step));
  j.set("t", dw.w.t);
  j.set("total_grains", static_cast<unsigned long long>(dw.total_grains));
  Json o = Json::array();
  for (double n : owned) o.push(n);
  j.set("owned", std::move(o));
  writeTextAtomically(rankCheckpointIndex(dir), j.dump() + "\n");
}

struct RankIndex {
  int ranks = 0;
  int64_t step = 0;
  uint64_t total = 0;
  std::vector<std::size_t> owned;
};

RankIndex readRankIndex(const std::filesystem::path &dir) {
  const std::filesystem::path file = rankCheckpointIndex(dir);
  if (!std::filesystem::exists(file))
    throw CheckpointError(fmt::format("{}: missing: no checkpoint of a distributed run to resume from", file.string()));
  Json j;
  try {
    j = readJsonFile(file.string());
  } catch (const std::exception &e) {
    throw CheckpointError(e.what());
  }
  RankIndex ix;
  ix.ranks = static_cast<int>(j.numberAt("ranks"));
  ix.step = static_cast<int64_t>(j.numberAt("step"));
  ix.total = static_cast<uint64_t>(j.numberAt("total_grains"));
  if (const Json *o = j.find("owned"))
    for (const Json &n : o->items()) ix.owned.push_back(static_cast<std::size_t>(n.number(-1)));
  if (j.stringAt("format") != "gasgrain-rank-checkpoints" || ix.ranks < 1 || static_cast<int>(ix.owned.size()) != ix.ranks)
    throw CheckpointError(fmt::format("{}: not an index of rank checkpoints", file.string()));
  return ix;
}

// Rank r's checkpoint of the index's step: rank-R.bin, or rank-R.prev where a run stopped while the
// set was being replaced (the index is written last).
Checkpoint readRankCheckpoint(const std::filesystem::path &dir, int r, int64_t step) {
  for (const std::filesystem::path &f : {rankCheckpointFile(dir, r), rankPrevFile(dir, r)}) {
    if (!std::filesystem::exists(f)) continue;
    Checkpoint c = readCheckpoint(f);
    if (c.step == step) return c;
  }
  throw CheckpointError(fmt::format("{}: no checkpoint of step {} (the one of {} names it)",
                                    rankCheckpointFile(dir, r).string(), step, rankCheckpointIndex(dir).string()));
}

// Runs `f` on every rank; if it throws on any, every rank throws (the failing rank's message there).
template <class F>
void together(const RankComm &comm, F &&f) {
  std::string error;
  try {
    f();
  } catch (const std::exception &e) {
    error = e.what();
  }
  if (comm.max(error.empty() ? 0.0 : 1.0) != 0.0)
    throw CheckpointError(error.empty() ? "the checkpoint of another rank cannot be resumed" : error);
}

DistributedRunResult runLoop(DistributedWorld &dw, const std::filesystem::path &dir, std::optional<OutputsResume> resume,
                             const DistributedRunOptions &opts) {
  const auto t0 = Clock::now();
  const RankComm &comm = dw.comm;
  const Scene &scene = dw.w.scene;
  const bool resumed = resume.has_value();
  RankZeroOutputs out(dw, dir, std::move(resume));
  if (resumed) out.resumeAt(dw.w.step);
  std::ostream *log = comm.rank() == 0 ? opts.log : nullptr;
  const int64_t end = out.plan().end_step;
  out.write(dw.w.step >= end);
  auto t_progress = Clock::now(), t_checkpoint = Clock::now();
  int64_t progress_step = dw.w.step, first_step = dw.w.step;
  int64_t capped = 0, pressure_failed = 0, sweeps = 0;
  double exchange_s = 0;
  DistributedRunResult res;
  while (dw.w.step < end) {
    stepDistributed(dw);
    const StepProfile &prof = dw.w.profile;
    sweeps += prof.sweeps;
    exchange_s += dw.stats.exchange_seconds;
    if (!prof.contacts_converged) ++capped;
    if (!prof.pressure_ok) ++pressure_failed;
    if (prof.first_non_finite >= 0) {
      if (log) *log << fmt::format("gasgrain: the state became non-finite in step {} (t = {:.9g} s); stopped\n", dw.w.step, dw.w.t);
      res.exit_code = 4;
      break;
    }
    out.write(dw.w.step >= end);
    const double since = std::chrono::duration<double>(Clock::now() - t_progress).count();
    if (log && opts.progress && since >= scene.output.progress_interval) {
      const double rate = static_cast<double>(dw.w.step - progress_step) / since;
      *log << fmt::format("gasgrain: t = {:.6g} / {:.6g} s ({:.1f} %)  step {}  {:.0f} steps/s  sweeps {}  on {} ranks\n",
                          dw.w.t, static_cast<double>(end) * scene.time.h, 100.0 * static_cast<double>(dw.w.step) / static_cast<double>(end),
                          dw.w.step, rate, prof.sweeps, comm.size())
           << std::flush;
      t_progress = Clock::now();
      progress_step = dw.w.step;
    }
    // Rank 0's clock decides, so that all ranks write the same step's set.
    const double every = scene.output.checkpoint_interval;
    const bool due = every > 0 && std::chrono::duration<double>(Clock::now() - t_checkpoint).count() >= every;
    if (dw.w.step < end && comm.max(comm.rank() == 0 && due ? 1.0 : 0.0) != 0.0) {
      writeRankCheckpoints(dw, dir, out);
      res.checkpoint_step = dw.w.step;
      t_checkpoint = Clock::now();
    }
  }
  if (res.exit_code == 0) {
    writeRankCheckpoints(dw, dir, out);
    res.checkpoint_step = dw.w.step;
  }
  // Per-rank figures for the summary (docs/SCALING.md): grains, ghosts, rows, messages and bytes.
  struct RankLine {
    double owned, ghosts, border_rows, interior_rows, messages, bytes, exchange_s;
  };
  const RankLine mine{static_cast<double>(dw.n_owned),        static_cast<double>(dw.stats.ghosts),
                      static_cast<double>(dw.stats.border_rows), static_cast<double>(dw.stats.interior_rows),
                      static_cast<double>(dw.comm.messagesSent()), static_cast<double>(dw.comm.bytesSent()),
                      exchange_s};
  const std::vector<RankLine> lines = comm.gather<RankLine>(std::span<const RankLine>(&mine, 1));
  res.state_hash = distributedStateHash(dw);
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  if (log && opts.summary) {
    const int64_t steps = dw.w.step - first_step;
    *log << fmt::format("gasgrain: {} at t = {:.9g} s (step {}) on {} ranks: {} steps in {:.3f} s wall\n",
                        res.exit_code == 0 ? "completed" : "stopped", dw.w.t, dw.w.step, comm.size(), steps, wall);
    *log << fmt::format("gasgrain:   {} sweeps ({:.1f} per step); {} steps hit contacts.max_sweeps; {} pressure solves failed\n",
                        sweeps, steps > 0 ? static_cast<double>(sweeps) / static_cast<double>(steps) : 0.0, capped, pressure_failed);
    for (std::size_t r = 0; r < lines.size(); ++r) {
      const RankLine &l = lines[r];
      *log << fmt::format("gasgrain:   rank {}: {:.0f} grains, {:.0f} ghosts, {:.0f} border + {:.0f} interior rows (last step); "
                          "sent {:.0f} messages, {:.3f} MB; {:.3f} s in the contact solve's exchanges\n",
                          r, l.owned, l.ghosts, l.border_rows, l.interior_rows, l.messages, l.bytes / 1e6, l.exchange_s);
    }
    const DriverState &st = out.state();
    *log << fmt::format("gasgrain:   wrote {} series rows, {} snapshots, {} frames to {}\n", st.series_rows, st.snapshots.size(),
                        st.frames, dir.string());
    if (res.checkpoint_step >= 0)
      *log << fmt::format("gasgrain:   checkpoint at step {} in {} (one file per rank)\n", res.checkpoint_step,
                          rankCheckpointIndex(dir).parent_path().string());
    *log << fmt::format("gasgrain:   state hash {:#018x}\n", res.state_hash) << std::flush;
  }
  return res;
}

}  // namespace

DistributedRunResult runDistributed(const Scene &scene, Grains initial, const std::filesystem::path &dir,
                                    const RankComm &comm, const DistributedRunOptions &opts) {
  DistributedWorld dw = makeDistributedWorld(scene, std::move(initial), comm);
  return runLoop(dw, dir, std::nullopt, opts);
}

DistributedRunResult resumeDistributed(const Scene &scene, const std::filesystem::path &dir, const RankComm &comm,
                                       const DistributedRunOptions &opts) {
  RankIndex ix;
  together(comm, [&] { ix = readRankIndex(dir); });
  std::optional<DistributedWorld> dw;
  OutputsResume resume;
  if (ix.ranks == comm.size()) {
    // The same ranks: each continues its own state, bit-identically.
    together(comm, [&] {
      Checkpoint c = readRankCheckpoint(dir, comm.rank(), ix.step);
      if (comm.rank() == 0) {
        checkRunOutputs(dir, c);
        resume = {std::move(c.driver), c.series_bytes};
      }
      dw.emplace(resumeRank(restoreWorld(scene, c), ix.owned[comm.rank()], ix.total, comm));
    });
  } else {
    // Another number of ranks: the old ranks' own grains and impulses joined into one state, then
    // divided anew (every rank reads every file).
    together(comm, [&] {
      Checkpoint c0 = readRankCheckpoint(dir, 0, ix.step);
      if (comm.rank() == 0) checkRunOutputs(dir, c0);
      Grains all;
      std::vector<IdImpulse> warm;
      for (int r = 0; r < ix.ranks; ++r) {
        const Checkpoint c = r == 0 ? c0 : readRankCheckpoint(dir, r, ix.step);
        checkSceneMatches(scene, c);
        if (ix.owned[r] > c.grains.size())
          throw CheckpointError(fmt::format("{}: {} grains, fewer than the {} it owns", rankCheckpointFile(dir, r).string(),
                                            c.grains.size(), ix.owned[r]));
        const std::vector<IdImpulse> w = warmById(c.grains, c.warm);
        warm.insert(warm.end(), w.begin(), w.end());
        std::vector<uint32_t> own(ix.owned[r]);
        for (std::size_t k = 0; k < own.size(); ++k) own[k] = static_cast<uint32_t>(k);
        Grains g = c.grains;
        g.permute(own);
        for (std::size_t k = 0; k < g.size(); ++k) {
          all.x.push_back(g.x[k]);
          all.v.push_back(g.v[k]);
          all.radius.push_back(g.radius[k]);
          all.inv_mass.push_back(g.inv_mass[k]);
          all.label.push_back(g.label[k]);
          all.id.push_back(g.id[k]);
        }
      }
      if (all.size() != ix.total)
        throw CheckpointError(fmt::format("{}: the ranks own {} grains, not {}", rankCheckpointIndex(dir).string(), all.size(), ix.total));
      World w = restoreWorld(scene, c0);  // gas state, counters, controller: the same on every old rank
      all.density = w.grains.density;
      w.contacts.warm = warmStartFromIds(all, warm, ix.total);
      w.grains = std::move(all);
      if (comm.rank() == 0) resume = {std::move(c0.driver), c0.series_bytes};
      dw.emplace(distributeWorld(std::move(w), comm));
    });
    if (opts.log && comm.rank() == 0)
      *opts.log << fmt::format("gasgrain run: note: resuming a run of {} ranks on {}: the grains are divided anew and the "
                               "sweep order changes, so the state differs from the uninterrupted run's within the contact "
                               "solver's tolerance\n",
                               ix.ranks, comm.size());
  }
  if (opts.log && comm.rank() == 0 && opts.summary)
    *opts.log << fmt::format("gasgrain: resuming '{}' at t = {:.9g} s (step {}) on {} ranks\n", scene.name, dw->w.t, dw->w.step,
                             comm.size())
              << std::flush;
  return runLoop(*dw, dir, std::move(resume), opts);
}

}  // namespace gg
