#include "io/run_dir.hpp"

#include <fmt/format.h>

namespace gg {

namespace fs = std::filesystem;

fs::path RunPaths::frame(int index) const { return frames() / fmt::format("frame_{:06d}.png", index); }

void checkRunDirectory(const fs::path &dir, bool force) {
  std::error_code ec;
  const fs::file_status st = fs::status(dir, ec);
  if (!fs::exists(st)) return;
  if (!fs::is_directory(st)) throw RunDirError(fmt::format("output {} exists and is not a directory", dir.string()));
  if (fs::is_empty(dir, ec)) return;
  if (!force)
    throw RunDirError(fmt::format("output directory {} exists and is not empty (use --force to replace its run)", dir.string()));
  if (!fs::exists(RunPaths(dir).scene()))
    throw RunDirError(fmt::format("output directory {} is not empty and holds no scene.toml: not a gasgrain run directory, "
                                  "--force will not clear it",
                                  dir.string()));
}

void prepareRunDirectory(const fs::path &dir, bool force) {
  const RunPaths p(dir);
  if (force && fs::exists(dir)) {
    for (const fs::path &old : {p.scene(), p.series(), p.snapshots(), p.frames(), dir / "checkpoints"}) fs::remove_all(old);
  }
  fs::create_directories(dir);
}

}  // namespace gg
