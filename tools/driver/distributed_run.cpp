#include "tools/driver/distributed_run.hpp"

#include <chrono>
#include <fmt/format.h>
#include <memory>
#include <ostream>
#include <vector>

#include "io/atomic_file.hpp"
#include "io/png_frame.hpp"
#include "io/run_dir.hpp"
#include "io/scene_file.hpp"
#include "io/series.hpp"
#include "io/snapshot.hpp"
#include "parallel/distributed_world.hpp"
#include "tools/driver/run_driver.hpp"

namespace gg {

namespace {

using Clock = std::chrono::steady_clock;

// Rank 0's outputs: the gathered grains stand in a World with rank 0's gas phase (the whole grid).
class RankZeroOutputs {
 public:
  RankZeroOutputs(DistributedWorld &dw, const std::filesystem::path &dir)
      : dw_(dw), paths_(dir), plan_(OutputPlan::fromScene(dw.w.scene)), root_(dw.comm.rank() == 0) {
    if (!root_) return;
    writeTextAtomically(paths_.scene(), sceneToToml(dw.w.scene));
    if (plan_.snapshotsOn()) std::filesystem::create_directories(paths_.snapshots());
    if (plan_.framesOn()) std::filesystem::create_directories(paths_.frames());
    series_ = std::make_unique<SeriesWriter>(paths_.series(), dw.w.gas != nullptr);
    if (dw.w.gas) series_->setGasMass0(dw.w.gas->gasMass());
  }
  const OutputPlan &plan() const { return plan_; }
  std::size_t seriesRows() const { return series_ ? series_->rows() : 0; }
  std::size_t snapshots() const { return records_.size(); }
  int frames() const { return frames_; }

  // Collective: every rank calls it after every step.
  void write(bool last) {
    const int64_t s = dw_.w.step;
    if ((plan_.seriesDue(s) || last || s == 0) && series_step_ != s) {
      const Observables o = observeDistributed(dw_);
      if (root_) series_->append(o);
      series_step_ = s;
    }
    const bool snap = plan_.snapshotsOn() && (plan_.snapshotDue(s) || last) && snapshot_step_ != s;
    const bool frame = plan_.framesOn() && (plan_.frameDue(s) || last) && frame_step_ != s;
    if (!snap && !frame) return;
    Grains all = gatherGrains(dw_);
    if (root_) {
      World view;
      view.scene = dw_.w.scene;
      view.t = dw_.w.t;
      view.step = s;
      view.grains = std::move(all);
      view.gas = std::move(dw_.w.gas);
      try {
        if (snap) {
          records_.push_back(writeSnapshot(paths_.snapshots(), static_cast<int>(records_.size()), view));
          writeSnapshotSeries(paths_.snapshots(), records_);
        }
        if (frame)
          writePng(paths_.frame(frames_++), renderGrains(view.grains, view.scene.cell, view.scene.output.frame_width,
                                                          view.scene.output.colour_by));
      } catch (...) {
        dw_.w.gas = std::move(view.gas);
        throw;
      }
      dw_.w.gas = std::move(view.gas);
    }
    if (snap) snapshot_step_ = s;
    if (frame) frame_step_ = s;
  }

 private:
  DistributedWorld &dw_;
  RunPaths paths_;
  OutputPlan plan_;
  bool root_;
  std::unique_ptr<SeriesWriter> series_;
  std::vector<SnapshotRecord> records_;
  int frames_ = 0;
  int64_t series_step_ = -1, snapshot_step_ = -1, frame_step_ = -1;
};

}  // namespace

int runDistributed(const Scene &scene, Grains initial, const std::filesystem::path &dir, const RankComm &comm,
                   const DistributedRunOptions &opts) {
  const auto t0 = Clock::now();
  DistributedWorld dw = makeDistributedWorld(scene, std::move(initial), comm);
  RankZeroOutputs out(dw, dir);
  std::ostream *log = comm.rank() == 0 ? opts.log : nullptr;
  const int64_t end = out.plan().end_step;
  out.write(dw.w.step >= end);
  auto t_progress = Clock::now();
  int64_t progress_step = dw.w.step;
  int64_t capped = 0, pressure_failed = 0, sweeps = 0;
  double exchange_s = 0;
  int rc = 0;
  while (dw.w.step < end) {
    stepDistributed(dw);
    const StepProfile &prof = dw.w.profile;
    sweeps += prof.sweeps;
    exchange_s += dw.stats.exchange_seconds;
    if (!prof.contacts_converged) ++capped;
    if (!prof.pressure_ok) ++pressure_failed;
    if (prof.first_non_finite >= 0) {
      if (log) *log << fmt::format("gasgrain: the state became non-finite in step {} (t = {:.9g} s); stopped\n", dw.w.step, dw.w.t);
      rc = 4;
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
  }
  // Per-rank figures for the summary (docs/SCALING.md): grains, ghosts, rows, messages and bytes.
  struct RankLine {
    double owned, ghosts, border_rows, interior_rows, messages, bytes, exchange_s;
  };
  const RankLine mine{static_cast<double>(dw.n_owned),
                      static_cast<double>(dw.stats.ghosts),
                      static_cast<double>(dw.stats.border_rows),
                      static_cast<double>(dw.stats.interior_rows),
                      static_cast<double>(dw.comm.messagesSent()),
                      static_cast<double>(dw.comm.bytesSent()),
                      exchange_s};
  const std::vector<RankLine> lines = comm.gather<RankLine>(std::span<const RankLine>(&mine, 1));
  const uint64_t hash = distributedStateHash(dw);
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  if (log && opts.summary) {
    const int64_t steps = dw.w.step;
    *log << fmt::format("gasgrain: {} at t = {:.9g} s (step {}) on {} ranks in {:.3f} s wall\n",
                        rc == 0 ? "completed" : "stopped", dw.w.t, steps, comm.size(), wall);
    *log << fmt::format("gasgrain:   {} sweeps ({:.1f} per step); {} steps hit contacts.max_sweeps; {} pressure solves failed\n",
                        sweeps, steps > 0 ? static_cast<double>(sweeps) / static_cast<double>(steps) : 0.0, capped, pressure_failed);
    for (std::size_t r = 0; r < lines.size(); ++r) {
      const RankLine &l = lines[r];
      *log << fmt::format("gasgrain:   rank {}: {:.0f} grains, {:.0f} ghosts, {:.0f} border + {:.0f} interior rows (last step); "
                          "sent {:.0f} messages, {:.3f} MB; {:.3f} s in the contact solve's exchanges\n",
                          r, l.owned, l.ghosts, l.border_rows, l.interior_rows, l.messages, l.bytes / 1e6, l.exchange_s);
    }
    *log << fmt::format("gasgrain:   wrote {} series rows, {} snapshots, {} frames to {}\n", out.seriesRows(), out.snapshots(),
                        out.frames(), dir.string());
    *log << fmt::format("gasgrain:   state hash {:#018x}\n", hash) << std::flush;
  }
  return rc;
}

}  // namespace gg
