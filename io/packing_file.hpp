#pragma once
// Packing files (HDF5, format in docs/OUTPUTS.md): the settled grains of a packing scene with their
// contact impulses and the metadata of the scene that made them. Making a packing and the cache of
// built-in packings are the run driver's (tools/driver/initial_grains.hpp).
#include <cstdint>
#include <filesystem>
#include <functional>
#include <iosfwd>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "core/grains.hpp"
#include "engine/packing.hpp"
#include "core/scene.hpp"

namespace gg {

// Bumped whenever the layout changes; a file of another version is refused (or, in the cache, remade).
inline constexpr int64_t kPackingFormatVersion = 1;

// A packing file that cannot be used: what() names the file and the reason.
struct PackingFileError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct PackingMeta {
  int64_t format_version = kPackingFormatVersion;
  double cell_width = 0, cell_height = 0;  // cell of the packing scene (m)
  double density = 0;                      // grain material density (kg/m^3)
  uint64_t seed = 0;                       // grains.seed of the packing scene (-)
  uint64_t count = 0;                      // grains in the file (-)
  double d_min = 0, d_max = 0;             // diameter range of the packing scene (m)
  std::string source_scene;                // name of the scene that made the packing
  uint64_t scene_text_hash = 0;            // FNV-1a of the scene's text (+ overrides): detects a stale cache
  std::string scene_toml;                  // the resolved packing scene (provenance)
  double packing_fraction = 0;             // 2-D disc area / (width x column height) (-)
  double column_height = 0;                // mean height of the top layer (m)
  double settle_time = 0;                  // simulated settling time (s)
  int64_t settle_steps = 0;                // (-)
  bool at_rest = false;                    // the rest criterion was met
};

// Contact impulses of the last settling step: pairs (i, j) of grain indices in file order, j < 0 a
// wall (core/contact_rows.hpp WallId), p the normal impulse (N s).
struct PackingContacts {
  std::vector<int32_t> i, j;
  std::vector<double> p;
};

struct Packing {
  Grains grains;               // x, radius and (when has_velocity) v; ids are the file order
  bool has_velocity = false;
  PackingContacts contacts;
  PackingMeta meta;
};

struct World;

// The packing of a settled world: grains in the world's array order, contacts from its last rows.
Packing packingFromWorld(const World &w, const PackingReport &rep, uint64_t scene_text_hash, bool with_velocity = true);
// Writes atomically (temp file + rename). Throws PackingFileError.
void savePacking(const std::filesystem::path &path, const Packing &p);
// Reads and checks a packing file: format version, every array present and of the same length,
// contact indices in range. Throws PackingFileError naming the file and what is wrong.
Packing loadPacking(const std::filesystem::path &path);

}  // namespace gg
