#include "tools/gasgrain/study_runner.hpp"

#include <fmt/format.h>
#include <sys/resource.h>

#include <cmath>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>

#include "core/workers.hpp"
#include "io/atomic_file.hpp"
#include "io/checkpoint.hpp"
#include "io/packing_file.hpp"
#include "tools/driver/initial_grains.hpp"
#include "io/run_dir.hpp"
#include "tools/driver/run_driver.hpp"
#include "io/scene_file.hpp"
#include "engine/world.hpp"
#include "solvers/contact/contact_error.hpp"

namespace gg::study {

namespace fs = std::filesystem;

namespace {

// CPU seconds of this process so far, user + system, all threads: on a shared machine a steadier
// measure of cost than wall time.
double processCpuSeconds() {
  rusage u{};
  ::getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

std::string slurp(const fs::path &p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The first line where two scene texts differ, for messages ("line 12: 'h = 1e-05' here, ...").
std::string firstDifference(const std::string &have, const std::string &want) {
  std::istringstream a(have), b(want);
  std::string la, lb;
  for (int line = 1;; ++line) {
    const bool ea = !std::getline(a, la), eb = !std::getline(b, lb);
    if (ea && eb) return "identical";
    if (ea != eb || la != lb)
      return fmt::format("line {}: '{}' in the directory, '{}' in this study", line, ea ? "" : la, eb ? "" : lb);
  }
}

}  // namespace

const char *memberStateName(MemberState s) {
  switch (s) {
    case MemberState::Missing: return "to run";
    case MemberState::Complete: return "complete";
    case MemberState::Partial: return "partial";
    case MemberState::Restart: return "to run again";
    case MemberState::Conflict: return "conflict";
  }
  return "?";
}

Json readRunSummary(const fs::path &dir) {
  try {
    if (fs::exists(dir / kRunSummaryFile)) return readJsonFile((dir / kRunSummaryFile).string());
  } catch (const std::exception &) {
  }
  return Json();
}

MemberStatus inspectMember(const fs::path &dir, const Scene &scene) {
  MemberStatus st;
  if (!fs::exists(dir) || (fs::is_directory(dir) && fs::is_empty(dir))) return st;
  if (!fs::is_directory(dir) || !fs::exists(dir / "scene.toml")) {
    st.state = MemberState::Conflict;
    st.detail = fmt::format("{} exists and is not a run directory (no scene.toml)", dir.string());
    return st;
  }
  const std::string want = sceneToToml(scene), have = slurp(dir / "scene.toml");
  const Json summary = readRunSummary(dir);
  if (have == want && summary.at("completed") && summary.at("completed")->boolean()) {
    st.state = MemberState::Complete;
    return st;
  }
  const fs::path ckpt = checkpointFile(dir);
  if (!fs::exists(ckpt)) {
    st.state = MemberState::Restart;
    st.detail = "no checkpoint (stopped before its first one)";
    return st;
  }
  try {
    const Checkpoint c = readCheckpoint(ckpt);
    checkSceneMatches(scene, c);
    const int64_t end_step = std::llround(scene.time.end / scene.time.h);
    if (c.step > end_step) {
      st.state = MemberState::Conflict;
      st.detail = fmt::format("{} ran to t = {} s, beyond this study's end time {} s", dir.string(), c.t, scene.time.end);
      return st;
    }
    st.state = MemberState::Partial;
    st.step = c.step;
    st.t = c.t;
  } catch (const CheckpointError &e) {
    // Another scene (a different --set), or a checkpoint that cannot be read.
    st.state = MemberState::Conflict;
    st.detail = fmt::format("{}: {} ({})", dir.string(), e.what(), firstDifference(have, want));
  }
  return st;
}

namespace {
MemberRunResult runMemberIn(const fs::path &dir, const Scene &scene, const MemberStatus &status,
                            const MemberRunOptions &opt) {
  RunOptions ro;
  ro.log = opt.log;
  ro.progress = opt.progress;
  ro.summary = false;  // the study prints one line per member; the numbers go to run_summary.json
  ro.tty = opt.tty;
  ro.stop_signal = opt.stop_signal;

  std::optional<RunDriver> driver;
  // Counters the RunDriver does not sum: sweeps and pressure iterations per step, over the steps this
  // process made and the earlier segments' (from their run_summary.json, when it ended where the
  // checkpoint is).
  double sweeps_sum = 0, iters_sum = 0;
  int sweeps_max = 0, iters_max = 0;
  int64_t counted = 0, segments = 1;
  double cpu_before = 0;  // CPU seconds of the earlier segments
  if (status.state == MemberState::Partial) {
    Checkpoint c = readCheckpoint(checkpointFile(dir));
    World w = restoreWorld(scene, c);
    if (const std::string note = resumeNote(scene, c); !note.empty())
      std::cerr << "gasgrain study: note: " << dir.string() << ": " << note << "\n";
    checkRunOutputs(dir, c);
    const Json prev = readRunSummary(dir);
    if (prev.numberAt("final_step") == static_cast<double>(c.step)) {
      counted = static_cast<int64_t>(prev.numberAt("counted_steps"));
      sweeps_sum = prev.numberAt("sweeps_sum");
      iters_sum = prev.numberAt("pressure_iters_sum");
      sweeps_max = static_cast<int>(prev.numberAt("sweeps_max"));
      iters_max = static_cast<int>(prev.numberAt("pressure_iters_max"));
      segments = static_cast<int64_t>(prev.numberAt("segments")) + 1;
      cpu_before = prev.numberAt("cpu_s");
      if (!std::isfinite(cpu_before)) cpu_before = 0;
      if (!std::isfinite(sweeps_sum) || !std::isfinite(iters_sum) || counted < 0) {
        counted = 0, sweeps_sum = iters_sum = 0, sweeps_max = iters_max = 0, segments = 2;
      }
    } else {
      segments = 2;
    }
    ResumePoint rp;
    rp.state = std::move(c.driver);
    rp.series_bytes = c.series_bytes;
    driver.emplace(std::move(w), dir, ro, std::move(rp));
  } else {
    const bool force = status.state == MemberState::Restart;
    checkRunDirectory(dir, force);
    Grains grains = initialGrains(scene, opt.log);
    World w = makeWorld(scene, std::move(grains));
    prepareRunDirectory(dir, force);
    if (force) {  // what the study wrote beside the earlier run's outputs
      fs::remove(dir / kRunSummaryFile);
      fs::remove_all(dir / "analysis");
    }
    driver.emplace(std::move(w), dir, ro);
  }

  const double cpu0 = processCpuSeconds();
  driver->start();
  while (true) {
    const int64_t before = driver->world().step;
    const bool more = driver->advance();
    if (driver->world().step != before) {  // a step was taken (the last one ends the run)
      const StepProfile &p = driver->world().profile;
      ++counted;
      sweeps_sum += p.sweeps;
      iters_sum += p.pressure_iterations;
      sweeps_max = std::max(sweeps_max, p.sweeps);
      iters_max = std::max(iters_max, p.pressure_iterations);
    }
    if (!more) break;
  }
  const RunSummary s = driver->finish();
  const double cpu_s = cpu_before + processCpuSeconds() - cpu0;
  const World &w = driver->world();

  Json stages = Json::object();
  double step_s = 0;
  for (int k = 0; k < static_cast<int>(Stage::Count); ++k) {
    stages.set(stageName(static_cast<Stage>(k)), s.stage_seconds[static_cast<std::size_t>(k)]);
    step_s += s.stage_seconds[static_cast<std::size_t>(k)];
  }
  const bool completed = s.end == RunEnd::Completed;
  Json j = Json::object();
  j.set("kind", "gasgrain-study-run");
  j.set("format_version", 1);
  j.set("scene", w.scene.name);
  j.set("end", runEndName(s.end));
  j.set("completed", completed);
  j.set("stop_reason", s.stop_reason);
  j.set("threads", opt.threads);
  j.set("grains", static_cast<double>(w.grains.size()));
  j.set("h_s", w.scene.time.h);
  j.set("steps", static_cast<double>(s.steps));
  j.set("final_step", static_cast<double>(s.final_step));
  j.set("final_t_s", s.final_t);
  j.set("wall_s", s.wall_seconds);
  j.set("cpu_s", cpu_s);
  j.set("step_s", step_s);
  j.set("step_ms_mean", s.steps > 0 ? 1e3 * step_s / static_cast<double>(s.steps) : std::nan(""));
  j.set("stage_s", std::move(stages));
  j.set("segments", static_cast<double>(segments));
  j.set("counted_steps", static_cast<double>(counted));
  j.set("sweeps_sum", sweeps_sum);
  j.set("sweeps_mean", counted > 0 ? sweeps_sum / static_cast<double>(counted) : std::nan(""));
  j.set("sweeps_max", sweeps_max);
  j.set("pressure_iters_sum", iters_sum);
  j.set("pressure_iters_mean", counted > 0 ? iters_sum / static_cast<double>(counted) : std::nan(""));
  j.set("pressure_iters_max", iters_max);
  j.set("sweep_cap_hits", static_cast<double>(s.sweep_cap.count));
  j.set("pressure_failures", static_cast<double>(s.pressure_failure.count));
  j.set("max_sweeps", w.scene.contacts.max_sweeps);
  j.set("state_hash", fmt::format("{:#018x}", s.state_hash));
  // The last step's contact error (docs/MODEL.md §6.4): how well that step's contacts were solved.
  const ContactError ce = contactError(w.contacts.rows, w.grains.v, w.grains.inv_mass);
  const double gh = gravityStepVelocity(w.scene);
  j.set("contact_error_max_m_s", ce.max_abs);
  j.set("contact_error_max_gh", gh > 0 ? ce.max_abs / gh : std::nan(""));
  j.set("contact_error_rms_m_s", ce.rms);
  j.set("contact_error_rel_l2", ce.rel_l2);
  writeTextAtomically(dir / kRunSummaryFile, j.dump());

  MemberRunResult r;
  r.completed = completed;
  r.stopped = s.end == RunEnd::StopRequested;
  r.end = runEndName(s.end);
  r.summary = std::move(j);
  return r;
}
}  // namespace

MemberRunResult runMember(const fs::path &dir, const Scene &scene, const MemberStatus &status,
                          const MemberRunOptions &opt) {
  return withWorkers(opt.threads, [&] { return runMemberIn(dir, scene, status, opt); });
}

}  // namespace gg::study
