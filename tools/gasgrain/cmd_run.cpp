// gasgrain run [SCENE] --out DIR: validates everything (scene, packing, grains, the output directory)
// before anything is written, then hands a World to the RunDriver (engine/io/run_driver.hpp).
// gasgrain run --resume DIR: the same for a World restored from DIR's checkpoint (checkpoint.hpp),
// checked (checksum, scene, series.csv) before anything in DIR is touched.
// SIGINT and SIGTERM end a run cleanly after the current step: outputs and a checkpoint are written,
// the exit code is 128 + the signal (130, 143); a second signal kills at once (the checkpoint files
// are replaced atomically, so the previous one survives).
#include <tbb/task_arena.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <csignal>
#include <cstdlib>
#include <cmath>
#include <fmt/format.h>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/workers.hpp"
#include "io/checkpoint.hpp"
#include "io/packing_file.hpp"
#include "tools/driver/initial_grains.hpp"
#include "io/run_dir.hpp"
#include "tools/driver/run_driver.hpp"
#include "io/scene_file.hpp"
#include "engine/world.hpp"
#include "tools/gasgrain/commands.hpp"
#ifdef GASGRAIN_HAVE_MPI
#include "parallel/distributed_world.hpp"
#include "tools/driver/distributed_run.hpp"
#endif

namespace gg::cli {

namespace {

// The scene `gasgrain run` runs when no SCENE is given. The one place that names it.
constexpr const char *kDefaultRunScene = "flip-small";

// The one global a signal handler needs: the number of the signal that asked the run to stop (0 =
// none). A lock-free atomic, so storing to it is async-signal-safe; the driver polls it once per step
// through RunOptions::stop_signal. Nothing else is shared with the handler.
std::atomic<int> g_stop_signal{0};
static_assert(std::atomic<int>::is_always_lock_free);

extern "C" void onStopSignal(int sig) { g_stop_signal.store(sig, std::memory_order_relaxed); }

// SIGINT and SIGTERM set g_stop_signal while a run is in its loop; the earlier handlers come back
// afterwards. SA_RESETHAND: the second signal takes the default action (the user insists).
class StopSignals {
 public:
  StopSignals() {
    g_stop_signal.store(0);
    struct sigaction sa{};
    sa.sa_handler = onStopSignal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESETHAND;
    ::sigaction(SIGINT, &sa, &old_int_);
    ::sigaction(SIGTERM, &sa, &old_term_);
  }
  ~StopSignals() {
    ::sigaction(SIGINT, &old_int_, nullptr);
    ::sigaction(SIGTERM, &old_term_, nullptr);
  }
  StopSignals(const StopSignals &) = delete;
  StopSignals &operator=(const StopSignals &) = delete;

