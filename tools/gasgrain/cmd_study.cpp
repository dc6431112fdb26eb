// `gasgrain study NAME`: runs the member runs of one study (study_plan.hpp) in this process, skipping
// those already complete and continuing interrupted ones from their checkpoints, then analyses them
// (gasgrain analyze's library), writes the study's table (study_table.hpp) and draws its figures
// (tools/plots/plot_study.py, compare_runs.py; ensemble.py: the spread across an ensemble).
// docs/STUDIES.md describes every study.
// Everything that can be refused (the study, --only, --set, a member directory holding another run)
// is checked before anything is written. SIGINT / SIGTERM stop the running member cleanly after its
// current step (outputs and a checkpoint written); `--resume` continues from there.
#include <tbb/global_control.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fmt/format.h>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "io/atomic_file.hpp"
#include "io/json.hpp"
#include "io/run_dir.hpp"
#include "io/scene_file.hpp"
#include "engine/world.hpp"
#include "tools/analysis/analyze_run.hpp"
#include "tools/gasgrain/commands.hpp"
#include "tools/gasgrain/study_plan.hpp"
#include "tools/gasgrain/study_runner.hpp"
#include "tools/gasgrain/study_table.hpp"

namespace gg::cli {

namespace {

namespace fs = std::filesystem;
using namespace gg::study;

constexpr const char *kStudyFile = "study.json";

// The signal that asked the study to stop (0 = none); polled by the running member every step.
std::atomic<int> g_study_stop{0};
extern "C" void onStudyStop(int sig) { g_study_stop.store(sig, std::memory_order_relaxed); }

// SIGINT and SIGTERM set g_study_stop while the study runs; the second one takes the default action.
class StudySignals {
 public:
  StudySignals() {
    g_study_stop.store(0);
    struct sigaction sa{};
    sa.sa_handler = onStudyStop;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESETHAND;
    ::sigaction(SIGINT, &sa, &old_int_);
    ::sigaction(SIGTERM, &sa, &old_term_);
  }
  ~StudySignals() {
    ::sigaction(SIGINT, &old_int_, nullptr);
    ::sigaction(SIGTERM, &old_term_, nullptr);
  }
  StudySignals(const StudySignals &) = delete;
  StudySignals &operator=(const StudySignals &) = delete;

