#pragma once
// The initial grains of a run: generated from the scene, or a stored packing placed into the cell,
// where "@NAME" names the packing that built-in scene NAME makes. Built-in packings are cached under
// $GASGRAIN_CACHE/packings (default ~/.cache/gasgrain/packings) and made on first use, which runs a
// dry contact-dynamics settling (seconds for pack-small, minutes for pack-paper) and says so on `log`.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <iosfwd>
#include <string>
#include <string_view>

#include "core/grains.hpp"
#include "core/scene.hpp"
#include "engine/packing.hpp"
#include "io/packing_file.hpp"

namespace gg {

struct World;

// Settles a packing scene (source rain, deposit, lattice or list; gas off) with settlePacking.
struct MadePacking {
  Packing packing;
  PackingReport report;
  double wall_seconds = 0;
};
using PackingProgress = std::function<void(const World &)>;
MadePacking makePacking(const Scene &s, uint64_t scene_text_hash, const PackingProgress &progress = {});

// Directory of the packing cache: $GASGRAIN_CACHE/packings, default ~/.cache/gasgrain/packings.
std::filesystem::path packingCacheDir();
// The packing made by a scene whose text is `scene_text`, cached in `cache_file`: loaded when the
// file is current (same format version and scene-text hash), otherwise made (settlePacking), saved and
// returned, with a message on `log` (may be null) saying so and how long it took.
Packing cachedPacking(const std::string &name, std::string_view scene_text, const std::filesystem::path &cache_file,
                      std::ostream *log);

// The packing that built-in scene `name` makes, from the cache (made on first use, as cachedPacking).
// Throws SceneError(field, value, ...) when `name` is no built-in scene or the cache cannot be read
// or written: `field` and `value` are what the caller's input called it.
// seed > 0: scene `name` with grains.seed = seed instead, cached as NAME-seedK.h5 (grains.packing_seed).
Packing builtinPacking(const std::string &name, std::string_view field, const std::string &value, std::ostream *log,
                       uint64_t seed = 0);

// The initial grains of a scene. Source packing: loads grains.packing_file ("@name" = the packing of
// built-in scene `name`, from the cache, made on first use) and places it (placePacking); otherwise
// generateGrains. Throws SceneError (field grains.packing_file) for a missing or bad packing file.
Grains initialGrains(const Scene &s, std::ostream *log);
Grains initialGrains(const Scene &s);  // messages on std::cerr

}  // namespace gg
