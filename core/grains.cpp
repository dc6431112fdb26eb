#include "core/grains.hpp"

namespace gg {

void Grains::resize(std::size_t n) {
  x.resize(n); v.resize(n); radius.resize(n); inv_mass.resize(n); label.resize(n, -1); id.resize(n);
}

void Grains::add(Vec2 pos, double r, Vec2 vel, int32_t lab) {
  id.push_back(static_cast<uint32_t>(x.size()));
  x.push_back(pos); v.push_back(vel); radius.push_back(r);
  inv_mass.push_back(1.0 / (density * sphereVolume(r)));
  label.push_back(lab);
}

// order may also be a subset (the grains kept by a trim or crop): the result has order.size() entries.
template <class T>
static void permuteArray(std::vector<T> &a, std::span<const uint32_t> order) {
  std::vector<T> out(order.size());
  for (std::size_t k = 0; k < order.size(); ++k) out[k] = a[order[k]];
  a.swap(out);
}

void Grains::permute(std::span<const uint32_t> order) {
  permuteArray(x, order); permuteArray(v, order); permuteArray(radius, order);
  permuteArray(inv_mass, order); permuteArray(label, order); permuteArray(id, order);
}

}  // namespace gg
