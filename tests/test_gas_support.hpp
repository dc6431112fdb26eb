#pragma once
// Gas settings and frozen media shared by the gas tests.
#include <cmath>
#include <numbers>
#include <span>
#include <vector>

#include "core/grains.hpp"
#include "core/scene.hpp"

namespace gg::testing_support {

inline GasSettings gasSettings(int nodes_across, PressureSolverKind solver = PressureSolverKind::Cholmod,
                               GasScheme scheme = GasScheme::BackwardEuler) {
  GasSettings s;
  s.enabled = true;
  s.nodes_across = nodes_across;
  s.solver = solver;
  s.scheme = scheme;
  return s;
}

// One grain at every node centre of an nx x ny grid of spacing l: uniform rho2 on every node, so
// kappa and phi are uniform.
inline Grains nodeLattice(int nx, int ny, double l, double rho2) {
  const double r = l * std::sqrt(rho2 / std::numbers::pi);
  Grains g;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) g.add({(i + 0.5) * l, (j + 0.5) * l}, r);
  return g;
}

// Uniform frozen medium for the mode tests: nx x ny nodes of l = 0.35 mm, rho2 = 0.75.
struct ModeSetup {
  int nx, ny;
  double l = 0.35e-3;
  CellBox box;
  Grains grains;
  ModeSetup(int nx_, int ny_) : nx(nx_), ny(ny_), box{nx_ * 0.35e-3, ny_ * 0.35e-3} {
    grains = nodeLattice(nx, ny, l, 0.75);
  }
  // D = P0 kappa / (phi mu) from the phase's own fields (uniform) (m^2/s).
  template <class Gas>
  static double diffusivity(const Gas &gas, const GasSettings &s) {
    return s.p0 * gas.kappa()[0] / (gas.phi()[0] * s.viscosity);
  }
};

// Projection of p onto a mode shape.
inline double amplitude(std::span<const double> p, const std::vector<double> &mode) {
  double num = 0, den = 0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    num += p[k] * mode[k];
    den += mode[k] * mode[k];
  }
  return num / den;
}

// |a - b|_2 / |b|_2.
inline double relDiff(std::span<const double> a, std::span<const double> b) {
  double num = 0, den = 0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    num += (a[k] - b[k]) * (a[k] - b[k]);
    den += b[k] * b[k];
  }
  return std::sqrt(num / den);
}

}  // namespace gg::testing_support
