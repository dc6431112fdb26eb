// Contact construction. Parallel work is split into a fixed number of strips of cell rows that
// depends only on the grid, never on the thread count; results are concatenated in strip order.
#include "engine/contacts.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <bit>
#include <cmath>

namespace gg {

double WarmStart::lookup(int32_t i, int32_t j) const {
  if (static_cast<std::size_t>(i) + 1 >= start.size()) return 0.0;
  for (uint32_t k = start[i]; k < start[i + 1]; ++k)
    if (partner[k] == j) return p[k];
  return 0.0;
}

void WarmStart::store(std::span<const ContactRow> rows, std::size_t n_grains) {
  start.assign(n_grains + 1, 0);
  for (const ContactRow &r : rows) ++start[r.i + 1];
  for (std::size_t i = 0; i < n_grains; ++i) start[i + 1] += start[i];
  partner.resize(rows.size());
  p.resize(rows.size());
  std::vector<uint32_t> fill(start.begin(), start.end() - 1);
  for (const ContactRow &r : rows) {
    uint32_t k = fill[r.i]++;
    partner[k] = r.j;
    p[k] = r.p;
  }
}

void WarmStart::permute(std::span<const uint32_t> order) {
  if (start.empty()) return;
  const std::size_t n = order.size();
  std::vector<int32_t> new_of_old(n);
  for (std::size_t k = 0; k < n; ++k) new_of_old[order[k]] = static_cast<int32_t>(k);
  // Re-key every stored pair by its new indices, keeping i < j for grain pairs. Grains added since
  // the impulses were stored (raining) have none: only the stored range is walked.
  std::vector<ContactRow> rows;
  rows.reserve(partner.size());
  for (std::size_t i = 0; i + 1 < start.size(); ++i)
    for (uint32_t k = start[i]; k < start[i + 1]; ++k) {
      int32_t a = new_of_old[i], b = partner[k] >= 0 ? new_of_old[partner[k]] : partner[k];
      if (b >= 0 && b < a) std::swap(a, b);
      rows.push_back({a, b, 0, 0, 0, 0, p[k]});
    }
  store(rows, n);
}

void binGrains(const Grains &g, const CellBox &box, double side_min, CellList &c) {
  c.nx = std::max(1, static_cast<int>(box.width / side_min));
  c.ny = std::max(1, static_cast<int>(box.height / side_min));
  c.sx = box.width / c.nx;
  c.sy = box.height / c.ny;
  const std::size_t n = g.size(), n_cells = static_cast<std::size_t>(c.nx) * c.ny;
  c.cell_of.resize(n);
  c.cell_start.assign(n_cells + 1, 0);
  const double isx = 1.0 / c.sx, isy = 1.0 / c.sy;
  for (std::size_t i = 0; i < n; ++i) {
    // Grains outside the box (walls off, or a fault) are binned into the edge cells.
    int cx = std::clamp(static_cast<int>(std::floor(g.x[i].x * isx)), 0, c.nx - 1);
    int cy = std::clamp(static_cast<int>(std::floor(g.x[i].y * isy)), 0, c.ny - 1);
    c.cell_of[i] = static_cast<uint32_t>(cy * c.nx + cx);
    ++c.cell_start[c.cell_of[i] + 1];
  }
  for (std::size_t k = 0; k < n_cells; ++k) c.cell_start[k + 1] += c.cell_start[k];
  c.grains.resize(n);
  std::vector<uint32_t> fill(c.cell_start.begin(), c.cell_start.end() - 1);
  for (std::size_t i = 0; i < n; ++i) c.grains[fill[c.cell_of[i]]++] = static_cast<uint32_t>(i);
}

namespace {

// Builds the row of a candidate pair or wall, or returns false if it is not active. Raw pointers,
// not the Grains' vectors: a push_back into `out` could alias them, so through references every
// candidate would reload each vector's data pointer.
struct RowMaker {
  const Vec2 *x, *v;
  const double *radius, *inv_mass;
  const DetectParams &prm;
  const WarmStart &warm;
  double inv_h;

