#pragma once
// One member run of a study, in this process: a fresh run through the RunDriver as `gasgrain run`
// makes it, or the continuation of an interrupted one from its checkpoint as `gasgrain run --resume`
// does; then DIR/run_summary.json, the machine-readable summary the study's tables read (the
// driver's own summary goes to stderr only). A member is complete when run_summary.json says so and
// DIR/scene.toml is the member's resolved scene.
#include <atomic>
#include <cstdint>
#include <filesystem>
#include <iosfwd>
#include <string>

#include "core/scene.hpp"
#include "io/json.hpp"

namespace gg::study {

inline constexpr const char *kRunSummaryFile = "run_summary.json";

enum class MemberState {
  Missing,   // no directory, or an empty one: to run
  Complete,  // done with this scene: skipped
  Partial,   // a checkpoint of this scene before its end: continued from it
  Restart,   // a run directory without a usable checkpoint (killed before its first): run again
  Conflict,  // the directory holds something else (another scene, not a run): refused
};
const char *memberStateName(MemberState s);

struct MemberStatus {
  MemberState state = MemberState::Missing;
  int64_t step = 0;     // Partial: the checkpoint's step
  double t = 0;         // Partial: its time (s)
  std::string detail;   // Conflict and Restart: why
};

// Looks only (reads run_summary.json, scene.toml and the checkpoint), writes nothing.
MemberStatus inspectMember(const std::filesystem::path &dir, const Scene &scene);

struct MemberRunOptions {
  int threads = 1;                              // TBB workers for this run
  std::ostream *log = nullptr;                  // progress lines and warnings (stderr)
  bool progress = true;
  bool tty = false;
  const std::atomic<int> *stop_signal = nullptr;  // polled every step (SIGINT, SIGTERM)
};

struct MemberRunResult {
  bool completed = false;   // reached the end time
  bool stopped = false;     // stopped on request (a signal): continue with --resume
  std::string end;          // runEndName()
  Json summary;             // what was written to run_summary.json
};

// Runs (status Missing, Restart) or continues (Partial) the member in `dir` to scene.time.end and
// writes run_summary.json. Throws SceneError, RunDirError, CheckpointError or std::runtime_error.
MemberRunResult runMember(const std::filesystem::path &dir, const Scene &scene, const MemberStatus &status,
                          const MemberRunOptions &opt);

// run_summary.json of `dir` (a Null Json when there is none or it does not parse).
Json readRunSummary(const std::filesystem::path &dir);

}  // namespace gg::study
