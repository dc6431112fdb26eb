#pragma once
// FNV-1a 64, the one hash of the project: state hashes, checkpoint trailers, packing-cache keys.
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace gg {

struct Fnv1a {
  uint64_t h = 1469598103934665603ull;
  void bytes(const void *p, std::size_t n) {
    const auto *c = static_cast<const unsigned char *>(p);
    for (std::size_t k = 0; k < n; ++k) { h ^= c[k]; h *= 1099511628211ull; }
  }
  template <class T> void value(const T &v) { bytes(&v, sizeof v); }
};

inline uint64_t fnv1a(std::string_view s) {
  Fnv1a f;
  f.bytes(s.data(), s.size());
  return f.h;
}

}  // namespace gg