  RowMaker(const Grains &g, const DetectParams &p, const WarmStart &w)
      : x(g.x.data()), v(g.v.data()), radius(g.radius.data()), inv_mass(g.inv_mass.data()), prm(p), warm(w),
        inv_h(1.0 / p.h) {}

  bool activate(double gap, double u, double &bias) const {
    if (gap >= prm.margin) return false;
    if (!prm.predictive && gap > 0.0 && gap + prm.gamma * prm.h * u > 0.0) return false;
    // Open: may close exactly within the step. An open elastic contact that would close within
    // the step is an impact now: it leaves at e|u^n| (a bounce up to h|u| early, rather than one
    // that lands exactly with u = -g/h and then bounces off that smaller speed, losing the energy).
    // Touching: Newton restitution, or, if larger, the separation speed that removes a fraction
    // beta of the overlap per step (curvature and tolerance errors of the velocity-level scheme
    // otherwise accumulate into overlap drift).
    if (gap > 0.0)
      bias = prm.restitution > 0.0 && gap + prm.h * u < 0.0 ? prm.restitution * u : gap * inv_h;
    else
      bias = std::min(prm.restitution * std::min(u, 0.0), prm.beta * gap * inv_h);
    return true;
  }
  // Centres closer than the reach r_a + r_b + margin: the candidates pair() builds rows for.
  bool within(uint32_t a, uint32_t b) const {
    const Vec2 d = x[b] - x[a];
    const double reach = radius[a] + radius[b] + prm.margin;
    return dot(d, d) < reach * reach;
  }
  // A candidate that passed within(a, b).
  void pair(uint32_t a, uint32_t b, std::vector<ContactRow> &out) const {
    int32_t i = static_cast<int32_t>(std::min(a, b)), j = static_cast<int32_t>(std::max(a, b));
    Vec2 d = x[j] - x[i];
    double dist = std::sqrt(dot(d, d));
    if (dist <= 0.0) return;  // coincident centres have no normal; validation refuses such input
    Vec2 n = (1.0 / dist) * d;
    double gap = dist - radius[i] - radius[j], u = dot(v[j] - v[i], n), bias;
    if (!activate(gap, u, bias)) return;
    out.push_back({i, j, static_cast<float>(n.x), static_cast<float>(n.y),
                   static_cast<float>(1.0 / (inv_mass[i] + inv_mass[j])), static_cast<float>(bias),
                   warm.lookup(i, j)});
  }
  void wall(uint32_t a, int32_t w, double gap, Vec2 n, std::vector<ContactRow> &out) const {
    double u = -dot(v[a], n), bias;
    if (!activate(gap, u, bias)) return;
    int32_t i = static_cast<int32_t>(a);
    out.push_back({i, w, static_cast<float>(n.x), static_cast<float>(n.y),
                   static_cast<float>(1.0 / inv_mass[a]), static_cast<float>(bias), warm.lookup(i, w)});
  }
  void walls(uint32_t a, std::vector<ContactRow> &out) const {
    const Vec2 xa = x[a];
    const double r = radius[a];
    wall(a, kWallLeft, wallGap(xa, r, kWallLeft, prm.box), {-1, 0}, out);
    wall(a, kWallRight, wallGap(xa, r, kWallRight, prm.box), {1, 0}, out);
    wall(a, kWallBottom, wallGap(xa, r, kWallBottom, prm.box), {0, -1}, out);
    wall(a, kWallTop, wallGap(xa, r, kWallTop, prm.box), {0, 1}, out);
  }
};

constexpr int kRowsPerStrip = 2;

}  // namespace

void detectContacts(const Grains &g, const CellList &c, const DetectParams &prm, const WarmStart &warm,
                    std::vector<ContactRow> &rows, std::vector<uint32_t> *strip_begin, DetectScratch *scratch) {
  const RowMaker make{g, prm, warm};
  const int n_strips = (c.ny + kRowsPerStrip - 1) / kRowsPerStrip;
  DetectScratch local;
  std::vector<std::vector<ContactRow>> &strip_rows = (scratch ? *scratch : local).strips;
  strip_rows.resize(n_strips);
  const uint32_t *cell_start = c.cell_start.data(), *grains = c.grains.data();
  tbb::parallel_for(0, n_strips, [&](int s) {
    std::vector<ContactRow> &out = strip_rows[s];
    out.clear();
    out.reserve(static_cast<std::size_t>(cell_start[std::min(c.ny, (s + 1) * kRowsPerStrip) * c.nx] -
                                         cell_start[s * kRowsPerStrip * c.nx]) * 3);
    std::vector<uint32_t> near;  // candidates of one grain within reach, in stencil order
    for (int cy = s * kRowsPerStrip; cy < std::min(c.ny, (s + 1) * kRowsPerStrip); ++cy)
      for (int cx = 0; cx < c.nx; ++cx) {
        const int cell = cy * c.nx + cx;
        // A grain binned off the edge cells is at least a cell side (>= d_max + margin) from every
        // wall, so its gap to any wall is >= the margin: only edge cells look for walls.
        const bool edge = cx == 0 || cy == 0 || cx == c.nx - 1 || cy == c.ny - 1;
        // Forward half of the 3x3 stencil, so that each pair is found once: the later grains of this
        // cell and the cell to the right (contiguous, cells are row-major), then the three cells
        // above, left to right (contiguous too).
        const uint32_t same_end = cell_start[cx + 1 < c.nx ? cell + 2 : cell + 1];
        uint32_t up_begin = 0, up_end = 0;
        if (cy + 1 < c.ny) {
          const int up = cell + c.nx;
          up_begin = cell_start[cx > 0 ? up - 1 : up];
          up_end = cell_start[cx + 1 < c.nx ? up + 2 : up + 1];
        }
        for (uint32_t ka = cell_start[cell]; ka < cell_start[cell + 1]; ++ka) {
          const uint32_t a = grains[ka];
          if (prm.walls && edge) make.walls(a, out);
          // Filter without branching (whether a candidate is within reach is a coin toss that a
          // branch predictor loses), then build the rows of the few that are.
          near.resize((same_end - ka - 1) + (up_end - up_begin));
          std::size_t n = 0;
          for (uint32_t kb = ka + 1; kb < same_end; ++kb) {
            near[n] = grains[kb];
            n += make.within(a, grains[kb]);
          }
          for (uint32_t kb = up_begin; kb < up_end; ++kb) {
            near[n] = grains[kb];
            n += make.within(a, grains[kb]);
          }
          for (std::size_t k = 0; k < n; ++k) make.pair(a, near[k], out);
        }
      }
  });
  std::size_t total = 0;
  for (const auto &s : strip_rows) total += s.size();
  rows.resize(total);
  std::vector<std::size_t> offset(n_strips + 1, 0);
  for (int s = 0; s < n_strips; ++s) offset[s + 1] = offset[s] + strip_rows[s].size();
  tbb::parallel_for(0, n_strips, [&](int s) {
    std::copy(strip_rows[s].begin(), strip_rows[s].end(), rows.begin() + offset[s]);
  });
  if (strip_begin) strip_begin->assign(offset.begin(), offset.end());
}

void partitionBands(std::span<const uint32_t> strip_begin, int bands, BandLayout &col) {
  const std::size_t n_strips = strip_begin.size() - 1;
  const uint32_t total = strip_begin.back();
  bands = std::max(1, std::min<int>(bands, static_cast<int>(n_strips)));
  col.begin.assign(1, 0);
  std::size_t s = 0;
  for (int b = 1; b < bands; ++b) {
    // Cut at the first strip boundary past b/bands of the rows, leaving a strip for each later band.
    const uint64_t target = uint64_t(total) * b / bands;
    std::size_t cut = s + 1;
    while (cut < n_strips - (bands - b) && strip_begin[cut] < target) ++cut;
    col.begin.push_back(strip_begin[cut]);
    s = cut;
  }
  col.begin.push_back(total);
}

namespace {
// The lowest colour within `budget` that neither grain of `r` has yet (walls take no slot), marked
// as taken; `max_colours` (the overflow) when there is none.
int greedyColour(const ContactRow &r, uint64_t *used, uint64_t budget, int max_colours) {
  const uint64_t free = ~(used[r.i] | (r.j >= 0 ? used[r.j] : 0)) & budget;
  if (!free) return max_colours;
  const int c = std::countr_zero(free);
  used[r.i] |= 1ull << c;
  if (r.j >= 0) used[r.j] |= 1ull << c;
  return c;
}
}  // namespace

void colourContacts(std::vector<ContactRow> &rows, std::size_t n_grains, int max_colours, ColourLayout &col,
                    std::vector<ContactRow> &scratch) {
  max_colours = std::clamp(max_colours, 1, 64);
  const uint64_t budget = max_colours == 64 ? ~0ull : ((1ull << max_colours) - 1);
  std::vector<uint64_t> used(n_grains, 0);
  std::vector<uint8_t> colour(rows.size());
  std::vector<uint32_t> count(max_colours + 1, 0);
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const int c = greedyColour(rows[k], used.data(), budget, max_colours);
    colour[k] = static_cast<uint8_t>(c);
    ++count[c];
  }
  int n_par = 0;
  for (int c = 0; c < max_colours; ++c)
    if (count[c]) n_par = c + 1;
  col.begin.assign(n_par + 2, 0);
  for (int c = 0; c < n_par; ++c) col.begin[c + 1] = col.begin[c] + count[c];
  col.begin[n_par + 1] = col.begin[n_par] + count[max_colours];
  std::vector<uint32_t> fill(col.begin.begin(), col.begin.end() - 1);
  scratch.resize(rows.size());
  for (std::size_t k = 0; k < rows.size(); ++k) {
    int c = colour[k] == max_colours ? n_par : colour[k];
    scratch[fill[c]++] = rows[k];
  }
  rows.swap(scratch);
}

