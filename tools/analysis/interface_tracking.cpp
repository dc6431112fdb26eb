// Dense-cap thickness and the breakthrough time.
#include "tools/analysis/interface_tracking.hpp"

#include <cmath>
#include <limits>

namespace gg::analysis {

CapThickness thinnestCap(const InterfaceProfile &ip) {
  CapThickness c;
  c.min_cap = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < ip.h.size(); ++i) {
    const double cap = std::isfinite(ip.y_enter[i]) ? ip.y_enter[i] - ip.h[i] : 0.0;
    if (cap < c.min_cap) {
      c.min_cap = cap;
      c.column = int(i);
    }
  }
  return c;
}

double breakthroughTime(std::span<const double> t, std::span<const double> min_cap, double depth, int *index) {
  for (std::size_t s = 0; s < t.size() && s < min_cap.size(); ++s)
    if (min_cap[s] <= depth) {
      if (index) *index = int(s);
      return t[s];
    }
  if (index) *index = -1;
  return std::numeric_limits<double>::quiet_NaN();
}

}  // namespace gg::analysis
