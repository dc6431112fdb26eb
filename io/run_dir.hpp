#pragma once
// The run directory: its layout (one place names every path) and the rules for using a directory
// as a run's output: absent or empty, or with --force an earlier run directory whose outputs are
// removed. checkRunDirectory only looks, so a run can refuse bad input before anything is written.
#include <filesystem>
#include <stdexcept>
#include <string>

namespace gg {

// A directory that may not be used for a run's outputs (exists and is not empty, and no --force).
struct RunDirError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct RunPaths {
  std::filesystem::path dir;
  explicit RunPaths(std::filesystem::path d) : dir(std::move(d)) {}
  std::filesystem::path scene() const { return dir / "scene.toml"; }
  std::filesystem::path series() const { return dir / "series.csv"; }
  std::filesystem::path snapshots() const { return dir / "snapshots"; }
  std::filesystem::path frames() const { return dir / "frames"; }
  std::filesystem::path frame(int index) const;  // frames/frame_NNNNNN.png
};

// Throws RunDirError when `dir` may not be used: it exists and is not a directory, or is a non-empty
// directory and !force, or (force) is non-empty without a scene.toml (not a gasgrain run directory:
// --force never clears a directory gasgrain did not make). Creates nothing.
void checkRunDirectory(const std::filesystem::path &dir, bool force);
// Creates `dir` (and parents); with force, first removes the outputs of the earlier run in it
// (scene.toml, series.csv, snapshots/, frames/, checkpoints/). Call checkRunDirectory first.
void prepareRunDirectory(const std::filesystem::path &dir, bool force);

}  // namespace gg