void colourBands(std::vector<ContactRow> &rows, std::span<const uint32_t> strip_begin, int bands, std::size_t n_grains,
                 int max_colours, BandColourLayout &col, std::vector<ContactRow> &scratch) {
  BandLayout band;
  partitionBands(strip_begin, bands, band);
  const int n_bands = band.bands();
  max_colours = std::clamp(max_colours, 1, 64);
  const uint64_t budget = max_colours == 64 ? ~0ull : ((1ull << max_colours) - 1);
  const int slots = max_colours + 1;
  col.slots = slots;
  col.begin.assign(std::size_t(n_bands) * slots + 1, static_cast<uint32_t>(rows.size()));
  std::vector<uint64_t> used(n_grains, 0);  // shared: bands coloured at once share no grain
  std::vector<uint8_t> colour(rows.size());
  scratch.resize(rows.size());
  auto colourBand = [&](int b) {
    const uint32_t rb = band.begin[b], re = band.begin[b + 1];
    uint32_t count[65] = {};
    for (uint32_t k = rb; k < re; ++k) {
      const int c = greedyColour(rows[k], used.data(), budget, max_colours);
      colour[k] = static_cast<uint8_t>(c);
      ++count[c];
    }
    for (uint32_t k = rb; k < re; ++k) {  // neighbouring bands share some of these grains and colour on their own
      used[rows[k].i] = 0;
      if (rows[k].j >= 0) used[rows[k].j] = 0;
    }
    uint32_t fill[65];
    fill[0] = rb;
    for (int c = 0; c < slots; ++c) {
      col.begin[std::size_t(b) * slots + c] = fill[c];
      if (c + 1 < slots) fill[c + 1] = fill[c] + count[c];
    }
    for (uint32_t k = rb; k < re; ++k) scratch[fill[colour[k]]++] = rows[k];
  };
  for (int phase = 0; phase < 2; ++phase)
    tbb::parallel_for(0, (n_bands - phase + 1) / 2, [&](int k) { colourBand(2 * k + phase); });
  rows.swap(scratch);
}

std::vector<uint32_t> spatialOrder(const Grains &g, const CellBox &box, double side) {
  CellList c;
  binGrains(g, box, side, c);
  return c.grains;  // counting sort by cell, stable in the old index
}

}  // namespace gg
