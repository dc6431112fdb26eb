#pragma once
// Worlds shared by the contact tests.
#include "core/scene.hpp"
#include "engine/setup.hpp"
#include "engine/world.hpp"

namespace gg::testing_support {

// A deposited heap of 600 grains after 200 steps of settling: impacts and load-bearing networks.
inline World settlingHeap() {
  Scene s;
  s.cell = {4e-3, 6e-3};
  s.grains.source = GrainSource::Deposit;
  s.grains.count = 600;
  World w = makeWorld(s, generateGrains(s));
  for (int k = 0; k < 200; ++k) step(w);
  return w;
}

}  // namespace gg::testing_support
