#pragma once
// The analysis grid and the solid fraction from grains, for snapshots that carry no /fields (dry runs,
// tests). The smoothing is the engine's [MODEL §4]: cell-centred nodes x_i = (i + 1/2) l, bilinear
// (cloud-in-cell) weights of the disc area, ghost weights folded back onto the mirror node at the walls,
// so that sum_k rho2_k l^2 = sum_i pi R_i^2 exactly.
#include <vector>

#include "tools/analysis/snapshot_io.hpp"

namespace gg::analysis {

struct Grid {
  int nx = 0, ny = 0;
  double l = 0;                // lattice constant (m)
  double width = 0, height = 0;  // cell (m); height is ny * l, the grid's own top
  std::vector<double> x, y;    // node coordinates (m)
};

// nx nodes across `width` (l = width / nx); ny = round(height / l) rows (at least 1).
Grid makeGrid(double width, double height, int nx);
// The grid of a snapshot's /fields (coordinates as stored).
Grid gridOfFields(const FieldsData &f);

// 2-D solid fraction of the discs on `grid` (disc area per node area, bilinear weights, walls folded).
Field2D binSolidFraction(const GrainsData &grains, const Grid &grid);

// Mean over each row (width average) of a field: one value per row j.
std::vector<double> rowMeans(const Field2D &f);

}  // namespace gg::analysis
