#include "tools/driver/initial_grains.hpp"
#include "tools/driver/tile_packing.hpp"

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <iostream>

#include "core/hash.hpp"
#include "engine/setup.hpp"
#include "engine/world.hpp"
#include "io/scene_file.hpp"

namespace gg {

MadePacking makePacking(const Scene &s, uint64_t scene_text_hash, const PackingProgress &progress) {
  if (s.grains.source == GrainSource::Packing)
    throw SceneError("grains.source", "packing", "a packing scene makes its grains: rain, deposit, lattice or list");
  if (s.gas.enabled) throw SceneError("gas.enabled", "true", "packings are settled with the gas off [docs/MODEL.md §8]");
  const auto t0 = std::chrono::steady_clock::now();
  World w = makeWorld(s, generateGrains(s));
  MadePacking out;
  out.report = settlePacking(w, progress);
  out.packing = packingFromWorld(w, out.report, scene_text_hash);
  out.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

std::filesystem::path packingCacheDir() {
  std::filesystem::path base;
  if (const char *c = std::getenv("GASGRAIN_CACHE"); c && *c)
    base = c;
  else if (const char *home = std::getenv("HOME"); home && *home)
    base = std::filesystem::path(home) / ".cache" / "gasgrain";
  else
    base = std::filesystem::temp_directory_path() / "gasgrain-cache";
  return base / "packings";
}

Packing cachedPacking(const std::string &name, std::string_view scene_text, const std::filesystem::path &cache_file,
                      std::ostream *log) {
  const uint64_t hash = fnv1a(scene_text);
  std::string why = "missing";
  std::error_code ec;
  if (std::filesystem::exists(cache_file, ec)) {
    try {
      Packing p = loadPacking(cache_file);
      if (p.meta.scene_text_hash == hash) return p;
      why = "stale (the scene '" + name + "' changed since it was made)";
    } catch (const PackingFileError &e) {
      why = std::string("unreadable (") + e.what() + ")";
    }
  }
  const Scene s = parseScene(scene_text, name);
  if (log)
    *log << fmt::format("gasgrain: packing cache {} is {}; making it from scene '{}' ({} grains), once\n",
                        cache_file.string(), why, name, s.grains.count)
         << std::flush;
  auto last = std::chrono::steady_clock::now();
  PackingProgress progress = [&](const World &w) {
    const auto now = std::chrono::steady_clock::now();
    if (!log || std::chrono::duration<double>(now - last).count() < 10.0) return;
    last = now;
    double vmax2 = 0;
    for (const Vec2 &v : w.grains.v) vmax2 = std::max(vmax2, dot(v, v));
    *log << fmt::format("gasgrain:   settling t = {:.4f} s, {} grains, max speed {:.3g} m/s\n", w.t, w.grains.size(),
                        std::sqrt(vmax2))
         << std::flush;
  };
  MadePacking made = makePacking(s, hash, progress);
  std::filesystem::create_directories(cache_file.parent_path(), ec);
  if (ec) throw PackingFileError("cannot create the packing cache " + cache_file.parent_path().string() + ": " + ec.message());
  savePacking(cache_file, made.packing);
  if (log)
    *log << fmt::format("gasgrain: made packing '{}' in {:.1f} s wall ({} grains, packing fraction {:.4f}, column {:.3f} mm{})\n",
                        name, made.wall_seconds, made.packing.grains.size(), made.report.packing_fraction,
                        made.report.column_height * 1e3, made.report.at_rest ? "" : ", NOT at rest")
         << std::flush;
  return std::move(made.packing);
}

Packing builtinPacking(const std::string &name, std::string_view field, const std::string &value, std::ostream *log,
                       uint64_t seed) {
  const std::string_view text = builtinSceneText(name);
  if (text.empty()) throw SceneError(std::string(field), value, "'@name' must name a built-in scene (see gasgrain scenes)");
  try {
    if (seed > 0) {  // the same scene with another seed: its resolved text keys the cache entry
      Scene s = parseScene(text, name);
      s.grains.seed = seed;
      return cachedPacking(name, sceneToToml(s), packingCacheDir() / fmt::format("{}-seed{}.h5", name, seed), log);
    }
    return cachedPacking(name, text, packingCacheDir() / (name + ".h5"), log);
  } catch (const PackingFileError &e) {
    throw SceneError(std::string(field), value, e.what());
  }
}

Grains initialGrains(const Scene &s, std::ostream *log) {
  if (s.grains.source != GrainSource::Packing) {
    if (s.grains.packing_seed > 0)  // checked here, not in validateScene: a scene may carry it for later use
      throw SceneError("grains.packing_seed", std::to_string(s.grains.packing_seed),
                       "needs grains.source = \"packing\" with packing_file = \"@NAME\" (vary grains.seed for "
                       "generated grains)");
    return generateGrains(s);
  }
  const std::string &file = s.grains.packing_file;
  if (file.empty()) throw SceneError("grains.packing_file", "\"\"", "source = packing needs a packing file (a path or @scene)");
  Packing p;
  if (file.front() == '@') {
    p = builtinPacking(file.substr(1), "grains.packing_file", file, log, s.grains.packing_seed);
  } else {
    if (s.grains.packing_seed > 0)
      throw SceneError("grains.packing_seed", std::to_string(s.grains.packing_seed),
                       "needs grains.packing_file = \"@NAME\" (a built-in packing scene to draw anew); a packing file "
                       "is one packing");
    try {
      p = loadPacking(file);
    } catch (const PackingFileError &e) {
      throw SceneError("grains.packing_file", file, e.what());
    }
  }
  Grains g = s.grains.packing_tiles > 1 ? tilePacking(p, s.grains.packing_tiles).grains : std::move(p.grains);
  placePacking(g, s);
  return g;
}

Grains initialGrains(const Scene &s) { return initialGrains(s, &std::cerr); }

}  // namespace gg