 private:
  struct sigaction old_int_{}, old_term_{};
};

struct StudyArgs {
  std::string name;
  bool small = false;
  std::string out;
  double until = 0;
  int threads = 0;
  bool resume = false, dry_run = false, no_plots = false, quiet = false;
  std::vector<std::string> only, sets;
  int members = 0;  // ensemble: --members (members_given says whether it was given)
  bool members_given = false;
  std::string perturb;  // ensemble: --perturb positions | packing ("" = not given: positions)
};

const char *kindName(StudyKind k) {
  switch (k) {
    case StudyKind::Physics: return "physics";
    case StudyKind::Solvers: return "solvers";
    case StudyKind::Accuracy: return "accuracy";
  }
  return "?";
}

std::string joined(const std::vector<std::string> &v, const char *sep = " ") {
  std::string s;
  for (const std::string &x : v) s += (s.empty() ? "" : sep) + x;
  return s;
}

// The member's overrides as `gasgrain run` would take them.
std::string setsText(const StudyPlan &plan, const StudyMember &m) {
  std::string s;
  for (const auto *list : {&plan.sets, &m.sets})
    for (const std::string &x : *list) s += fmt::format(" --set {}", x);
  return s;
}

Json planJson(const StudyPlan &plan, const StudyArgs &a) {
  Json j = Json::object();
  j.set("kind", "gasgrain-study");
  j.set("format_version", 1);
  j.set("study", plan.name);
  j.set("small", plan.small);
  j.set("type", kindName(plan.kind));
  j.set("summary", plan.summary);
  j.set("until_s", plan.until > 0 ? Json(plan.until) : Json());
  j.set("threads", plan.threads);
  Json sets = Json::array();
  for (const std::string &s : plan.sets) sets.push(s);
  j.set("sets", std::move(sets));
  // The options as given, so that --resume can take those it is not given again.
  Json opts = Json::object();
  opts.set("until_s", a.until > 0 ? Json(a.until) : Json());
  opts.set("threads", a.threads > 0 ? Json(a.threads) : Json());
  Json user_sets = Json::array();
  for (const std::string &s : a.sets) user_sets.push(s);
  opts.set("sets", std::move(user_sets));
  Json only = Json::array();
  for (const std::string &s : a.only) only.push(s);
  opts.set("only", std::move(only));
  opts.set("members", a.members_given ? Json(a.members) : Json());
  opts.set("perturb", a.perturb.empty() ? Json() : Json(a.perturb));
  j.set("options", std::move(opts));
  Json strips = Json::array();
  for (double t : plan.strip_times) strips.push(t);
  j.set("strip_times_s", std::move(strips));
  Json members = Json::array();
  for (const StudyMember &m : plan.members) {
    Json o = Json::object();
    o.set("dir", m.dir);
    o.set("group", m.group);
    o.set("label", m.label);
    o.set("value", m.value);
    o.set("scene", m.scene);
    Json ms = Json::array();
    for (const std::string &s : m.sets) ms.push(s);
    o.set("sets", std::move(ms));
    o.set("threads", memberThreads(plan, m));
    o.set("reference", m.reference);
    o.set("ref_dir", m.ref_dir);
    members.push(std::move(o));
  }
  j.set("members", std::move(members));
  return j;
}

std::string shellQuoted(const std::string &s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// Runs `python3 tools/plots/SCRIPT ARGS`; false (with a message) when python or the script is missing
// or the script fails.
bool runPlotScript(const std::string &script_name, const std::string &args) {
  const fs::path script = analysis::plotsDir() / script_name;
  if (!fs::exists(script)) {
    std::cerr << fmt::format("gasgrain study: warning: {} not found (set GASGRAIN_PLOTS_DIR); no figures\n", script.string());
    return false;
  }
  const std::string py = analysis::findPlotPython();
  if (py.empty()) {
    std::cerr << "gasgrain study: warning: no python3 with matplotlib and numpy (tools/setup.sh, or GASGRAIN_PYTHON); "
                 "no figures\n";
    return false;
  }
  const std::string cmd = fmt::format("{} {} {}", shellQuoted(py), shellQuoted(script.string()), args);
  std::cerr << "study: " << cmd << '\n';
  const int rc = std::system(cmd.c_str());
  if (rc != 0) std::cerr << fmt::format("gasgrain study: warning: {} failed (exit status {})\n", script_name, rc);
  return rc == 0;
}

bool analysisCurrent(const fs::path &run) {
  const fs::path a = run / "analysis" / "summary.json", s = run / kRunSummaryFile;
  std::error_code ec;
  return fs::exists(a) && fs::exists(s) && fs::last_write_time(a, ec) >= fs::last_write_time(s, ec);
}

// --resume without --until, --threads, --set or --only takes them from the study's study.json, so
// that `gasgrain study NAME --resume` continues the study as it was started.
StudyArgs withStoredOptions(StudyArgs a, const Json &study) {
  const Json *o = study.find("options");
  // Another study's options mean nothing here: DIR is refused as holding that study.
  if (!o || study.stringAt("study") != a.name) return a;
  if (a.until == 0 && o->numberAt("until_s") > 0) a.until = o->numberAt("until_s");
  if (a.threads == 0 && o->numberAt("threads") > 0) a.threads = static_cast<int>(o->numberAt("threads"));
  if (a.sets.empty() && o->find("sets"))
    for (const Json &x : o->find("sets")->items()) a.sets.push_back(x.string());
  if (a.only.empty() && o->find("only"))
    for (const Json &x : o->find("only")->items()) a.only.push_back(x.string());
  if (!a.members_given && o->numberAt("members") > 0) {
    a.members = static_cast<int>(o->numberAt("members"));
    a.members_given = true;
  }
  if (const Json *p = o->find("perturb"); a.perturb.empty() && p && p->type() == Json::Type::String) a.perturb = p->string();
  return a;
}

int studyCommand(StudyArgs a) {
  const fs::path dir = a.out.empty() ? fs::path(defaultStudyDir(a.name, a.small)) : fs::path(a.out);
  Json old;  // the study.json already in DIR
  try {
    if (fs::exists(dir / kStudyFile)) old = readJsonFile((dir / kStudyFile).string());
  } catch (const std::exception &e) {
    std::cerr << "gasgrain study: error: " << e.what() << "\n";
    return 2;
  }
  if (a.resume && !old.isNull()) a = withStoredOptions(std::move(a), old);

  // 1. The plan and every member's scene: refused before anything is written.
  StudyPlan plan;
  std::vector<const StudyMember *> runs;
  std::vector<Scene> scenes;
  try {
    StudyOptions o;
    o.name = a.name;
    o.small = a.small;
    o.until = a.until;
    o.threads = a.threads;
    o.sets = a.sets;
    o.only = a.only;
    o.members = a.members;
    o.members_given = a.members_given;
    o.perturb = a.perturb;
    plan = makePlan(o);
    runs = uniqueRuns(plan);
    for (const StudyMember *m : runs) scenes.push_back(memberScene(plan, *m));
  } catch (const SceneError &e) {
    std::cerr << "gasgrain study: error: " << e.what() << "\n";
    return 2;
  } catch (const std::invalid_argument &e) {
    std::cerr << "gasgrain study: error: " << e.what() << "\n";
    return 2;
  }

  // 2. The study directory: new, or (--resume) one of the same study.
  const bool exists = fs::exists(dir) && !(fs::is_directory(dir) && fs::is_empty(dir));
  // A directory without study.json that holds only member directories of this study (a run copied in
  // from another study, e.g. the main run as interface C) is taken as this study with --resume.
  bool members_only = exists && old.isNull() && fs::is_directory(dir);
  if (members_only)
    for (const auto &e : fs::directory_iterator(dir))
      members_only = members_only && e.is_directory() &&
                     std::any_of(runs.begin(), runs.end(), [&](const StudyMember *m) { return m->dir == e.path().filename(); });
  if (exists && !members_only) {
    if (old.isNull()) {
      std::cerr << fmt::format("gasgrain study: error: {} exists and holds no {}: not a study directory; give another --out\n",
                               dir.string(), kStudyFile);
      return 2;
    }
    const bool old_small = old.find("small") && old.find("small")->boolean();
    if (old.stringAt("study") != plan.name || old_small != plan.small) {
      std::cerr << fmt::format("gasgrain study: error: {} holds study '{}'{}, not '{}'{}; give another --out\n", dir.string(),
                               old.stringAt("study"), old_small ? " --small" : "", plan.name,
                               plan.small ? " --small" : "");
      return 2;
    }
    if (!a.resume && !a.dry_run) {
      std::cerr << fmt::format("gasgrain study: error: {} holds this study already: add --resume to continue it (complete "
                               "runs are skipped, interrupted ones continue from their checkpoints), or give another --out\n",
                               dir.string());
      return 2;
    }
  } else if (members_only && !a.resume && !a.dry_run) {
    std::cerr << fmt::format("gasgrain study: error: {} holds runs of this study already: add --resume to use them\n",
                             dir.string());
    return 2;
  } else if (!exists && a.resume && !a.dry_run) {
    std::cerr << fmt::format("gasgrain study: error: --resume: {} holds no study to continue\n", dir.string());
    return 2;
  }

  // 3. Each member's directory: complete, partial, to run, or held by something else.
  std::vector<MemberStatus> status;
  int conflicts = 0;
  for (std::size_t k = 0; k < runs.size(); ++k) {
    status.push_back(inspectMember(dir / runs[k]->dir, scenes[k]));
    if (status.back().state == MemberState::Conflict) {
      ++conflicts;
      std::cerr << fmt::format("gasgrain study: error: member {}: {}\n", runs[k]->dir, status.back().detail);
    }
  }

  if (a.dry_run) {
    std::cout << fmt::format("study {}{}: {}\n", plan.name, plan.small ? " --small" : "", plan.summary);
    std::cout << fmt::format("directory {}; {} runs for {} table rows; {} TBB workers unless a run says otherwise\n",
                             dir.string(), runs.size(), plan.members.size(), plan.threads);
    int64_t total_steps = 0;
    for (std::size_t k = 0; k < runs.size(); ++k) {
      const StudyMember &m = *runs[k];
      const Scene &s = scenes[k];
      const int64_t steps = std::llround(s.time.end / s.time.h);
      const MemberStatus &st = status[k];
      const int64_t left = st.state == MemberState::Complete ? 0 : steps - (st.state == MemberState::Partial ? st.step : 0);
      total_steps += left;
      std::string state = memberStateName(st.state);
      if (st.state == MemberState::Partial) state += fmt::format(" (checkpoint at t = {:.9g} s)", st.t);
      if (st.state == MemberState::Conflict || st.state == MemberState::Restart) state += ": " + st.detail;
      std::cout << fmt::format("  {:<28} {} {}  to t = {} s, h = {} s ({} steps), {} workers  [{}]\n", m.dir, m.scene,
                               setsText(plan, m), s.time.end, s.time.h, steps, memberThreads(plan, m), state);
      std::cout << fmt::format("  {:<28} = gasgrain run {} --out {}{} --until {} --threads {}\n", "", m.scene,
                               (dir / m.dir).string(), setsText(plan, m), s.time.end, memberThreads(plan, m));
    }
    for (const StudyMember &m : plan.members)
      if (std::find_if(runs.begin(), runs.end(), [&](const StudyMember *u) { return u == &m; }) == runs.end())
        std::cout << fmt::format("  row {} / {} is the run {}\n", m.group, m.label, m.dir);
    std::cout << fmt::format("{} steps to run\n", total_steps);
    return conflicts > 0 ? 2 : 0;
  }
  if (conflicts > 0) {
    std::cerr << "gasgrain study: nothing was run; give another --out, or remove the directories named above\n";
    return 2;
  }

  // 4. The runs.
  try {
    fs::create_directories(dir);
    // A --resume with its own --only (one process's share of the members, say) adds them to the stored
    // ones, so that a later --resume without --only covers every member the directory was given.
    StudyArgs stored = a;
    const Json *was = old.isNull() ? nullptr : old.find("options");
    was = was ? was->find("only") : nullptr;
    if (a.resume && was && !a.only.empty()) {
      if (was->items().empty()) stored.only.clear();  // it holds the whole study already
      for (const Json &x : was->items())
        if (!stored.only.empty() && std::find(stored.only.begin(), stored.only.end(), x.string()) == stored.only.end())
          stored.only.push_back(x.string());
    }
    writeTextAtomically(dir / kStudyFile, planJson(plan, stored).dump());
  } catch (const std::exception &e) {
    std::cerr << "gasgrain study: error: " << e.what() << "\n";
    return 1;
  }
  const std::string resume_hint =
      fmt::format("gasgrain study {}{}{} --resume", plan.name, plan.small ? " --small" : "",
                  a.out.empty() ? std::string() : " --out " + shellQuoted(a.out));
  int failed = 0, stopped_by_rule = 0, done = 0, skipped = 0;
  {
    StudySignals signals;
    for (std::size_t k = 0; k < runs.size(); ++k) {
      const StudyMember &m = *runs[k];
      const fs::path run_dir = dir / m.dir;
      const std::string head = fmt::format("study: [{}/{}] {}", k + 1, runs.size(), m.dir);
      if (status[k].state == MemberState::Complete) {
        ++skipped;
        if (!a.quiet) std::cerr << head << ": complete, skipped\n";
        continue;
      }
      if (g_study_stop.load() != 0) break;
      if (!a.quiet)
        std::cerr << fmt::format("{}: {} {}{} to t = {} s on {} workers{}\n", head,
                                 status[k].state == MemberState::Partial ? "continuing" : "running", m.scene,
                                 setsText(plan, m), scenes[k].time.end, memberThreads(plan, m),
                                 status[k].state == MemberState::Partial ? fmt::format(" from t = {:.9g} s", status[k].t) : "")
                  << std::flush;
      try {
        MemberRunOptions ro;
        ro.threads = memberThreads(plan, m);
        ro.log = &std::cerr;
        ro.progress = !a.quiet;
        ro.tty = ::isatty(STDERR_FILENO) != 0;
        ro.stop_signal = &g_study_stop;
        const MemberRunResult r = runMember(run_dir, scenes[k], status[k], ro);
        const Json &s = r.summary;
        std::cerr << fmt::format("{}: {}: {} steps in {:.1f} s wall, {:.3g} ms per step, {:.1f} sweeps and {:.1f} pressure "
                                 "iterations per step\n",
                                 head, r.end, s.numberAt("steps"), s.numberAt("wall_s"), s.numberAt("step_ms_mean"),
                                 s.numberAt("sweeps_mean"), s.numberAt("pressure_iters_mean"))
                  << std::flush;
        if (r.stopped) break;
        if (r.completed) ++done;
        else ++stopped_by_rule;
      } catch (const std::exception &e) {
        ++failed;
        std::cerr << fmt::format("{}: error: {}\n", head, e.what()) << std::flush;
      }
    }
  }
  if (const int sig = g_study_stop.load(); sig != 0) {
    std::cerr << fmt::format("gasgrain study: stopped by signal {}; to continue: {}\n", sig, resume_hint);
    return 128 + sig;
  }

  // 5. Analysis of each complete run (not for the solver study: it compares series.csv only).
  int analysis_failed = 0;
  if (plan.kind != StudyKind::Solvers) {
    for (const StudyMember *m : runs) {
      const fs::path run_dir = dir / m->dir;
      const Json s = readRunSummary(run_dir);
      if (!(s.at("completed") && s.at("completed")->boolean()) || analysisCurrent(run_dir)) continue;
      if (!a.quiet) std::cerr << fmt::format("study: gasgrain analyze {}{}\n", run_dir.string(),
                                             plan.kind == StudyKind::Physics && !a.no_plots ? " --plots" : "");
      try {
        analysis::AnalyzeOptions opt;
        opt.run_dir = run_dir;
        opt.export_grains = plan.kind == StudyKind::Physics;
        opt.log = a.quiet ? nullptr : &std::cerr;
        analysis::analyzeRun(opt);
        if (plan.kind == StudyKind::Physics && !a.no_plots)
          runPlotScript("plot_run.py", shellQuoted((run_dir / "analysis").string()));
      } catch (const std::exception &e) {
        ++analysis_failed;
        std::cerr << fmt::format("gasgrain study: analysis of {} failed: {}\n", run_dir.string(), e.what());
      }
    }
  }

  // 6. The table and the figures.
  bool ensemble_failed = false;
  TableFiles table;
  try {
    table = writeStudyTable(plan, dir);
  } catch (const std::exception &e) {
    std::cerr << "gasgrain study: error: table: " << e.what() << "\n";
    return 1;
  }
  std::cout << table.markdown << "\n";
  std::cout << fmt::format("study: {} runs made, {} skipped (complete), {} failed; table in {} and {}\n", done, skipped,
                           failed + stopped_by_rule, table.csv.string(), table.md.string());
  if (!a.no_plots) {
    if (plan.kind != StudyKind::Physics) {
      runPlotScript("plot_study.py", shellQuoted(dir.string()));
    } else if (plan.ensemble) {
      // The spread across the members (ensemble.json, figures) in the study directory.
      std::vector<std::string> dirs;
      for (const StudyMember *m : runs)
        if (analysisCurrent(dir / m->dir)) dirs.push_back(shellQuoted((dir / m->dir).string()));
      if (dirs.size() >= 2)
        ensemble_failed = !runPlotScript("ensemble.py", fmt::format("--out {} {}", shellQuoted(dir.string()), joined(dirs)));
      else
        std::cerr << fmt::format("gasgrain study: {} analysed member(s): no ensemble summary (it needs 2)\n", dirs.size());
    } else if (runs.size() >= 2) {
      std::vector<std::string> dirs, labels;
      for (const StudyMember *m : runs)
        if (analysisCurrent(dir / m->dir)) {
          dirs.push_back(shellQuoted((dir / m->dir).string()));
          labels.push_back(m->label);
        }
      if (dirs.size() >= 2) {
        std::string strips;
        for (double t : plan.strip_times) strips += fmt::format("{}{}", strips.empty() ? "" : ",", t);
        runPlotScript("compare_runs.py",
                      fmt::format("{} --out {} --labels {} --prefix {}{}", joined(dirs), shellQuoted((dir / "compare").string()),
                                  shellQuoted(joined(labels, ",")), plan.name,
                                  strips.empty() ? "" : " --strip-times " + strips));
      }
    }
  }
  if (failed + analysis_failed > 0 || ensemble_failed) return 1;
  return stopped_by_rule > 0 ? 3 : 0;
}

}  // namespace

void addStudyCommand(CLI::App &app) {
  auto args = std::make_shared<StudyArgs>();
  std::string names;
  for (const auto &[n, d] : studyNames()) names += fmt::format("\n  {:<12} {}", n, d);
  CLI::App *cmd = app.add_subcommand("study", "Run, analyse and tabulate one study of the set (docs/STUDIES.md)");
  cmd->add_option("name", args->name, "The study: main, density, interfaces, restitution, bands, ensemble, solvers, accuracy")
      ->required()
      ->type_name("NAME");
  cmd->add_flag("--small", args->small,
                "The small variant: the ~10k-grain scenes (physics studies); shorter end times (density, interfaces, restitution, bands 0.15 s; solvers 2 ms; accuracy 10 ms)");
  cmd->add_option("--out,-o", args->out, "Study directory [default: studies/NAME, studies/NAME-small with --small]")
      ->type_name("DIR");
  cmd->add_option("--until", args->until, "End every member run at this simulated time (s) instead of the study's default")
      ->type_name("SECONDS");
  cmd->add_option("--threads,-j", args->threads, "TBB workers of each run that does not set its own [default: all cores]")
      ->type_name("N")
      ->check(CLI::Range(1, 4096));
  cmd->add_flag("--resume", args->resume,
                "Continue the study in DIR: complete runs are skipped, interrupted ones continue from their checkpoints");
  cmd->add_flag("--dry-run", args->dry_run,
                "Print the member runs (scene, overrides, directory, steps, state) and exit without running anything");
  cmd->add_option("--only", args->only, "Run and tabulate only these members (directory names, comma-separated)")
      ->type_name("DIR,...")
      ->delimiter(',');
  cmd->add_option("--set", args->sets, "Override a scene field in every member run, before the member's own overrides")
      ->type_name("SECTION.KEY=VALUE")
      ->allow_extra_args(false);
  CLI::Option *members =
      cmd->add_option("--members", args->members, "ensemble: the number of members m01 .. mNN [default: 8]")->type_name("N");
  cmd->add_option("--perturb", args->perturb,
                  "ensemble: what differs between members: positions (every grain moved by 1e-9 d, per-member seeds) "
                  "or packing (another packing drawn from the same distribution: the packing scene with grains.seed = "
                  "k, made once per member and cached) [default: positions]")
      ->type_name("positions|packing")
      ->check(CLI::IsMember({"positions", "packing"}));
  cmd->add_flag("--no-plots", args->no_plots, "No figures and no python (plot_run.py, compare_runs.py, plot_study.py, ensemble.py)");
  cmd->add_flag("--quiet,-q", args->quiet, "No progress lines (the table and errors are still printed)");
  cmd->footer("Studies:" + names +
              "\nEach member is a run directory in DIR (as `gasgrain run` writes it) with run_summary.json; DIR/study.json "
              "holds the plan, DIR/table.csv and table.md the results.\n"
              "Exit codes: 0 done; 1 a run, analysis or table failed; 2 bad input, or DIR holds other runs; 3 a run "
              "stopped on the scene's stop rules; 130/143 stopped by SIGINT/SIGTERM (continue with --resume).\n"
              "Examples:\n"
              "  gasgrain study main --small\n"
              "  gasgrain study solvers --until 0.005 --threads 2\n"
              "  gasgrain study accuracy --dry-run\n"
              "  gasgrain study ensemble --small --members 8\n"
              "  gasgrain study ensemble --small --perturb packing --out runs/ensemble-packings\n"
              "  gasgrain study restitution --small --resume");
  cmd->callback([args, members] {
    args->members_given = members->count() > 0;
    const int rc = studyCommand(*args);  // a copy: --resume may fill options from study.json
    if (rc != 0) throw CLI::RuntimeError(rc);
  });
}

}  // namespace gg::cli
