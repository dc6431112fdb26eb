#pragma once
// The gas grid and its cloud-in-cell weights [docs/MODEL.md §4], shared by the engine's smoothing
// and pressure force and by the analysis, so that all use the same grid and the same four weights.
#include <algorithm>
#include <cmath>

#include "core/grains.hpp"
#include "core/vec2.hpp"

namespace gg {

// Cell-centred grid: node (i, j) at ((i + 1/2) l, (j + 1/2) l); fields row-major, index j * nx + i.
// l = width / nx exactly; ny = round(height / l). When height / l is not an integer the nodes keep
// their square spacing and the top row's control volume ends at the cell's top wall: its height is
// height - (ny - 1) l, in [l/2, 3l/2), so the wall face is the cell's edge and a uniform packing up
// to the lid gives the top row the solid fraction of the rows below it.
struct GasGrid {
  int nx = 0, ny = 0;
  double l = 0;                  // lattice constant (m)
  double width = 0, height = 0;  // the cell (m)

  // Height of row j's control volume (m).
  double rowHeight(int j) const { return j < ny - 1 ? l : height - (ny - 1) * l; }
  // Area of a node's control volume in row j (m^2).
  double cellArea(int j) const { return l * rowHeight(j); }
  // The top row's node to the top wall (m): l/2 when height / l is an integer.
  double topNodeToWall() const { return rowHeight(ny - 1) - 0.5 * l; }
  // An open top wall's ghost value one l above the top node, per unit of its p: p = 0 on the wall
  // face, linear through the node (-1 at distance l/2, as at every other wall).
  double openTopGhost() const { return 1.0 - l / topNodeToWall(); }
};

// The grid of nx nodes across a cell (nx >= 1; ny may come out 0 for a cell flatter than l / 2).
inline GasGrid gasGridFor(const CellBox &box, int nx) {
  GasGrid g;
  g.nx = nx;
  g.width = box.width;
  g.height = box.height;
  g.l = box.width / std::max(1, nx);
  g.ny = g.l > 0 ? static_cast<int>(std::lround(box.height / g.l)) : 0;
  return g;
}

// Bilinear cloud-in-cell weights. Wall fold-back by clamping: with nodes at (i + 1/2) l, a grain in
// the half cell next to a wall has one ghost node beyond it; folding the ghost's weight (1 - f) onto
// its mirror node (the wall node) gives that node the full weight along that axis. Clamping the
// fractional node coordinate to [0, n - 1] gives the same weights, also in corners (both axes fold
// independently), so the four weights always sum to 1 and sum_k rho2_k l^2 = sum_i A_i holds to
// round-off.
struct CicStencil {
  int i0, j0;      // lower-left node of the four (0 <= i0 <= nx - 2, 0 <= j0 <= ny - 2)
  double fx, fy;   // weights: (1-fx)(1-fy) at (i0,j0), fx(1-fy) at (i0+1,j0), (1-fx)fy, fx fy
};

// Fractional node coordinate along one axis, clamped (NaN goes to 0): the fold-back above.
inline void cicAxis(double pos, double inv_l, int n, int &i0, double &f) {
  double s = pos * inv_l - 0.5;
  s = s > 0.0 ? s : 0.0;
  const double top = static_cast<double>(n - 1);
  s = s < top ? s : top;
  i0 = std::min(static_cast<int>(s), n - 2);
  f = s - static_cast<double>(i0);
}

inline CicStencil cicStencil(Vec2 x, const GasGrid &g, double inv_l) {
  CicStencil st;
  cicAxis(x.x, inv_l, g.nx, st.i0, st.fx);
  cicAxis(x.y, inv_l, g.ny, st.j0, st.fy);
  return st;
}

}  // namespace gg
