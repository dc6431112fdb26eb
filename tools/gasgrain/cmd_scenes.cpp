// gasgrain scenes [NAME]: lists the built-in scenes, or prints one's TOML (as embedded, or with
// --resolved every field after defaults and --set overrides).
#include <fmt/format.h>

#include <algorithm>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "io/scene_file.hpp"
#include "engine/world.hpp"
#include "tools/gasgrain/commands.hpp"

namespace gg::cli {

namespace {
struct ScenesArgs {
  std::string name;
  bool resolved = false;
  std::vector<std::string> sets;
};

int scenesCommand(const ScenesArgs &a) {
  const auto scenes = builtinScenes();
  if (a.name.empty()) {
    std::size_t width = 0;
    for (const auto &[n, d] : scenes) width = std::max(width, n.size());
    for (const auto &[n, d] : scenes) std::cout << fmt::format("{:<{}}  {}\n", n, width, d);
    return 0;
  }
  if (!a.resolved) {
    if (!a.sets.empty()) {
      std::cerr << "gasgrain scenes: error: --set needs --resolved (the embedded text is printed as is)\n";
      return 2;
    }
    const std::string_view text = builtinSceneText(a.name);
    if (text.empty()) {
      std::string list;
      for (const auto &[n, d] : scenes) list += (list.empty() ? "" : ", ") + n;
      std::cerr << fmt::format("gasgrain scenes: error: no built-in scene '{}'; built-in scenes: {}\n", a.name, list);
      return 2;
    }
    std::cout << text;
    if (!text.empty() && text.back() != '\n') std::cout << "\n";
    return 0;
  }
  try {
    std::cout << sceneToToml(loadScene(a.name, a.sets));
  } catch (const SceneError &e) {
    std::cerr << "gasgrain scenes: error: " << e.what() << "\n";
    return 2;
  }
  return 0;
}
}  // namespace

void addScenesCommand(CLI::App &app) {
  auto args = std::make_shared<ScenesArgs>();
  CLI::App *cmd = app.add_subcommand("scenes", "List the built-in scenes, or print one's TOML");
  cmd->add_option("name", args->name, "A built-in scene to print (with --resolved also a .toml path)")->type_name("NAME");
  cmd->add_flag("--resolved", args->resolved,
                "Print every field of the scene as it would run (defaults filled in, --set applied), "
                "the form a run writes to DIR/scene.toml");
  cmd->add_option("--set", args->sets, "With --resolved: override a field, as in `gasgrain run`")
      ->type_name("SECTION.KEY=VALUE")
      ->allow_extra_args(false);
  cmd->footer("Fields and their units: docs/SCENE.md. A scene printed here can be saved, edited and run as a file.\n"
              "Examples:\n"
              "  gasgrain scenes\n"
              "  gasgrain scenes flip-small > my_flip.toml\n"
              "  gasgrain scenes dry-small --resolved --set grains.count=500");
  cmd->callback([args] {
    const int rc = scenesCommand(*args);
    if (rc != 0) throw CLI::RuntimeError(rc);
  });
}

}  // namespace gg::cli
