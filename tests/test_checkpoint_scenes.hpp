#pragma once
// The small scenes of the checkpoint and determinism tests: grains on a loose lattice in the lower
// part of a 4.2 mm x 5.6 mm cell, each with a speed of 5 cm/s in its own direction, so that from the
// first steps on grains collide (contacts with impulses, warm starts, many sweeps) and, with gas, the
// grain velocity field drives the pressure. Reordering every 50 steps; gas on a 12 x 16 grid.
#include <cmath>

#include "core/scene.hpp"

namespace gg::testing_scenes {

inline Scene stirred(bool gas, std::size_t count = 300) {
  Scene s;
  s.name = "checkpoint-test";
  s.description = "grains on a loose lattice, stirred";
  s.cell = {0.0042, 0.0056};
  s.grains.source = GrainSource::List;
  const double spacing = 1.1 * s.grains.d_max;
  const int per_row = static_cast<int>((s.cell.width - spacing) / spacing);
  for (std::size_t k = 0; k < count; ++k) {
    const double phase = 2.399963 * static_cast<double>(k);  // golden angle: directions spread evenly
    GrainInit g;
    g.x = spacing * (0.75 + static_cast<double>(k % per_row));
    g.y = spacing * (0.75 + static_cast<double>(k / per_row));
    g.d = s.grains.d_min + (s.grains.d_max - s.grains.d_min) * (0.5 + 0.5 * std::sin(1.7 * static_cast<double>(k)));
    g.vx = 0.05 * std::cos(phase);
    g.vy = 0.05 * std::sin(phase);
    s.grains.list.push_back(g);
  }
  s.grains.count = count;
  s.contacts.reorder_interval = 50;
  s.gas.enabled = gas;
  s.gas.nodes_across = 12;
  s.time.h = 1e-5;
  s.time.end = 1.0;
  return s;
}

}  // namespace gg::testing_scenes
