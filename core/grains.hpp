#pragma once
// Grain state as contiguous arrays (structure of arrays). The contact solver touches only `v` and
// `inv_mass`; bookkeeping (id, label) is carried along by reordering but read only by outputs.
#include <cstdint>
#include <numbers>
#include <span>
#include <vector>

#include "core/vec2.hpp"

namespace gg {

struct Grains {
  std::vector<Vec2> x;            // centre position (m)
  std::vector<Vec2> v;            // velocity (m/s)
  std::vector<double> radius;     // (m)
  std::vector<double> inv_mass;   // 1/m_i (1/kg); m_i = density * (pi/6) d^3, the sphere [docs/MODEL.md §1]
  std::vector<int32_t> label;     // passive label (banded runs), -1 = none
  std::vector<uint32_t> id;       // stable identity: index in the input; survives spatial reordering
  double density = 1050.0;        // grain material density rho_g (kg/m^3), the same for all grains

  std::size_t size() const { return x.size(); }
  void resize(std::size_t n);
  void add(Vec2 pos, double r, Vec2 vel = {}, int32_t lab = -1);
  // Grain volume V_i taken as the sphere (pi/6) d^3 (m^3) and its mass (kg).
  static double sphereVolume(double r) { return (4.0 / 3.0) * std::numbers::pi * r * r * r; }
  double mass(std::size_t i) const { return 1.0 / inv_mass[i]; }
  double volume(std::size_t i) const { return sphereVolume(radius[i]); }
  // Applies a permutation, or keeps a subset: new index k holds old grain order[k], size order.size().
  void permute(std::span<const uint32_t> order);
};

// Box of the closed cell: walls on x = 0, x = width, y = 0, y = height.
struct CellBox {
  double width = 0.014;   // (m)
  double height = 0.017;  // (m)
};

}  // namespace gg
