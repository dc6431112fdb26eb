// gasgrain run [SCENE] --out DIR: validates everything (scene, packing, grains, the output directory)
// before anything is written, then hands a World to the RunDriver (engine/io/run_driver.hpp).
#include <tbb/global_control.h>
#include <unistd.h>

#include <cmath>
#include <fmt/format.h>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "engine/io/packing_file.hpp"
#include "engine/io/run_dir.hpp"
#include "engine/io/run_driver.hpp"
#include "engine/io/scene_file.hpp"
#include "engine/world.hpp"
#include "tools/gasgrain/commands.hpp"

namespace gg::cli {

namespace {

// The scene `gasgrain run` runs when no SCENE is given. The one place that names it.
constexpr const char *kDefaultRunScene = "flip-small";

struct RunArgs {
  std::string scene = kDefaultRunScene;
  std::string out;
  double until = 0;
  bool has_until = false;
  std::vector<std::string> sets;
  int threads = 0;  // 0 = all cores
  bool force = false, quiet = false;
};

std::string stageList(const World &w) {
  std::string s;
  for (Stage st : composedStages(w)) s += fmt::format("{}{}", s.empty() ? "" : ", ", stageName(st));
  return s;
}

int runCommand(const RunArgs &a) {
  std::optional<tbb::global_control> threads;
  if (a.threads > 0) threads.emplace(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(a.threads));
  const auto workers = tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism);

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
    RunOptions opts;
    opts.log = &std::cerr;
    opts.progress = !a.quiet;
    opts.summary = !a.quiet;
    opts.tty = ::isatty(STDERR_FILENO) != 0;
    RunDriver driver(std::move(world), a.out, opts);
    const World &w = driver.world();
    if (!a.quiet)
      std::cerr << fmt::format("gasgrain: scene '{}': {} grains, {}; stages: {}\n"
                               "gasgrain: to t = {} s with h = {} s ({} steps) on {} TBB workers, outputs in {}\n",
                               w.scene.name, w.grains.size(), w.gas ? "gas on" : "dry", stageList(w), w.scene.time.end,
                               w.scene.time.h, driver.plan().end_step - w.step, workers, a.out)
                << std::flush;
    const RunSummary s = driver.run();
    return (s.end == RunEnd::StoppedOnCap || s.end == RunEnd::StoppedOnPressureFailure) ? 3 : 0;
  } catch (const std::exception &e) {
    std::cerr << "\ngasgrain run: error: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace

void addRunCommand(CLI::App &app) {
  auto args = std::make_shared<RunArgs>();
  CLI::App *cmd = app.add_subcommand("run", "Run a scene and write its outputs to a run directory");
  cmd->add_option("scene", args->scene,
                  fmt::format("Built-in scene name (see `gasgrain scenes`) or path to a .toml scene file "
                              "[default: {}]",
                              kDefaultRunScene))
      ->type_name("SCENE");
  cmd->add_option("--out,-o", args->out,
                  "Run directory to create: scene.toml, series.csv, snapshots/, frames/ (docs/OUTPUTS.md). "
                  "Refused if it exists and is not empty, unless --force")
      ->required()
      ->type_name("DIR");
  cmd->add_option("--until", args->until, "End at this simulated time instead of the scene's time.end (s)")
      ->type_name("SECONDS")
      ->each([args](const std::string &) { args->has_until = true; });
  cmd->add_option("--set", args->sets,
                  "Override a scene field, e.g. --set grains.count=500 --set contacts.restitution=0.8 "
                  "(units as in docs/SCENE.md; repeatable)")
      ->type_name("SECTION.KEY=VALUE")
      ->allow_extra_args(false);
  cmd->add_option("--threads,-j", args->threads, "TBB worker threads [default: all cores]")
      ->type_name("N")
      ->check(CLI::Range(1, 4096));
  cmd->add_flag("--force", args->force,
                "Replace the outputs of an earlier run in DIR (only a directory holding a scene.toml)");
  cmd->add_flag("--quiet,-q", args->quiet, "No progress lines and no summary (warnings and errors still go to stderr)");
  cmd->footer(
      "Every input is validated before DIR is created: a bad scene, packing file or grain gives one error line "
      "and exit code 2, and nothing is written.\n"
      "Progress on stderr every output.progress_interval wall seconds; a summary at the end.\n"
      "Exit codes: 0 done, 1 runtime failure, 2 bad input, 3 stopped by contacts.stop_on_cap or gas.stop_on_failure.\n"
      "Examples:\n"
      "  gasgrain run --out runs/default\n"
      "  gasgrain run dry-small --out runs/tiny --until 0.01 --set grains.count=200 --threads 2\n"
      "  gasgrain run my_scene.toml --out runs/mine --force");
  cmd->callback([args] {
    const int rc = runCommand(*args);
    if (rc != 0) throw CLI::RuntimeError(rc);
  });
}

}  // namespace gg::cli
