// Range checks of every scene setting (placeholder set; engine/io owns the full list).
#include <fmt/format.h>

#include "engine/setup.hpp"
#include "engine/world.hpp"

namespace gg {

void validateScene(const Scene &s) {
  auto positive = [](const char *f, double v, const char *unit) {
    if (!(v > 0)) throw SceneError(f, fmt::format("{}", v), fmt::format("must be > 0 ({})", unit));
  };
  positive("cell.width", s.cell.width, "m");
  positive("cell.height", s.cell.height, "m");
  positive("time.h", s.time.h, "s");
  positive("grains.d_min", s.grains.d_min, "m");
  if (!(s.grains.d_max >= s.grains.d_min))
    throw SceneError("grains.d_max", fmt::format("{}", s.grains.d_max), "must be >= grains.d_min (m)");
  if (!(s.contacts.restitution >= 0 && s.contacts.restitution <= 1))
    throw SceneError("contacts.restitution", fmt::format("{}", s.contacts.restitution), "must lie in [0, 1] (-)");
}

}  // namespace gg
