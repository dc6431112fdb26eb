// libFuzzer target for the scene-file path: arbitrary bytes -> parseScene (toml++ parse, field
// reading, --set overrides, validateScene) -> sceneToToml -> parseScene again.
//
// Input layout: the bytes up to the first NUL are the TOML text; each further NUL-separated chunk
// (at most kMaxOverrides) is one "section.key=value" override, as the CLI's --set passes them. TOML
// text cannot contain a raw NUL, so the split loses nothing the parser would accept.
//
// Allowed outcomes: a Scene, or gg::SceneError (the documented error of parseScene for bad input;
// toml::parse_error is caught and rethrown as SceneError inside). Anything else is a bug: another
// exception escapes and terminates, a sanitizer fires, or the documented round trip
// parseScene(sceneToToml(s)) == s (engine/io/scene_file.hpp) fails, which aborts.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>
#include <vector>

#include "io/scene_file.hpp"
#include "engine/world.hpp"

namespace {
constexpr std::size_t kMaxOverrides = 4;

[[noreturn]] void bug(const char *what, const std::string &detail) {
  std::fprintf(stderr, "fuzz_scene: %s\n%s\n", what, detail.c_str());
  std::abort();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  const std::string_view in(reinterpret_cast<const char *>(data), size);
  std::size_t nul = in.find('\0');
  const std::string_view text = in.substr(0, nul);
  std::vector<std::string> overrides;
  while (nul != std::string_view::npos && overrides.size() < kMaxOverrides) {
    const std::size_t next = in.find('\0', nul + 1);
    overrides.emplace_back(in.substr(nul + 1, next == std::string_view::npos ? next : next - nul - 1));
    nul = next;
  }

  gg::Scene s;
  try {
    s = gg::parseScene(text, "fuzz.toml", overrides);
  } catch (const gg::SceneError &e) {
    if (std::string_view(e.what()).empty()) bug("SceneError with an empty message", "");
    return 0;
  }

  // A scene that was accepted must survive its own resolved TOML (what a run directory stores and
  // `gasgrain run --resume` reads back), bit for bit.
  const std::string written = gg::sceneToToml(s);
  gg::Scene again;
  try {
    again = gg::parseScene(written, "round trip");
  } catch (const gg::SceneError &e) {
    bug("an accepted scene is refused when read back from sceneToToml", std::string(e.what()) + "\n--- text:\n" + written);
  }
  const std::string rewritten = gg::sceneToToml(again);
  if (rewritten != written)
    bug("sceneToToml(parseScene(sceneToToml(s))) != sceneToToml(s)", "--- first:\n" + written + "\n--- second:\n" + rewritten);
  return 0;
}
