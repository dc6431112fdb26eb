#pragma once
// The analysis grid and the solid fraction from grains, for snapshots that carry no /fields (dry runs,
// tests). Grid and weights are the engine's (core/gas_grid.hpp, docs/MODEL.md §4): cell-centred nodes
// x_i = (i + 1/2) l, bilinear (cloud-in-cell) weights of the disc area, walls folded back, so that
// sum_k rho2_k l^2 = sum_i pi R_i^2 to round-off.
#include <vector>

#include "core/gas_grid.hpp"
#include "tools/analysis/snapshot_io.hpp"

namespace gg::analysis {

// The engine's grid (width and height are the cell's) with its node coordinates.
struct Grid : GasGrid {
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
