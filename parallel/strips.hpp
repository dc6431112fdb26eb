#pragma once
// How a distributed run divides the cell among its ranks: vertical strips of equal width, rank q
// owning the grains with q W / N <= x < (q + 1) W / N. Vertical, because the flow moves grains
// across the whole height (a falling column, rising bubbles) but little sideways: grains rarely
// change rank, and the height mode of the loaded heap stays inside each rank's Gauss-Seidel.
//
// The rows of a step are split so that a sweep stays an exact Gauss-Seidel sweep on any number of
// ranks, with no two ranks ever updating one grain at the same time: every row with a grain within
// the reach s (largest diameter + detection margin) of the border between ranks q - 1 and q is a
// border row of rank q; every other row has all its grains on one rank and is that rank's interior
// row. A sweep is: all ranks sweep their border rows (borders are > 4 s apart, so these touch
// disjoint grains), rank q hands the velocities of rank q - 1's grains back to it, all ranks sweep
// their interior rows, rank q - 1 hands rank q the velocities of its grains near the border. Rank
// q therefore holds as ghosts the grains of rank q - 1 within 2 s of their border, and nothing of
// rank q + 1.
#include <algorithm>
#include <cmath>

namespace gg {

struct Strips {
  int ranks = 1;
  double width = 0;  // cell width (m)
  double border(int q) const { return width * q / ranks; }  // left edge of rank q's strip (m)
  int ownerOf(double x) const {
    const int q = static_cast<int>(std::floor(x / width * ranks));
    return std::clamp(q, 0, ranks - 1);
  }
  // The narrowest strip the row split allows for a reach s (m): border rows of neighbouring
  // borders must not share a grain.
  static double minWidth(double reach) { return 4.5 * reach; }
};

enum class RowGroup { Border, Interior, Elsewhere };

// Rank q's group of a row whose grains lie at xa and xb (xb = xa for a wall row), given the reach
// s (m): Border (within s of q's left border), Interior (all of the row's grains at least s from
// both of q's borders, and q's own), or Elsewhere (another rank sweeps it).
inline RowGroup rowGroup(const Strips &st, int q, double xa, double xb, double reach) {
  const double left = st.border(q), right = st.border(q + 1);
  auto near = [&](double b, double x) { return std::abs(x - b) < reach; };
  if (q > 0 && (near(left, xa) || near(left, xb))) return RowGroup::Border;
  if (q + 1 < st.ranks && (near(right, xa) || near(right, xb))) return RowGroup::Elsewhere;
  if (st.ownerOf(xa) != q || st.ownerOf(xb) != q) return RowGroup::Elsewhere;
  return RowGroup::Interior;
}

}  // namespace gg
