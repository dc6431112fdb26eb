#pragma once
// Contact rows, the unit of work of every contact solver, and the layouts a step's rows come in.
// Detection (engine/contacts.hpp) writes the rows; a colour stage groups them into the layout the
// solver names (ContactSolverInfo::layout); the solver reads and updates them.
#include <cstdint>
#include <variant>
#include <vector>

#include "core/grains.hpp"
#include "core/vec2.hpp"

namespace gg {

// Walls as negative partner indices. A wall has infinite mass and takes no colour slot.
enum WallId : int32_t { kWallLeft = -1, kWallRight = -2, kWallBottom = -3, kWallTop = -4 };

// Gap between a disc of centre x and radius r and a wall of the cell (m); < 0 overlaps.
inline double wallGap(Vec2 x, double r, int32_t wall, const CellBox &box) {
  switch (wall) {
    case kWallLeft: return x.x - r;
    case kWallRight: return box.width - x.x - r;
    case kWallBottom: return x.y - r;
    default: return box.height - x.y - r;  // kWallTop
  }
}

// One frictionless contact row, 32 bytes, as the Gauss-Seidel kernel reads it.
// n points from grain i to partner j (for a wall: from the grain towards the wall).
// Relative normal velocity u = (v_j - v_i).n, > 0 separating. Condition 0 <= p _|_ u + bias >= 0.
// Normal, 1/W and bias are floats so that a row fits 32 bytes (docs/MODEL.md §11).
struct ContactRow {
  int32_t i, j;   // grain indices; j < 0 names a wall
  float nx, ny;   // unit normal (-)
  float w_inv;    // 1 / (1/m_i + 1/m_j) (kg)
  float bias;     // see docs/MODEL.md §6: g/h when open, the restitution or overlap term otherwise (m/s)
  double p;       // normal impulse (N s), >= 0
};
static_assert(sizeof(ContactRow) == 32);

// Rows as detection wrote them: one range in a deterministic order (sequential GS, Jacobi, APGD).
struct DetectionOrder {};

// Rows grouped by colour: rows [begin[c], begin[c+1]) form colour c and share no grain. The last
// range is the serial overflow colour (rows that found no free slot within the budget).
struct ColourLayout {
  std::vector<uint32_t> begin;  // n_colours + 2 entries (parallel colours, overflow, end)
  int parallelColours() const { return begin.empty() ? 0 : static_cast<int>(begin.size()) - 2; }
  uint32_t overflowSize() const { return begin.empty() ? 0 : begin.back() - begin[begin.size() - 2]; }
};

// Rows in horizontal bands of detection strips, in detection order within a band: band b is
// [begin[b], begin[b+1]), and bands b and b + 2 share no grain.
struct BandLayout {
  std::vector<uint32_t> begin;  // bands + 1 entries
  int bands() const { return begin.empty() ? 0 : static_cast<int>(begin.size()) - 1; }
};

// Bands, each coloured on its own: range k = begin[k] .. begin[k+1] holds band k / slots's rows of
// colour k % slots, the band's last slot being its serial overflow; bands b and b + 2 share no grain.
struct BandColourLayout {
  std::vector<uint32_t> begin;  // bands * slots + 1 entries
  int slots = 0;                // colours per band, its overflow included (-)
  int bands() const { return slots > 0 ? static_cast<int>((begin.size() - 1) / slots) : 0; }
};

// The layout of a step's rows; the alternative's index is its RowLayoutKind.
using RowLayout = std::variant<DetectionOrder, ColourLayout, BandLayout, BandColourLayout>;

}  // namespace gg
