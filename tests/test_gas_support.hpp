#pragma once
// Gas settings and frozen media shared by the gas tests.
#include <cmath>
#include <numbers>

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

}  // namespace gg::testing_support
