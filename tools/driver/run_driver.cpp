#include "tools/driver/run_driver.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <ostream>

#include "io/atomic_file.hpp"
#include "io/checkpoint.hpp"
#include "io/png_frame.hpp"
#include "io/scene_file.hpp"
#include "io/series.hpp"
#include "solvers/contact/contact_error.hpp"

namespace gg {

namespace {
int64_t wholeSteps(double interval, double h) {
  if (!(interval > 0)) return 0;
  return std::max<int64_t>(1, std::llround(interval / h));
}

std::string clockText(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const auto s = static_cast<int64_t>(std::llround(seconds));
  return fmt::format("{}:{:02d}:{:02d}", s / 3600, (s / 60) % 60, s % 60);
}

constexpr int kWarnFirst = 3;           // incidents reported one by one
constexpr double kWarnEverySeconds = 10;   // then at most one line per this many wall seconds
constexpr double kLargeStepFraction = 0.1;  // displacement per step, of the mean diameter, that is warned about
}  // namespace

// --- output plan -----------------------------------------------------------------------------------

OutputPlan OutputPlan::fromScene(const Scene &s) {
  const double h = s.time.h;
  OutputPlan p;
  p.end_step = std::llround(s.time.end / h);
  p.series_every = wholeSteps(s.output.series_interval, h);
  p.snapshot_every = wholeSteps(s.output.snapshot_interval, h);
  p.frame_every = wholeSteps(s.output.frame_interval, h);
  for (double t : s.output.snapshot_times) {
    const int64_t k = std::llround(t / h);
    if (k >= 0 && k <= p.end_step) p.snapshot_steps.push_back(k);
  }
  std::sort(p.snapshot_steps.begin(), p.snapshot_steps.end());
  p.snapshot_steps.erase(std::unique(p.snapshot_steps.begin(), p.snapshot_steps.end()), p.snapshot_steps.end());
  return p;
}

bool OutputPlan::seriesDue(int64_t step) const { return series_every > 0 && step % series_every == 0; }
bool OutputPlan::snapshotDue(int64_t step) const {
  return (snapshot_every > 0 && step % snapshot_every == 0) ||
         std::binary_search(snapshot_steps.begin(), snapshot_steps.end(), step);
}
bool OutputPlan::frameDue(int64_t step) const { return frame_every > 0 && step % frame_every == 0; }

// --- warnings ------------------------------------------------------------------------------------

struct RunDriver::Reporter {
  const char *what;  // "contact solve hit the sweep cap"
  Incidents *stats;
  int64_t unreported = 0;
  Clock::time_point last_line{};

