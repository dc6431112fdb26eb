// Grid construction and the cloud-in-cell binning of grain areas (the engine's smoothing, docs/MODEL.md §4).
#include "tools/analysis/grid.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include <fmt/format.h>

namespace gg::analysis {

Grid makeGrid(double width, double height, int nx) {
  if (!(width > 0) || !(height > 0) || nx < 2)
    throw std::invalid_argument(fmt::format("makeGrid: width {} m, height {} m, {} nodes", width, height, nx));
  Grid g;
  static_cast<GasGrid &>(g) = gasGridFor(CellBox{width, height}, nx);
  g.ny = std::max(1, g.ny);
  g.x.resize(std::size_t(g.nx));
  g.y.resize(std::size_t(g.ny));
  for (int i = 0; i < g.nx; ++i) g.x[std::size_t(i)] = (i + 0.5) * g.l;
  for (int j = 0; j < g.ny; ++j) g.y[std::size_t(j)] = (j + 0.5) * g.l;
  return g;
}

Grid gridOfFields(const FieldsData &f) {
  Grid g;
  g.nx = f.rho2.nx;
  g.ny = f.rho2.ny;
  g.l = f.l;
  g.width = f.width;
  g.height = f.height;
  g.x = f.x;
  g.y = f.y;
  return g;
}

Field2D binSolidFraction(const GrainsData &grains, const Grid &g) {
  Field2D rho(g.nx, g.ny, 0.0);
  const double inv_l = 1.0 / g.l, inv_area = 1.0 / (g.l * g.l);
  for (std::size_t p = 0; p < grains.size(); ++p) {
    const double a = std::numbers::pi * grains.r[p] * grains.r[p] * inv_area;
    const CicStencil st = cicStencil({grains.x[p], grains.y[p]}, g, inv_l);
    rho.at(st.j0, st.i0) += a * (1 - st.fx) * (1 - st.fy);
    rho.at(st.j0, st.i0 + 1) += a * st.fx * (1 - st.fy);
    rho.at(st.j0 + 1, st.i0) += a * (1 - st.fx) * st.fy;
    rho.at(st.j0 + 1, st.i0 + 1) += a * st.fx * st.fy;
  }
  // The top row's control volume ends at the top wall (core/gas_grid.hpp): l^2 / (l h_top).
  if (g.ny > 0 && g.height > 0) {
    const double top = g.l / g.rowHeight(g.ny - 1);
    for (int i = 0; i < g.nx; ++i) rho.at(g.ny - 1, i) *= top;
  }
  return rho;
}

std::vector<double> rowMeans(const Field2D &f) {
  std::vector<double> m(std::size_t(f.ny), 0.0);
  for (int j = 0; j < f.ny; ++j) {
    double s = 0;
    for (int i = 0; i < f.nx; ++i) s += f.at(j, i);
    m[std::size_t(j)] = s / f.nx;
  }
  return m;
}

}  // namespace gg::analysis
