#pragma once
// Packing generation [docs/MODEL.md §8]: build the initial grains of a packing scene (rain or geometric
// deposition), then run dry contact dynamics until all grains are released and at rest.
#include <functional>

#include "engine/world.hpp"

namespace gg {

struct PackingReport {
  bool at_rest = false;        // the rest criterion was met before rain.max_time
  double t = 0;                // simulated settling time (s)
  int64_t steps = 0;
  double max_speed = 0;        // at the end (m/s)
  double rms_speed = 0;        // at the end; the rest criterion compares it with rain.rest_speed (m/s)
  double packing_fraction = 0; // 2-D disc area / (width x column height) (-)
  double column_height = 0;    // mean height of the top layer (m)
};

// Settles `w` (a dry scene) until at rest; `progress` is called every ~`every` steps.
PackingReport settlePacking(World &w, const std::function<void(const World &)> &progress = {}, int every = 200);
// Packing fraction and column height of grains resting at the bottom of a cell of width W.
void packingStats(const Grains &g, double width, double &fraction, double &height);

}  // namespace gg
