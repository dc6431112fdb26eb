#pragma once
// Parallel columns (one value per grain in each) put in the order of one of them.
#include <algorithm>
#include <cstdint>
#include <numeric>
#include <span>
#include <vector>

namespace gg {

// The indices of `key` in ascending key order (stable for equal keys).
template <class Key>
std::vector<uint32_t> orderByKey(std::span<const Key> key) {
  std::vector<uint32_t> order(key.size());
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return key[a] < key[b]; });
  return order;
}

// Sorts `key` ascending and moves every column's entries with it (stable for equal keys).
template <class Key, class... Columns>
void sortColumnsByKey(std::vector<Key> &key, std::vector<Columns> &...columns) {
  const std::vector<uint32_t> order = orderByKey(std::span<const Key>(key));
  auto permute = [&](auto &v) {
    auto out = v;
    for (std::size_t k = 0; k < order.size(); ++k) out[k] = v[order[k]];
    v = std::move(out);
  };
  permute(key);
  (permute(columns), ...);
}

}  // namespace gg
