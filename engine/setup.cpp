#include "engine/setup.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <limits>
#include <random>

#include "engine/world.hpp"

namespace gg {

namespace {
uint64_t splitmix64(uint64_t z) {
  z += 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}
constexpr uint64_t kStreamDiameter = 1, kStreamX = 2, kStreamY = 3, kStreamJitter = 4;

std::string num(double v) { return fmt::format("{:.6g}", v); }
}  // namespace

double uniform01(uint64_t seed, uint64_t stream, uint64_t k) {
  uint64_t z = splitmix64(splitmix64(seed ^ (stream * 0xd1b54a32d192ed03ull)) + k);
  return static_cast<double>(z >> 11) * 0x1.0p-53;
}

double grainDiameter(const GrainSettings &g, uint64_t k) {
  return g.d_min + (g.d_max - g.d_min) * uniform01(g.seed, kStreamDiameter, k);
}

void assignBandLabels(Grains &g, double band_height) {
  if (band_height <= 0) return;
  for (std::size_t i = 0; i < g.size(); ++i)
    g.label[i] = static_cast<int32_t>(std::floor(g.x[i].y / band_height)) % 2;
}

void perturbGrains(Grains &g, const GrainSettings &s) {
  if (s.perturbation == 0) return;  // off: the positions, and so every state hash, stay as they were
  // mt19937_64's output sequence is fixed by the standard and this conversion is exact, unlike the
  // standard distributions: the same seed gives the same positions with any standard library.
  std::mt19937_64 rng(s.perturbation_seed);
  auto symmetric = [&rng] { return static_cast<double>(rng() >> 11) * 0x1.0p-52 - 1.0; };  // [-1, 1), exact
  for (std::size_t i = 0; i < g.size(); ++i) {
    const double amp = s.perturbation * 2 * g.radius[i];
    const double a = symmetric(), b = symmetric();
    g.x[i] += Vec2{amp * a, amp * b};
  }
}

static Grains latticeGrains(const Scene &s) {
  Grains g;
  g.density = s.grains.density;
  const double a = s.grains.lattice_spacing * s.grains.d_max;
  const int per_row = static_cast<int>(std::floor(s.cell.width / a));
  if (per_row < 1) throw SceneError("grains.lattice_spacing", num(s.grains.lattice_spacing), "the lattice spacing times d_max must fit in the cell width");
  for (std::size_t k = 0; k < s.grains.count; ++k) {
    const std::size_t row = k / per_row, col = k % per_row;
    // Odd rows shift by a quarter spacing so the column is not a perfect stack.
    const Vec2 p{(col + 0.5 + 0.25 * (row % 2)) * a, (row + 0.5) * a};
    if (p.y + 0.5 * a > s.cell.height)
      throw SceneError("grains.count", std::to_string(s.grains.count),
                       fmt::format("a lattice of spacing {} m holds at most {} grains in this cell", num(a),
                                   per_row * static_cast<std::size_t>(s.cell.height / a)));
    g.add(p, 0.5 * grainDiameter(s.grains, k));
  }
  return g;
}

static Grains listGrains(const Scene &s) {
  Grains g;
  g.density = s.grains.density;
  for (const GrainInit &gi : s.grains.list) g.add({gi.x, gi.y}, 0.5 * gi.d, {gi.vx, gi.vy}, gi.label);
  return g;
}

Grains generateGrains(const Scene &s) {
  Grains g;
  switch (s.grains.source) {
    case GrainSource::Lattice: g = latticeGrains(s); break;
    case GrainSource::List: g = listGrains(s); break;
    case GrainSource::Deposit: g = depositGrains(s); break;
    case GrainSource::Rain: g.density = s.grains.density; break;
    case GrainSource::Packing:
      throw SceneError("grains.source", "packing", "packing files are read by engine/io (initialGrains)");
  }
  assignBandLabels(g, s.grains.band_height);
  perturbGrains(g, s.grains);
  return g;
}

// --- geometric deposition ------------------------------------------------------------------
namespace {
// An incremental uniform grid of already deposited grains.
struct DepositGrid {
  double side;
  int nx, ny;
  std::vector<std::vector<uint32_t>> cells;
  DepositGrid(const CellBox &b, double s)
      : side(s), nx(std::max(1, int(b.width / s))), ny(std::max(1, int(b.height / s))), cells(size_t(nx) * ny) {}
  int cx(double x) const { return std::clamp(int(x / side), 0, nx - 1); }
  int cy(double y) const { return std::clamp(int(y / side), 0, ny - 1); }
  void add(const Grains &g, uint32_t i) { cells[size_t(cy(g.x[i].y)) * nx + cx(g.x[i].x)].push_back(i); }
  template <class F>
  void around(Vec2 p, F &&f) const {
    for (int y = cy(p.y) - 1; y <= cy(p.y) + 1; ++y)
      for (int x = cx(p.x) - 1; x <= cx(p.x) + 1; ++x)
        if (x >= 0 && y >= 0 && x < nx && y < ny)
          for (uint32_t j : cells[size_t(y) * nx + x]) f(j);
  }
};
}  // namespace

Grains depositGrains(const Scene &s) {
  Grains g;
  g.density = s.grains.density;
  const CellBox &box = s.cell;
  DepositGrid grid(box, s.grains.d_max * 1.0001);
  // Height of the heap surface per column of the grid, to start each drop just above it.
  std::vector<double> top(grid.nx, 0.0);
  for (std::size_t k = 0; k < s.grains.count; ++k) {
    const double r = 0.5 * grainDiameter(s.grains, k);
    const double x0 = r + (box.width - 2 * r) * uniform01(s.grains.seed, kStreamX, k);
    double hmax = 0;
    for (int c = std::max(0, grid.cx(x0) - 1); c <= std::min(grid.nx - 1, grid.cx(x0) + 1); ++c)
      hmax = std::max(hmax, top[c]);
    Vec2 p{x0, hmax + r + 1e-3 * r};
    if (p.y + r > box.height)
      throw SceneError("grains.count", std::to_string(s.grains.count), "the deposited column does not fit in the cell height");
    // Slide down: a small downward move, then project out of every overlap (neighbours fixed)
    // until none is left. A resting grain sits where the projections undo the move: on two
    // supports or on a support and a wall. Wedge-shaped seats converge slowly, hence the pass cap.
    auto project = [&] {
      for (int pass = 0; pass < 5000; ++pass) {
        grid.around(p, [&](uint32_t j) {
          Vec2 d = p - g.x[j];
          double dist = norm(d), reach = r + g.radius[j];
          if (dist < reach && dist > 0) p += ((reach - dist) * (1 + 1e-12) / dist) * d;
        });
        p.x = std::clamp(p.x, r, box.width - r);
        p.y = std::max(p.y, r);
        double worst = 0;  // after the walls' clamp, which may push back into a neighbour
        grid.around(p, [&](uint32_t j) { worst = std::max(worst, r + g.radius[j] - norm(p - g.x[j])); });
        if (worst <= 1e-9 * r) return;
      }
    };
    const double stepd = 0.05 * r;
    for (uint64_t it = 0; it < 4000; ++it) {
      const Vec2 before = p;
      p.y -= stepd;
      p.x += 1e-3 * r * (uniform01(s.grains.seed, kStreamJitter, k * 4096 + it) - 0.5);  // leaves unstable tops
      project();
      if (norm(p - before) < 1e-4 * r) break;
    }
    g.add(p, r);
    grid.add(g, static_cast<uint32_t>(g.size() - 1));
    top[grid.cx(p.x)] = std::max(top[grid.cx(p.x)], p.y + r);
  }
  return g;
}

void releaseRainBatch(World &w) {
  const Scene &s = w.scene;
  const std::size_t batch_index = w.rained / std::max<std::size_t>(1, s.rain.batch);
  if (w.rained >= s.grains.count || w.t + 0.5 * s.time.h < batch_index * s.rain.interval) return;
  // Release into the band below the lid, by rejection against grains already present there.
  const double band = s.rain.release_band, y_lo = s.cell.height - band;
  const std::size_t n = std::min(s.rain.batch, s.grains.count - w.rained);
  std::vector<uint32_t> near;
  for (std::size_t i = 0; i < w.grains.size(); ++i)
    if (w.grains.x[i].y > y_lo - s.grains.d_max) near.push_back(static_cast<uint32_t>(i));
  for (std::size_t k = 0; k < n; ++k) {
    const uint64_t id = w.rained + k;
    const double r = 0.5 * grainDiameter(s.grains, id);
    for (uint64_t attempt = 0; attempt < 200; ++attempt) {
      Vec2 p{r + (s.cell.width - 2 * r) * uniform01(s.grains.seed, kStreamX, id * 256 + attempt),
             y_lo + r + (band - 2 * r) * uniform01(s.grains.seed, kStreamY, id * 256 + attempt)};
      bool free = true;
      for (uint32_t j : near)
        if (norm(p - w.grains.x[j]) < r + w.grains.radius[j] + 1e-3 * r) { free = false; break; }
      if (!free) continue;
      w.grains.add(p, r, {0.0, -s.rain.speed});
      w.grains.id.back() = static_cast<uint32_t>(id);
      near.push_back(static_cast<uint32_t>(w.grains.size() - 1));
      break;
    }
  }
  w.rained += n;  // grains that found no room in the band are dropped, never overlapped
}

void placePacking(Grains &g, const Scene &s) {
  const double W = s.cell.width, H = s.cell.height;
  if (s.grains.remove_above > 0) {
    std::vector<uint32_t> keep;
    for (std::size_t i = 0; i < g.size(); ++i)
      if (g.x[i].y <= s.grains.remove_above) keep.push_back(static_cast<uint32_t>(i));
    g.permute(keep);
  }
  double top = 0;
  for (std::size_t i = 0; i < g.size(); ++i) top = std::max(top, g.x[i].y + g.radius[i]);
  if (s.grains.transform == PackingTransform::FlipTrim) {
    std::vector<uint32_t> keep;
    for (std::size_t i = 0; i < g.size(); ++i)
      if (g.x[i].y <= top - s.grains.trim_depth) keep.push_back(static_cast<uint32_t>(i));
    g.permute(keep);
  }
  assignBandLabels(g, s.grains.band_height);  // bands of the position before placement
  switch (s.grains.transform) {
    case PackingTransform::None: break;
    case PackingTransform::Flip:
    case PackingTransform::FlipTrim:
      for (Vec2 &p : g.x) p = {W - p.x, H - p.y};
      break;
    case PackingTransform::Translate:
      for (Vec2 &p : g.x) p.y += H - top;
      break;
  }
  for (std::size_t i = 0; i < g.size(); ++i) {
    g.v[i] = {};
    g.id[i] = static_cast<uint32_t>(i);
  }
  perturbGrains(g, s.grains);
}

void diameterStats(const Grains &g, const Scene &s, double &d_max, double &d_mean) {
  d_max = 0;
  d_mean = 0;
  for (double r : g.radius) { d_max = std::max(d_max, 2 * r); d_mean += 2 * r; }
  if (g.size()) d_mean /= static_cast<double>(g.size());
  if (s.grains.source == GrainSource::Rain || g.size() == 0) {
    d_max = std::max(d_max, s.grains.d_max);
    if (d_mean == 0) d_mean = 0.5 * (s.grains.d_min + s.grains.d_max);
  }
}

void validateGrains(const Grains &g, const Scene &s, const std::string &what) {
  auto name = [&](std::size_t i, const char *f) { return fmt::format("{}[{}].{}", what, i, f); };
  const double W = s.cell.width, H = s.cell.height;
  double d_max = 0, d_mean = 0;
  diameterStats(g, s, d_max, d_mean);
  const double slack = s.grains.overlap_tolerance * d_mean;
  for (std::size_t i = 0; i < g.size(); ++i) {
    const double r = g.radius[i];
    if (!std::isfinite(g.x[i].x)) throw SceneError(name(i, "x"), num(g.x[i].x), "must be a finite number (m)");
    if (!std::isfinite(g.x[i].y)) throw SceneError(name(i, "y"), num(g.x[i].y), "must be a finite number (m)");
    if (!std::isfinite(g.v[i].x) || !std::isfinite(g.v[i].y))
      throw SceneError(name(i, "v"), num(g.v[i].x) + "," + num(g.v[i].y), "must be finite (m/s)");
    if (!(r > 0) || !std::isfinite(r)) throw SceneError(name(i, "d"), num(2 * r), "must be a positive finite diameter (m)");
    if (s.walls.enabled && (g.x[i].x - r < -slack || g.x[i].x + r > W + slack || g.x[i].y - r < -slack || g.x[i].y + r > H + slack))
      throw SceneError(name(i, "x,y"), num(g.x[i].x) + "," + num(g.x[i].y),
                       fmt::format("grain of diameter {} m must lie inside the cell [0, {}] x [0, {}] m", num(2 * r), num(W), num(H)));
  }
  if (!s.contacts.enabled || g.size() < 2) return;
  CellList cells;
  binGrains(g, s.cell, d_max, cells);
  for (int cy = 0; cy < cells.ny; ++cy)
    for (int cx = 0; cx < cells.nx; ++cx)
      for (uint32_t ka = cells.cell_start[cy * cells.nx + cx]; ka < cells.cell_start[cy * cells.nx + cx + 1]; ++ka) {
        const uint32_t a = cells.grains[ka];
        for (int y = cy - 1; y <= cy + 1; ++y)
          for (int x = cx - 1; x <= cx + 1; ++x) {
            if (x < 0 || y < 0 || x >= cells.nx || y >= cells.ny) continue;
            for (uint32_t kb = cells.cell_start[y * cells.nx + x]; kb < cells.cell_start[y * cells.nx + x + 1]; ++kb) {
              const uint32_t b = cells.grains[kb];
              if (b <= a) continue;
              const double overlap = g.radius[a] + g.radius[b] - norm(g.x[a] - g.x[b]);
              if (overlap > slack)
                throw SceneError(fmt::format("{}[{}] and {}[{}]", what, std::min(a, b), what, std::max(a, b)),
                                 fmt::format("overlap {} m", num(overlap)),
                                 fmt::format("input grains may overlap by at most grains.overlap_tolerance x mean d = {} m", num(slack)));
            }
          }
      }
}

}  // namespace gg
