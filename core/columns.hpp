#pragma once
// Parallel columns (one value per grain in each) put in the order of one of them.
#include <algorithm>
#include <cstddef>
#include <numeric>
#include <vector>

namespace gg {

// Sorts `key` ascending and moves every column's entries with it (stable for equal keys).
template <class Key, class... Columns>
void sortColumnsByKey(std::vector<Key> &key, std::vector<Columns> &...columns) {
  std::vector<std::size_t> order(key.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return key[a] < key[b]; });
  auto permute = [&](auto &v) {
    auto out = v;
    for (std::size_t k = 0; k < order.size(); ++k) out[k] = v[order[k]];
    v = std::move(out);
  };
  permute(key);
  (permute(columns), ...);
}

}  // namespace gg
