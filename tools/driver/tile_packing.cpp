#include "tools/driver/tile_packing.hpp"

#include <algorithm>
#include <cstdint>

namespace gg {

Packing tilePacking(const Packing &pk, int n) {
  const Grains &g = pk.grains;
  double top = 0;
  for (std::size_t i = 0; i < g.size(); ++i) top = std::max(top, g.x[i].y + g.radius[i]);
  Packing out;
  out.meta = pk.meta;
  out.meta.cell_width = n * pk.meta.cell_width;
  out.meta.cell_height = n * pk.meta.cell_height;
  out.grains.density = g.density;
  const auto count = static_cast<int32_t>(g.size());
  for (int b = 0; b < n; ++b)
    for (int a = 0; a < n; ++a) {
      const int32_t offset = (b * n + a) * count;
      for (std::size_t i = 0; i < g.size(); ++i)
        out.grains.add({g.x[i].x + a * pk.meta.cell_width, g.x[i].y + b * top}, g.radius[i]);
      for (std::size_t k = 0; k < pk.contacts.p.size(); ++k) {
        out.contacts.i.push_back(pk.contacts.i[k] + offset);
        out.contacts.j.push_back(pk.contacts.j[k] >= 0 ? pk.contacts.j[k] + offset : pk.contacts.j[k]);
        out.contacts.p.push_back(pk.contacts.p[k]);
      }
    }
  out.meta.count = out.grains.size();
  return out;
}

}  // namespace gg
