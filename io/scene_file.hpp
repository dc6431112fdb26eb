#pragma once
// Scene files (TOML) <-> Scene. Every field has a default (core/scene.hpp) and a unit (docs/SCENE.md).
// Errors are SceneError naming the file, the field, the value, what is allowed and, for unknown
// keys, the nearest known key ("did you mean").
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "core/scene.hpp"

namespace gg {

// A built-in scene name (see builtinScenes) or a path to a .toml file; `overrides` are
// "section.key=value" strings applied after the file (the CLI's --set), each validated like the file.
Scene loadScene(const std::string &name_or_path, const std::vector<std::string> &overrides = {});
// Parses TOML text; `origin` names the file or built-in in error messages.
Scene parseScene(std::string_view toml_text, const std::string &origin,
                 const std::vector<std::string> &overrides = {});
// The resolved scene as TOML, every field written: parseScene(sceneToToml(s)) == s.
std::string sceneToToml(const Scene &s);
// Built-in scenes embedded in the binary: {name, one-line description}.
std::vector<std::pair<std::string, std::string>> builtinScenes();
// The TOML text of a built-in scene; empty when there is none of that name.
std::string_view builtinSceneText(std::string_view name);

}  // namespace gg
