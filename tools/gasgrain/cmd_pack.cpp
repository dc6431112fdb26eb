// gasgrain pack SCENE --out FILE.h5: settles a packing scene (rain or deposition, gas off) with
// settlePacking and stores it as a packing file (engine/io/packing_file.hpp, docs/OUTPUTS.md).
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fmt/format.h>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "core/hash.hpp"
#include "core/workers.hpp"
#include "io/atomic_file.hpp"
#include "io/packing_file.hpp"
#include "tools/driver/initial_grains.hpp"
#include "io/scene_file.hpp"
#include "engine/world.hpp"
#include "tools/gasgrain/commands.hpp"

namespace gg::cli {

namespace {
struct PackArgs {
  std::string scene;
  std::string out;
  std::vector<std::string> sets;
  int threads = 0;
  bool force = false, quiet = false;
};

// The text a packing's scene_text_hash is taken of: the built-in scene's text or the file's bytes,
// then each override on its own line. With no overrides, a built-in scene's packing has the hash the
// packing cache ("@name") expects, so `gasgrain pack NAME --out $CACHE/packings/NAME.h5` fills it.
std::string sceneTextForHash(const std::string &scene, const std::vector<std::string> &sets) {
  const bool looks_like_path = scene.find('/') != std::string::npos || scene.ends_with(".toml");
  std::string text;
  if (std::string_view b = builtinSceneText(scene); !looks_like_path && !b.empty()) {
    text = b;
  } else {
    std::ifstream in(scene, std::ios::binary);
    std::ostringstream os;
    os << in.rdbuf();
    text = os.str();
  }
  for (const std::string &s : sets) text += "\n--set " + s;
  return text;
}

int packCommandIn(const PackArgs &a) {
  const std::filesystem::path out = a.out;
  Scene scene;
  try {
    scene = loadScene(a.scene, a.sets);
    std::error_code ec;
    if (std::filesystem::exists(out, ec) && !a.force)
      throw SceneError("--out", a.out, "the file exists (use --force to replace it)");
  } catch (const SceneError &e) {
    std::cerr << "gasgrain pack: error: " << e.what() << "\n";
    return 2;
  }
  const bool tty = ::isatty(STDERR_FILENO) != 0;
  const auto t0 = std::chrono::steady_clock::now();
  auto last = t0;
  bool shown = false;
  PackingProgress progress = [&](const World &w) {
    if (a.quiet) return;
    const auto now = std::chrono::steady_clock::now();
    if (std::chrono::duration<double>(now - last).count() < w.scene.output.progress_interval) return;
    last = now;
    double vmax2 = 0;
    for (const Vec2 &v : w.grains.v) vmax2 = std::max(vmax2, dot(v, v));
    const std::string line = fmt::format(
        "gasgrain pack: t = {:.4f} s  step {}  {} grains  max speed {:.3g} m/s (at rest below {:.3g})  sweeps {}  wall {:.0f} s",
        w.t, w.step, w.grains.size(), std::sqrt(vmax2), w.scene.rain.rest_speed, w.profile.sweeps,
        std::chrono::duration<double>(now - t0).count());
    if (tty) {
      std::cerr << "\r" << line << "\033[K" << std::flush;
      shown = true;
    } else {
      std::cerr << line << "\n" << std::flush;
    }
  };
  try {
    if (!a.quiet)
      std::cerr << fmt::format("gasgrain pack: scene '{}': {} grains in {} m x {} m, settling until the fastest grain is "
                               "below {} m/s (at most {} s simulated)\n",
                               scene.name, scene.grains.count, scene.cell.width, scene.cell.height,
                               scene.rain.rest_speed, scene.rain.max_time)
                << std::flush;
    MadePacking made = makePacking(scene, fnv1a(sceneTextForHash(a.scene, a.sets)), progress);
    if (shown) std::cerr << "\r\033[K";
    if (out.has_parent_path()) std::filesystem::create_directories(out.parent_path());
    savePacking(out, made.packing);
    const PackingReport &r = made.report;
    std::cout << fmt::format("packing file:     {}\n", out.string())
              << fmt::format("grains:           {}\n", made.packing.grains.size())
              << fmt::format("packing fraction: {:.4f}\n", r.packing_fraction)
              << fmt::format("column height:    {:.4f} mm\n", r.column_height * 1e3)
              << fmt::format("settle time:      {:.4f} s simulated ({} steps), {}\n", r.t, r.steps,
                             r.at_rest ? "at rest" : "NOT at rest (rain.max_time reached)")
              << fmt::format("wall time:        {:.1f} s\n", made.wall_seconds) << std::flush;
    if (!r.at_rest)
      std::cerr << fmt::format("gasgrain pack: warning: the packing did not come to rest within rain.max_time = {} s "
                               "(max speed {:.3g} m/s); saved anyway, at_rest = 0 in the file\n",
                               scene.rain.max_time, r.max_speed);
  } catch (const SceneError &e) {
    if (shown) std::cerr << "\n";
    std::cerr << "gasgrain pack: error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception &e) {
    if (shown) std::cerr << "\n";
    std::cerr << "gasgrain pack: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
int packCommand(const PackArgs &a) {
  return withWorkers(a.threads, [&] { return packCommandIn(a); });
}

}  // namespace

void addPackCommand(CLI::App &app) {
  auto args = std::make_shared<PackArgs>();
  CLI::App *cmd = app.add_subcommand("pack", "Settle a packing scene (gas off) and store it as a packing file");
  cmd->add_option("scene", args->scene, "Packing scene: built-in name (e.g. pack-paper, pack-small) or .toml path")
      ->required()
      ->type_name("SCENE");
  cmd->add_option("--out,-o", args->out, "Packing file to write (HDF5, docs/OUTPUTS.md); refused if it exists, unless --force")
      ->required()
      ->type_name("FILE.h5");
  cmd->add_option("--set", args->sets, "Override a scene field, e.g. --set grains.count=2000 (repeatable)")
      ->type_name("SECTION.KEY=VALUE")
      ->allow_extra_args(false);
  cmd->add_option("--threads,-j", args->threads, "TBB worker threads [default: all cores]")
      ->type_name("N")
      ->check(CLI::Range(1, 4096));
  cmd->add_flag("--force", args->force, "Replace FILE.h5 if it exists");
  cmd->add_flag("--quiet,-q", args->quiet, "No progress lines");
  cmd->footer(
      "Prints the packing fraction (2-D disc area / width x column height), the column height (m, printed in mm), the "
      "simulated settle time (s) and the wall time (s).\n"
      "Scenes with grains.packing_file = \"@NAME\" use the packing of built-in scene NAME from the cache "
      "($GASGRAIN_CACHE/packings, default ~/.cache/gasgrain/packings), made on first use; this command makes one explicitly.\n"
      "Examples:\n"
      "  gasgrain pack pack-small --out packings/small.h5\n"
      "  gasgrain pack pack-paper --out ~/.cache/gasgrain/packings/pack-paper.h5   # the paper's 160k packing\n"
      "  gasgrain pack pack-small --out /tmp/p.h5 --set grains.count=2000 --threads 2");
  cmd->callback([args] {
    const int rc = packCommand(*args);
    if (rc != 0) throw CLI::RuntimeError(rc);
  });
}

}  // namespace gg::cli
