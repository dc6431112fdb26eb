#include "engine/packing.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace gg {

void packingStats(const Grains &g, double width, double &fraction, double &height) {
  fraction = height = 0;
  if (g.size() == 0) return;
  double d_mean = 0, area = 0;
  for (double r : g.radius) { d_mean += 2 * r; area += std::numbers::pi * r * r; }
  d_mean /= static_cast<double>(g.size());
  // Column height: mean over bins of ~3 d of the highest grain top in each bin.
  const int bins = std::max(1, static_cast<int>(width / (3 * d_mean)));
  std::vector<double> top(bins, 0.0);
  for (std::size_t i = 0; i < g.size(); ++i) {
    int b = std::clamp(static_cast<int>(g.x[i].x / width * bins), 0, bins - 1);
    top[b] = std::max(top[b], g.x[i].y + g.radius[i]);
  }
  for (double t : top) height += t;
  height /= bins;
  fraction = area / (width * height);
}

PackingReport settlePacking(World &w, const std::function<void(const World &)> &progress, int every) {
  PackingReport rep;
  const Scene &s = w.scene;
  const bool raining = s.grains.source == GrainSource::Rain;
  every = std::max(1, every);
  for (;;) {
    step(w);
    if (w.profile.first_non_finite >= 0) throw std::runtime_error("packing: " + nonFiniteReport(w));
    if (w.step % every != 0) continue;
    double vmax2 = 0, v2sum = 0;
    for (const Vec2 &v : w.grains.v) { vmax2 = std::max(vmax2, dot(v, v)); v2sum += dot(v, v); }
    rep.max_speed = std::sqrt(vmax2);
    rep.rms_speed = w.grains.size() ? std::sqrt(v2sum / static_cast<double>(w.grains.size())) : 0.0;
    if (progress) progress(w);
    const bool released = !raining || w.rained >= s.grains.count;
    // The rms speed: a few rattlers in cages must not hold up a packing that is otherwise at rest.
    if (released && rep.rms_speed < s.rain.rest_speed) { rep.at_rest = true; break; }
    if (w.t >= s.rain.max_time) break;
  }
  rep.t = w.t;
  rep.steps = w.step;
  packingStats(w.grains, s.cell.width, rep.packing_fraction, rep.column_height);
  return rep;
}

}  // namespace gg
