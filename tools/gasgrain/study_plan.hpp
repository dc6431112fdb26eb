#pragma once
// The study set of `gasgrain study NAME`: which runs a study is made of. A plan is a pure function of
// the study's options: the same options give the same members, scenes and directories, so a rerun
// finds the runs of the first one. docs/STUDIES.md describes every study.
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "core/scene.hpp"

namespace gg::study {

// What a study does after its runs: the physics studies analyse each run (gasgrain analyze, plots)
// and overlay them; the solver and accuracy studies tabulate cost and differences from a reference.
enum class StudyKind { Physics, Solvers, Accuracy };

// One row of the study's table. Rows whose resolved scene and worker count are the same share one
// run directory (e.g. the accuracy baseline is a row of the contact-tolerance, time-step and grid
// knobs), so a run is made once.
struct StudyMember {
  std::string dir;                // run directory, relative to the study directory
  std::string group;              // table group: "contact solver", "time step", ...; "reference"
  std::string label;              // legend label, e.g. "e = 0.8", "coloured, 2 workers"
  double value = std::numeric_limits<double>::quiet_NaN();  // the knob's setting (accuracy), in its unit
  std::string scene;              // built-in scene name
  std::vector<std::string> sets;  // --set overrides after the study's own, "section.key=value"
  int threads = 0;                // TBB workers of this run; 0 = the study's --threads
  bool reference = false;         // the most accurate run: the others' differences are from it
  std::string ref_dir;            // this row's reference when not the plan's (the finest grid)
};

struct StudyOptions {
  std::string name;
  bool small = false;
  double until = 0;                     // 0: the study's default end time (s)
  int threads = 0;                      // 0: all cores
  std::vector<std::string> sets;        // applied to every member first
  std::vector<std::string> only;        // run only these member directories (empty: all)
  int members = 0;                      // ensemble: number of members; 0 = not given (the default)
  bool members_given = false;           // --members was given (only the ensemble takes it)
  std::string perturb;                  // ensemble: "positions" (default, also "") or "packing"
};

struct StudyPlan {
  std::string name;                     // "solvers"
  bool small = false;
  StudyKind kind = StudyKind::Physics;
  std::string summary;                  // one line: what the study is
  double until = 0;                     // end time of every member (s); 0: each scene's time.end
  int threads = 0;                      // the study's worker count (resolved: never 0)
  std::vector<std::string> sets;        // the study's --set, before each member's own
  std::vector<StudyMember> members;     // table rows, in order
  std::vector<double> strip_times;      // compare_runs.py --strip-times (s); empty: none
  bool ensemble = false;                // after the runs: tools/plots/ensemble.py, not compare_runs.py
  const StudyMember *reference() const;  // nullptr when the plan has none (or --only left it out)
};

// The study directory when --out is not given: studies/NAME, studies/NAME-small.
inline std::string defaultStudyDir(const std::string &name, bool small) {
  return "studies/" + name + (small ? "-small" : "");
}

// The studies, in the order `gasgrain study --help` lists them: {name, one-line description}.
std::vector<std::pair<std::string, std::string>> studyNames();

// Members of `gasgrain study ensemble` when --members is not given.
constexpr int kEnsembleMembers = 8;

// The plan of a study. Throws std::invalid_argument naming the option for an unknown study, an --only
// name that is no member (the valid names listed), a bad --until or --members (or --members for
// another study); SceneError for a bad --set.
StudyPlan makePlan(const StudyOptions &opt);

// The member's resolved scene: its built-in scene, the study's --set, its own overrides, and the
// plan's end time. Throws SceneError.
Scene memberScene(const StudyPlan &plan, const StudyMember &m);
// The member's TBB worker count (its own, else the plan's).
inline int memberThreads(const StudyPlan &plan, const StudyMember &m) { return m.threads > 0 ? m.threads : plan.threads; }

// The members with distinct run directories, in plan order (one per run to make).
std::vector<const StudyMember *> uniqueRuns(const StudyPlan &plan);

}  // namespace gg::study
