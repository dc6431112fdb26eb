#pragma once
// The run loop of `gasgrain run`, outside the engine and outside main: steps a World to its end
// time and writes the run directory's outputs on a plan fixed in whole steps. No globals: all state
// of a run is in the RunDriver, so a checkpoint can save it and --resume can rebuild it (the plan is
// a pure function of the scene and the step, the counters are plain members), and a signal handler
// only has to set the flag that RunOptions::stop_signal points to (or call requestStop()).
// Checkpoints (io/checkpoint.hpp) go to DIR/checkpoints/ every output.checkpoint_interval
// wall seconds and at the end of every run, whatever ended it.
#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <iosfwd>
#include <memory>
#include <string>
#include <vector>

#include "engine/world.hpp"
#include "io/run_dir.hpp"
#include "io/run_record.hpp"
#include "io/snapshot.hpp"

namespace gg {

class SeriesWriter;

// Which steps write which output. Intervals are rounded to whole steps of scene.time.h; the first
// step of a run and its last step always write a series row, and a snapshot and a frame when those
// outputs are on at all.
struct OutputPlan {
  int64_t end_step = 0;         // llround(time.end / h)
  int64_t series_every = 0;     // 0 = only the first and last rows
  int64_t snapshot_every = 0;   // 0 = none on an interval
  int64_t frame_every = 0;      // 0 = no frames
  std::vector<int64_t> snapshot_steps;  // output.snapshot_times as steps, sorted, <= end_step
  static OutputPlan fromScene(const Scene &s);
  bool snapshotsOn() const { return snapshot_every > 0 || !snapshot_steps.empty(); }
  bool framesOn() const { return frame_every > 0; }
  bool seriesDue(int64_t step) const;
  bool snapshotDue(int64_t step) const;
  bool frameDue(int64_t step) const;
};

struct RunOptions {
  std::ostream *log = nullptr;  // progress, warnings and the summary (stderr); null = silent
  bool progress = true;         // progress lines every output.progress_interval wall seconds
  bool summary = true;          // the summary at the end
  bool tty = false;             // progress line overwritten in place (\r) instead of new lines
  // Polled once per step: non-zero (the number of the signal that asked, by convention) ends the run
  // like requestStop(). Points at the CLI's signal flag; null = none.
  const std::atomic<int> *stop_signal = nullptr;
};


// Where a resumed run picks its outputs up: the checkpoint's DriverState and series.csv's length
// then (rows after it were written after the checkpoint and are cut off).
struct ResumePoint {
  DriverState state;
  std::uintmax_t series_bytes = 0;
};

class RunDriver {
 public:
  // `dir` must have been prepared (prepareRunDirectory); `world` is validated (makeWorld).
  RunDriver(World world, const std::filesystem::path &dir, RunOptions opts);
  // A resumed run: `world` restored from a checkpoint (restoreWorld), whose outputs in `dir` were
  // checked (checkRunOutputs). Outputs continue the earlier ones; none already written is rewritten
  // except those of steps after the checkpoint, which the resumed run writes again identically.
  RunDriver(World world, const std::filesystem::path &dir, RunOptions opts, ResumePoint resume);
  ~RunDriver();
  RunDriver(const RunDriver &) = delete;
  RunDriver &operator=(const RunDriver &) = delete;

  // Writes scene.toml, the series header and the outputs due at the current step.
  void start();
  // One step and the outputs due after it; false once the run has ended (end time, a stop rule, or
  // requestStop()), the outputs of the last step written.
  bool advance();
  // Final outputs (if not yet written for the last step) and the summary.
  RunSummary finish();
  // start(), advance() until false, finish().
  RunSummary run();
  // Ends the run after the current step (safe to call from another thread or a signal handler).
  void requestStop() { stop_requested_.store(true, std::memory_order_relaxed); }
  // Writes a checkpoint of the current step now (also done on the interval and by finish()).
  void writeCheckpointNow();
  std::filesystem::path checkpointPath() const;
  int64_t checkpointStep() const { return checkpoint_step_; }  // -1: none written by this driver

  const World &world() const { return w_; }
  const OutputPlan &plan() const { return plan_; }
  const DriverState &state() const { return st_; }

 private:
  using Clock = std::chrono::steady_clock;
  struct Reporter;  // rate-limited warnings of one kind of incident

  void writeOutputs(bool last);
  void progressLine(bool force);
  void clearProgress();
  void warn(Reporter &r, const std::string &detail);  // counts an incident; prints it unless rate-limited
  void end(RunEnd why, std::string reason);
  std::string summaryText() const;

  World w_;
  RunPaths paths_;
  RunOptions opts_;
  OutputPlan plan_;
  std::unique_ptr<SeriesWriter> series_;
  DriverState st_;
  RunSummary &sum_ = st_.totals;
  bool started_ = false, ended_ = false;
  std::atomic<bool> stop_requested_{false};
  Clock::time_point t_start_, t_progress_, t_checkpoint_;
  bool resumed_ = false;
  std::uintmax_t resume_series_bytes_ = 0;
  double wall_before_ = 0;        // wall seconds of the segments before a resume (s)
  int64_t checkpoint_step_ = -1;
  int64_t progress_step_ = 0;
  bool progress_shown_ = false;  // a TTY progress line is on screen
  Incidents large_steps_;         // this segment only: not in checkpoints
  std::unique_ptr<Reporter> cap_reporter_, pressure_reporter_, large_step_reporter_;
};

}  // namespace gg