 private:
  struct sigaction old_int_{}, old_term_{};
};

struct RunArgs {
  std::string scene = kDefaultRunScene;
  bool has_scene = false;
  std::string out;
  std::string resume;  // run directory to resume; empty = a new run
  double until = 0;
  bool has_until = false;
  std::vector<std::string> sets;
  int threads = 0;  // 0 = all cores
  bool force = false, quiet = false;
};

std::string stageList(const World &w) {
  std::string s;
  for (Stage st : composedStages(w)) s += fmt::format("{}{}", s.empty() ? "" : ", ", stageName(st));
  // The coloured sweep's kernel is picked for the CPU at run time; say which, as it sets the speed.
  if (const auto *gs = std::get_if<ColouredGS>(&w.contacts.solver))
    s += fmt::format(" (coloured sweep: {} kernel)", sweepKernelName(gs->kernel()));
  return s;
}

int runDriver(RunDriver &driver, const std::string &dir) {
  const RunSummary s = [&] {
    StopSignals signals;
    return driver.run();
  }();
  if (s.end == RunEnd::StopRequested) {
    const int sig = g_stop_signal.load();
    std::cerr << fmt::format("gasgrain: to continue from the checkpoint at step {}: gasgrain run --resume '{}'\n",
                             s.checkpoint_step, dir)
              << std::flush;
    return sig > 0 ? 128 + sig : 130;
  }
  if (s.end == RunEnd::StoppedOnNonFinite) return 4;
  return (s.end == RunEnd::StoppedOnCap || s.end == RunEnd::StoppedOnPressureFailure) ? 3 : 0;
}

RunOptions runOptions(const RunArgs &a) {
  RunOptions opts;
  opts.log = &std::cerr;
  opts.progress = !a.quiet;
  opts.summary = !a.quiet;
  opts.tty = ::isatty(STDERR_FILENO) != 0;
  opts.stop_signal = &g_stop_signal;
  return opts;
}

// gasgrain run --resume DIR [--until T]: the checkpoint, DIR/scene.toml and series.csv are checked
// before anything is written; a bad one is refused with exit code 2 and DIR stays as it was.
int resumeCommand(const RunArgs &a, std::size_t workers) {
  const std::filesystem::path dir = a.resume;
  std::optional<World> world;
  ResumePoint resume;
  try {
    if (a.has_scene || !a.out.empty() || !a.sets.empty() || a.force)
      throw SceneError("--resume", a.resume, "takes no SCENE, --out, --set or --force: the run directory holds them");
    if (!std::filesystem::is_directory(dir))
      throw CheckpointError(fmt::format("{}: not a run directory", dir.string()));
    const std::filesystem::path file = checkpointFile(dir);
    if (!std::filesystem::exists(file) && std::filesystem::exists(dir / "checkpoints" / "ranks.json"))
      throw CheckpointError(fmt::format("{}: the run was distributed (checkpoints/ranks.json): resume it with mpirun -np N "
                                        "gasgrain run --resume '{}' (N > 1, any number)",
                                        dir.string(), dir.string()));
    if (!std::filesystem::exists(file)) {
      const std::filesystem::path prev = checkpointPrevFile(dir);
      throw CheckpointError(std::filesystem::exists(prev)
                                ? fmt::format("{}: missing, but {} is there: rename it to checkpoint.bin to resume from it",
                                              file.string(), prev.string())
                                : fmt::format("{}: missing: no checkpoint to resume from", file.string()));
    }
    Checkpoint c = readCheckpoint(file);
    Scene scene = loadScene((dir / "scene.toml").string());
    if (a.has_until) {
      if (!(a.until > 0) || !std::isfinite(a.until))
        throw SceneError("--until", fmt::format("{}", a.until), "must be a positive, finite end time (s)");
      scene.time.end = a.until;
    }
    if (std::llround(scene.time.end / scene.time.h) < c.step)
      throw SceneError(a.has_until ? "--until" : "time.end", fmt::format("{}", scene.time.end),
                       fmt::format("the checkpoint is at t = {:.9g} s (step {}): the end time may not lie before it", c.t, c.step));
    world.emplace(restoreWorld(scene, c));
    if (const std::string note = resumeNote(scene, c); !note.empty()) std::cerr << "gasgrain run: note: " << note << "\n";
    checkRunOutputs(dir, c);
    resume.state = std::move(c.driver);
    resume.series_bytes = c.series_bytes;
  } catch (const CheckpointError &e) {
    std::cerr << "gasgrain run: error: cannot resume: " << e.what() << "\n";
    return 2;
  } catch (const SceneError &e) {
    std::cerr << "gasgrain run: error: cannot resume: " << e.what() << "\n";
    return 2;
  } catch (const std::exception &e) {
    std::cerr << "gasgrain run: error: cannot resume: " << e.what() << "\n";
    return 1;
  }

  try {
    RunDriver driver(std::move(*world), dir, runOptions(a), std::move(resume));
    const World &w = driver.world();
    if (!a.quiet)
      std::cerr << fmt::format("gasgrain: resuming '{}' at t = {:.9g} s (step {}): {} grains, {}; to t = {} s ({} steps) "
                               "on {} TBB workers\n",
                               w.scene.name, w.t, w.step, w.grains.size(), w.gas ? "gas on" : "dry", w.scene.time.end,
                               std::max<int64_t>(0, driver.plan().end_step - w.step), workers)
                << std::flush;
    return runDriver(driver, a.resume);
  } catch (const std::exception &e) {
    std::cerr << "\ngasgrain run: error: " << e.what() << "\n";
    return 1;
  }
}

int runCommandIn(const RunArgs &a) {
  const auto workers = static_cast<std::size_t>(tbb::this_task_arena::max_concurrency());
  if (!a.resume.empty()) return resumeCommand(a, workers);
  if (a.out.empty()) {
    std::cerr << "gasgrain run: error: --out DIR is required (or --resume DIR)\n";
    return 2;
  }

  // 1. Everything that can be refused is checked here, before the output directory exists.
  World world;
  try {
    Scene scene = loadScene(a.scene, a.sets);
    if (a.has_until) {
      if (!(a.until > 0) || !std::isfinite(a.until))
        throw SceneError("--until", fmt::format("{}", a.until), "must be a positive, finite end time (s)");
      scene.time.end = a.until;
    }
    checkRunDirectory(a.out, a.force);  // cheap, so before a packing that may take minutes to make
    Grains grains = initialGrains(scene, &std::cerr);
    world = makeWorld(scene, std::move(grains));
  } catch (const SceneError &e) {
    std::cerr << "gasgrain run: error: " << e.what() << "\n";
    return 2;
  } catch (const RunDirError &e) {
    std::cerr << "gasgrain run: error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception &e) {
    std::cerr << "gasgrain run: error: " << e.what() << "\n";
    return 1;
  }

  // 2. Run.
  try {
    prepareRunDirectory(a.out, a.force);
    RunDriver driver(std::move(world), a.out, runOptions(a));
    const World &w = driver.world();
    if (!a.quiet)
      std::cerr << fmt::format("gasgrain: scene '{}': {} grains, {}; stages: {}\n"
                               "gasgrain: to t = {} s with h = {} s ({} steps) on {} TBB workers, outputs in {}\n",
                               w.scene.name, w.grains.size(), w.gas ? "gas on" : "dry", stageList(w), w.scene.time.end,
                               w.scene.time.h, driver.plan().end_step - w.step, workers, a.out)
                << std::flush;
    if (const OverlapRemovalStats &o = w.overlap_removal; !a.quiet && w.scene.grains.overlap_removal > 0)
      std::cerr << fmt::format("gasgrain: initial overlaps removed{}: largest {:.3g} m -> {:.3g} m ({} passes over {} "
                               "rows), grains moved by at most {:.3g} m\n",
                               o.converged ? "" : " (NOT to grains.overlap_removal)", o.overlap_before,
                               o.overlap_after, o.passes, o.rows, o.max_displacement);
    return runDriver(driver, a.out);
  } catch (const std::exception &e) {
    std::cerr << "\ngasgrain run: error: " << e.what() << "\n";
    return 1;
  }
}

#ifdef GASGRAIN_HAVE_MPI
// mpirun -np N gasgrain run ... with N > 1: every rank checks the scene; rank 0 checks the run
// directory and makes the packing (into the cache) before the others read it. A refusal on any
// rank ends all of them with its exit code before anything is written.
int distributedRunCommand(const RunArgs &a, const RankComm &comm) {
  const bool root = comm.rank() == 0;
  int rc = 0;
  std::string message;
  auto attempt = [&](auto &&f) {
    try {
      f();
    } catch (const SceneError &e) {
      rc = 2, message = e.what();
    } catch (const RunDirError &e) {
      rc = 2, message = e.what();
    } catch (const std::exception &e) {
      rc = 1, message = e.what();
    }
  };
  Scene scene;
  Grains grains;
  const bool resume = !a.resume.empty();
  const std::string dir = resume ? a.resume : a.out;
  attempt([&] {
    if (resume) {
      if (a.has_scene || !a.out.empty() || !a.sets.empty() || a.force)
        throw SceneError("--resume", a.resume, "takes no SCENE, --out, --set or --force: the run directory holds them");
      scene = loadScene((std::filesystem::path(a.resume) / "scene.toml").string());
    } else {
      if (a.out.empty()) throw SceneError("--out", "", "is required (or --resume DIR)");
      scene = loadScene(a.scene, a.sets);
    }
    if (a.has_until) {
      if (!(a.until > 0) || !std::isfinite(a.until))
        throw SceneError("--until", fmt::format("{}", a.until), "must be a positive, finite end time (s)");
      scene.time.end = a.until;
    }
    checkDistributable(scene, comm.size());
    if (root && !resume) {
      checkRunDirectory(a.out, a.force);
      grains = initialGrains(scene, &std::cerr);
    }
  });
  rc = static_cast<int>(comm.max(rc));
  if (rc == 0 && !root && !resume) attempt([&] { grains = initialGrains(scene, nullptr); });
  rc = static_cast<int>(comm.max(rc));
  if (rc == 0 && root && !resume) attempt([&] { prepareRunDirectory(a.out, a.force); });
  rc = static_cast<int>(comm.max(rc));
  if (rc != 0) {
    if (!message.empty() && (root || rc != 2))
      std::cerr << fmt::format("gasgrain run: error{}: {}\n", root ? "" : fmt::format(" (rank {})", comm.rank()), message);
    return rc;
  }
  // A speed knob of the one-process sweep: the ranks' sweeps visit every row (the same fixed point).
  if (root && !a.quiet && scene.contacts.enabled && scene.contacts.active_set)
    std::cerr << "gasgrain run: note: contacts.active_set is off on the ranks (a distributed run sweeps every row)\n";
  if (root && !a.quiet && !resume)
    std::cerr << fmt::format("gasgrain: scene '{}': {} grains, {}; to t = {} s with h = {} s on {} MPI ranks of {} TBB "
                             "workers (strips {:.4g} mm wide), outputs in {}\n",
                             scene.name, grains.size(), scene.gas.enabled ? "gas on" : "dry", scene.time.end, scene.time.h,
                             comm.size(), tbb::this_task_arena::max_concurrency(), 1e3 * scene.cell.width / comm.size(), dir)
              << std::flush;
  DistributedRunOptions opts;
  opts.log = &std::cerr;
  opts.progress = opts.summary = !a.quiet;
  if (resume) {
    // A checkpoint set that cannot be resumed is refused on every rank before anything is written.
    try {
      return resumeDistributed(scene, dir, comm, opts).exit_code;
    } catch (const CheckpointError &e) {
      if (root) std::cerr << "gasgrain run: error: cannot resume: " << e.what() << "\n";
      return 2;
    } catch (const SceneError &e) {
      if (root) std::cerr << "gasgrain run: error: cannot resume: " << e.what() << "\n";
      return 2;
    } catch (const std::exception &e) {
      std::cerr << fmt::format("\ngasgrain run: error (rank {}): {}\n", comm.rank(), e.what()) << std::flush;
      comm.abort(1);
    }
  }
  try {
    return runDistributed(scene, std::move(grains), dir, comm, opts).exit_code;
  } catch (const std::exception &e) {
    std::cerr << fmt::format("\ngasgrain run: error (rank {}): {}\n", comm.rank(), e.what()) << std::flush;
    comm.abort(1);
  }
}
#endif

int runCommand(const RunArgs &a) {
#ifdef GASGRAIN_HAVE_MPI
  if (MpiSession::launchedByMpirun()) {
    MpiSession session;
    const RankComm comm;
    if (comm.size() > 1) {
      // Without --threads, the ranks on one machine share its cores instead of each taking all.
      int threads = a.threads;
      if (threads <= 0) {
        const char *local = std::getenv("OMPI_COMM_WORLD_LOCAL_SIZE");
        const int on_node = local ? std::max(1, std::atoi(local)) : 1;
        threads = std::max(1, tbb::info::default_concurrency() / on_node);
      }
      return withWorkers(threads, [&] { return distributedRunCommand(a, comm); });
    }
  }
#endif
  return withWorkers(a.threads, [&] { return runCommandIn(a); });
}

}  // namespace

void addRunCommand(CLI::App &app) {
  auto args = std::make_shared<RunArgs>();
  CLI::App *cmd = app.add_subcommand("run", "Run a scene and write its outputs to a run directory");
  cmd->add_option("scene", args->scene,
                  fmt::format("Built-in scene name (see `gasgrain scenes`) or path to a .toml scene file "
                              "[default: {}]",
                              kDefaultRunScene))
      ->type_name("SCENE")
      ->each([args](const std::string &) { args->has_scene = true; });
  cmd->add_option("--out,-o", args->out,
                  "Run directory to create: scene.toml, series.csv, snapshots/, frames/, checkpoints/ "
                  "(docs/OUTPUTS.md). Refused if it exists and is not empty, unless --force. Required unless --resume")
      ->type_name("DIR");
  cmd->add_option("--resume", args->resume,
                  "Continue the run in DIR from its checkpoint (DIR/checkpoints/checkpoint.bin), bit-identically to "
                  "a run that was never stopped; series.csv is continued from the checkpoint's row. A corrupt or "
                  "truncated checkpoint, or a scene.toml that no longer matches it, is refused (exit 2); only "
                  "gas.lag, gas.refresh_iterations, gas.parallel_solve, contacts.relaxation, contacts.adaptive_relaxation, contacts.active_set and, from one "
                  "Gauss-Seidel solver to another (sequential, coloured, banded, strip), contacts.solver, "
                  "contacts.bands and contacts.max_colours may be edited there (solver knobs: the state then "
                  "differs within the solver tolerances, and the resume says so)")
      ->type_name("DIR");
  cmd->add_option("--until", args->until,
                  "End at this simulated time instead of the scene's time.end (s); with --resume, extends the run")
      ->type_name("SECONDS")
      ->each([args](const std::string &) { args->has_until = true; });
  cmd->add_option("--set", args->sets,
                  "Override a scene field, e.g. --set grains.count=500 --set contacts.restitution=0.8 "
                  "(units as in docs/SCENE.md; repeatable)")
      ->type_name("SECTION.KEY=VALUE")
      ->allow_extra_args(false);
  cmd->add_option("--threads,-j", args->threads, "TBB worker threads [default: all cores; under mpirun, the cores divided among the ranks on the machine]")
      ->type_name("N")
      ->check(CLI::Range(1, 4096));
  cmd->add_flag("--force", args->force,
                "Replace the outputs of an earlier run in DIR (only a directory holding a scene.toml)");
  cmd->add_flag("--quiet,-q", args->quiet, "No progress lines and no summary (warnings and errors still go to stderr)");
  cmd->footer(
      "Every input is validated before DIR is created: a bad scene, packing file or grain gives one error line "
      "and exit code 2, and nothing is written.\n"
      "Progress on stderr every output.progress_interval wall seconds; a summary at the end, with the final state hash.\n"
      "A checkpoint goes to DIR/checkpoints/ every output.checkpoint_interval wall seconds and at the end. SIGINT "
      "(Ctrl-C) or SIGTERM stops after the current step with outputs and a checkpoint written; a second one kills.\n"
      "Exit codes: 0 done, 1 runtime failure, 2 bad input (or a checkpoint that cannot be resumed), 3 stopped by "
      "contacts.stop_on_cap or gas.stop_on_failure, 4 stopped because the state became non-finite (NaN or "
      "infinite; nothing of that step is written and the last checkpoint is kept), 130 stopped by SIGINT, 143 "
      "stopped by SIGTERM.\n"
      "Under mpirun -np N (N > 1; a build with MPI) the run is distributed over N ranks, the cell in vertical "
      "strips: the same outputs from rank 0, a checkpoint file per rank, --resume on the same number of ranks "
      "bit-identical, on another within the solver tolerance; Gauss-Seidel contact solvers only, "
      "each rank running the coloured sweep (docs/SCALING.md). Give each rank its share of the cores with --threads.\n"
      "Examples:\n"
      "  gasgrain run --out runs/default\n"
      "  gasgrain run dry-small --out runs/tiny --until 0.01 --set grains.count=200 --threads 2\n"
      "  gasgrain run my_scene.toml --out runs/mine --force\n"
      "  gasgrain run --resume runs/mine --until 0.5\n"
      "  mpirun -np 2 gasgrain run flip-small --out runs/two-ranks --threads 1");
  cmd->callback([args] {
    const int rc = runCommand(*args);
    if (rc != 0) throw CLI::RuntimeError(rc);
  });
}

}  // namespace gg::cli