  // Returns the warning line to print now, or an empty string (rate limit).
  std::string record(int64_t step, double t, const std::string &detail) {
    Incidents &s = *stats;
    if (s.count == 0) { s.first_step = step; s.first_t = t; }
    ++s.count;
    s.last_step = step;
    s.last_t = t;
    const auto now = Clock::now();
    if (s.count <= kWarnFirst) {
      last_line = now;
      std::string l = fmt::format("gasgrain: warning: {} at step {}, t = {:.9g} s{}", what, step, t, detail);
      if (s.count == kWarnFirst) l += fmt::format(" (further ones are counted and reported every {} s)", kWarnEverySeconds);
      return l;
    }
    ++unreported;
    if (std::chrono::duration<double>(now - last_line).count() < kWarnEverySeconds) return {};
    last_line = now;
    std::string l = fmt::format("gasgrain: warning: {} {} more times (latest at step {}, t = {:.9g} s{}); {} in all", what,
                                unreported, step, t, detail, s.count);
    unreported = 0;
    return l;
  }
};

// --- driver --------------------------------------------------------------------------------------

RunDriver::RunDriver(World world, const std::filesystem::path &dir, RunOptions opts)
    : w_(std::move(world)), paths_(dir), opts_(opts), plan_(OutputPlan::fromScene(w_.scene)) {
  cap_reporter_ = std::make_unique<Reporter>(Reporter{"contact solve hit the sweep cap", &sum_.sweep_cap});
  pressure_reporter_ = std::make_unique<Reporter>(Reporter{"pressure solve failed", &sum_.pressure_failure});
  large_step_reporter_ = std::make_unique<Reporter>(
      Reporter{"time step too large for the grain speeds", &large_steps_});
}

RunDriver::RunDriver(World world, const std::filesystem::path &dir, RunOptions opts, ResumePoint resume)
    : RunDriver(std::move(world), dir, opts) {
  st_ = std::move(resume.state);  // sum_ refers into st_: still valid
  resumed_ = true;
  resume_series_bytes_ = resume.series_bytes;
  wall_before_ = st_.totals.wall_seconds;
}

RunDriver::~RunDriver() = default;

void RunDriver::warn(Reporter &r, const std::string &detail) {
  const std::string line = r.record(w_.step, w_.t, detail);
  if (!line.empty() && opts_.log) { clearProgress(); *opts_.log << line << "\n" << std::flush; }
}

void RunDriver::start() {
  t_start_ = Clock::now();
  t_checkpoint_ = t_start_;
  writeTextAtomically(paths_.scene(), sceneToToml(w_.scene));
  if (plan_.snapshotsOn()) std::filesystem::create_directories(paths_.snapshots());
  if (plan_.framesOn()) std::filesystem::create_directories(paths_.frames());
  if (resumed_) {
    // Rows after the checkpoint are cut off; the gas-mass reference stays the one of t = 0.
    series_ = std::make_unique<SeriesWriter>(paths_.series(), w_.gas != nullptr, resume_series_bytes_, st_.series_rows);
    // Temporary files of writes that were killed (checkpoint, scene, snapshot or frame).
    for (const std::filesystem::path &d : {paths_.dir, paths_.snapshots(), paths_.frames(), checkpointPath().parent_path()})
      removeAtomicLeftovers(d);
  } else {
    series_ = std::make_unique<SeriesWriter>(paths_.series(), w_.gas != nullptr);
    if (w_.gas) st_.gas_mass0 = w_.gas->gasMass();
  }
  series_->setGasMass0(st_.gas_mass0);
  started_ = true;
  writeOutputs(w_.step >= plan_.end_step);
  if (w_.step >= plan_.end_step) end(RunEnd::Completed, {});
  t_progress_ = Clock::now();  // the first rate excludes the initial outputs
  progress_step_ = w_.step;
}

void RunDriver::end(RunEnd why, std::string reason) {
  ended_ = true;
  sum_.end = why;
  sum_.stop_reason = std::move(reason);
}

bool RunDriver::advance() {
  if (!started_) start();
  if (ended_) return false;
  if (opts_.stop_signal && opts_.stop_signal->load(std::memory_order_relaxed) != 0) requestStop();
  if (stop_requested_.load(std::memory_order_relaxed)) {
    writeOutputs(true);
    end(RunEnd::StopRequested, fmt::format("stop requested at step {}, t = {:.9g} s", w_.step, w_.t));
    return false;
  }
  step(w_);
  ++sum_.steps;
  const StepProfile &prof = w_.profile;
  for (std::size_t k = 0; k < prof.seconds.size(); ++k) sum_.stage_seconds[k] += prof.seconds[k];
  if (prof.first_non_finite >= 0) {
    // Nothing of a diverged state is written: no series row, snapshot, frame or checkpoint, so the
    // outputs and the last checkpoint are those of finite states.
    end(RunEnd::StoppedOnNonFinite,
        fmt::format("{}. Nothing of this step is written; {}. A NaN or infinity in the state is a bug or a scene "
                    "beyond what the scheme resolves: try a smaller time.h",
                    nonFiniteReport(w_),
                    checkpoint_step_ >= 0 ? fmt::format("the checkpoint of step {} is kept", checkpoint_step_)
                                          : std::string("this run segment wrote no checkpoint (an earlier one is kept)")));
    return false;
  }

  bool stop = false;
  // docs/MODEL.md §6: a grain should move <= 2-4 % of d per step; well beyond that the contact and
  // coupling errors grow without any solver failing, so say so (no stop: the results may still do).
  if (prof.max_displacement > kLargeStepFraction * w_.d_mean) {
    warn(*large_step_reporter_,
         fmt::format(": the fastest grain moved {:.3g} m = {:.1f} % of the mean diameter in one step "
                     "(h = {:.3g} s; docs/MODEL.md §6 asks for <= 2-4 %, lower time.h)",
                     prof.max_displacement, 100.0 * prof.max_displacement / w_.d_mean, w_.scene.time.h));
  }
  if (!prof.contacts_converged) {
    warn(*cap_reporter_, fmt::format(" ({} sweeps, residual {:.3g} > tolerance {:.3g}); the step goes on with the "
                                     "impulses of the last sweep: raise contacts.max_sweeps, or set "
                                     "contacts.stop_on_cap = true to stop there",
                                     prof.sweeps, prof.residual, w_.scene.contacts.tolerance));
    if (w_.scene.contacts.stop_on_cap && !stop) {
      stop = true;
      end(RunEnd::StoppedOnCap, fmt::format("the contact solve hit the sweep cap at step {}, t = {:.9g} s, and "
                                            "contacts.stop_on_cap = true", w_.step, w_.t));
    }
  }
  if (!prof.pressure_ok) {
    warn(*pressure_reporter_, prof.pressure_message.empty() ? std::string() : ": " + prof.pressure_message);
    if (w_.scene.gas.stop_on_failure && !stop) {
      stop = true;
      end(RunEnd::StoppedOnPressureFailure, fmt::format("the pressure solve failed at step {}, t = {:.9g} s, and "
                                                        "gas.stop_on_failure = true", w_.step, w_.t));
    }
  }
  const bool last = stop || w_.step >= plan_.end_step;
  writeOutputs(last);
  if (!stop && last) end(RunEnd::Completed, {});
  // A periodic checkpoint (finish() writes the last one). A failed write is a warning: the run and
  // the previous checkpoint go on.
  const double every = w_.scene.output.checkpoint_interval;
  if (!ended_ && every > 0 && std::chrono::duration<double>(Clock::now() - t_checkpoint_).count() >= every) {
    try {
      writeCheckpointNow();
    } catch (const std::exception &e) {
      t_checkpoint_ = Clock::now();
      if (opts_.log) { clearProgress(); *opts_.log << "gasgrain: warning: checkpoint not written: " << e.what() << "\n" << std::flush; }
    }
  }
  progressLine(false);
  return !ended_;
}

std::filesystem::path RunDriver::checkpointPath() const { return checkpointFile(paths_.dir); }

void RunDriver::writeCheckpointNow() {
  if (!series_) throw std::logic_error("RunDriver::writeCheckpointNow before start()");
  st_.totals.wall_seconds = wall_before_ + std::chrono::duration<double>(Clock::now() - t_start_).count();
  writeCheckpoint(checkpointPath(), checkpointPrevFile(paths_.dir), w_, st_, std::filesystem::file_size(paths_.series()));
  checkpoint_step_ = w_.step;
  t_checkpoint_ = Clock::now();
}

void RunDriver::writeOutputs(bool last) {
  const int64_t s = w_.step;
  if ((plan_.seriesDue(s) || last || s == 0) && st_.series_step != s) {
    series_->append(observe(w_));
    st_.series_step = s;
    st_.series_rows = series_->rows();
  }
  if (plan_.snapshotsOn() && (plan_.snapshotDue(s) || last) && st_.snapshot_step != s) {
    st_.snapshots.push_back(writeSnapshot(paths_.snapshots(), static_cast<int>(st_.snapshots.size()), w_));
    writeSnapshotSeries(paths_.snapshots(), st_.snapshots);
    st_.snapshot_step = s;
  }
  if (plan_.framesOn() && (plan_.frameDue(s) || last) && st_.frame_step != s) {
    writePng(paths_.frame(st_.frames++), renderGrains(w_.grains, w_.scene.cell, w_.scene.output.frame_width,
                                                        w_.scene.output.colour_by));
    st_.frame_step = s;
  }
}

void RunDriver::clearProgress() {
  if (progress_shown_ && opts_.log) *opts_.log << "\r\033[K";
  progress_shown_ = false;
}

void RunDriver::progressLine(bool force) {
  if (!opts_.log || !opts_.progress) return;
  const auto now = Clock::now();
  const double since = std::chrono::duration<double>(now - t_progress_).count();
  if (!force && since < w_.scene.output.progress_interval) return;
  const double rate = since > 0 ? static_cast<double>(w_.step - progress_step_) / since : 0.0;
  const double end_t = static_cast<double>(plan_.end_step) * w_.scene.time.h;
  const double eta = rate > 0 ? static_cast<double>(plan_.end_step - w_.step) / rate : -1.0;
  const ContactSettings &cs = w_.scene.contacts;
  const std::string relax =
      cs.adaptive_relaxation ? fmt::format(" (w {:.4g})", RelaxationControl::omega(cs.relaxation, w_.contacts.relax.level)) : "";
  const std::string line = fmt::format("gasgrain: t = {:.6g} / {:.6g} s ({:.1f} %)  step {}  {:.0f} steps/s  sweeps {}{}  ETA {}",
                                       w_.t, end_t, end_t > 0 ? 100.0 * w_.t / end_t : 100.0, w_.step, rate,
                                       w_.profile.sweeps, relax, clockText(eta));
  if (opts_.tty) {
    *opts_.log << "\r" << line << "\033[K" << std::flush;
    progress_shown_ = true;
  } else {
    *opts_.log << line << "\n" << std::flush;
  }
  t_progress_ = now;
  progress_step_ = w_.step;
}

RunSummary RunDriver::finish() {
  if (!started_) start();
  const bool diverged = sum_.end == RunEnd::StoppedOnNonFinite;
  if (!diverged) writeOutputs(true);
  clearProgress();
  sum_.final_step = w_.step;
  sum_.final_t = w_.t;
  sum_.series_rows = st_.series_rows;
  sum_.snapshots = st_.snapshots.size();
  sum_.frames = static_cast<std::size_t>(st_.frames);
  if (!diverged) writeCheckpointNow();  // after the last outputs, so that a resume finds them in its DriverState
  sum_.wall_seconds = wall_before_ + std::chrono::duration<double>(Clock::now() - t_start_).count();
  sum_.state_hash = stateHash(w_);
  sum_.checkpoint_step = checkpoint_step_;
  if (opts_.log) {
    if (!sum_.stop_reason.empty()) *opts_.log << "gasgrain: " << sum_.stop_reason << "\n";
    if (opts_.summary) *opts_.log << summaryText();
    *opts_.log << std::flush;
  }
  return sum_;
}

RunSummary RunDriver::run() {
  start();
  while (advance()) {
  }
  return finish();
}

std::string RunDriver::summaryText() const {
  const RunSummary &s = sum_;
  std::string out = fmt::format("gasgrain: {} at t = {:.9g} s (step {}): {} steps in {:.2f} s wall, {:.1f} steps/s\n",
                                runEndName(s.end), w_.t, w_.step, s.steps, s.wall_seconds,
                                s.wall_seconds > 0 ? static_cast<double>(s.steps) / s.wall_seconds : 0.0);
  double in_step = 0;
  for (double v : s.stage_seconds) in_step += v;
  std::string shares;
  for (Stage st : composedStages(w_)) {
    const double v = s.stage_seconds[static_cast<int>(st)];
    shares += fmt::format("{}{} {:.1f} %", shares.empty() ? "" : ", ", stageName(st), in_step > 0 ? 100.0 * v / in_step : 0.0);
  }
  out += fmt::format("gasgrain:   step time {:.2f} s by stage: {}; outputs and the rest {:.2f} s\n", in_step, shares,
                     std::max(0.0, s.wall_seconds - in_step));
  auto incidents = [](const Incidents &i) {
    if (i.count == 0) return std::string("0");
    return fmt::format("{} (first at step {}, t = {:.9g} s; last at step {}, t = {:.9g} s)", i.count, i.first_step, i.first_t,
                       i.last_step, i.last_t);
  };
  out += fmt::format("gasgrain:   contact solves at the sweep cap ({} sweeps): {}\n", w_.scene.contacts.max_sweeps,
                     incidents(s.sweep_cap));
  if (w_.scene.contacts.enabled && !w_.contacts.rows.empty()) {
    // In units of g h, the velocity one step of gravity adds: what the error compares with.
    const ContactError e = contactError(w_.contacts.rows, w_.grains.v, w_.grains.inv_mass);
    const double gh = gravityStepVelocity(w_.scene);
    const std::string rel = gh > 0 ? fmt::format(" = {:.3g} g h", e.max_abs / gh) : std::string();
    out += fmt::format("gasgrain:   contact error of the last step: max {:.3g} m/s{}, rms {:.3g} m/s, "
                       "||r|| / ||q|| {:.3g} (docs/MODEL.md §6.4)\n",
                       e.max_abs, rel, e.rms, e.rel_l2);
  }
  if (const ContactSettings &cs = w_.scene.contacts; cs.adaptive_relaxation) {
    const RelaxationControl &r = w_.contacts.relax;
    out += fmt::format("gasgrain:   adaptive relaxation: w {:.4g} now, {:.4g} to {:.4g} used, {} moves{}\n",
                       RelaxationControl::omega(cs.relaxation, r.level), RelaxationControl::omega(cs.relaxation, r.level_lo),
                       RelaxationControl::omega(cs.relaxation, r.level_hi), r.moves, resumed_ ? " (whole run)" : "");
  }
  if (w_.gas) out += fmt::format("gasgrain:   failed pressure solves: {}\n", incidents(s.pressure_failure));
  if (large_steps_.count > 0)
    out += fmt::format("gasgrain:   steps with a grain moving > {:.0f} % of the mean diameter{}: {}\n",
                       100 * kLargeStepFraction, resumed_ ? " (this segment)" : "", incidents(large_steps_));
  out += fmt::format("gasgrain:   wrote {} series rows, {} snapshots, {} frames to {}\n", series_ ? series_->rows() : 0,
                     st_.snapshots.size(), st_.frames, paths_.dir.string());
  if (checkpoint_step_ >= 0)
    out += fmt::format("gasgrain:   checkpoint at step {} in {}\n", checkpoint_step_, checkpointPath().string());
  out += fmt::format("gasgrain:   state hash {:#018x}\n", stateHash(w_));
  return out;
}

}  // namespace gg
