#pragma once
// Finite-volume assembly of the pressure step [docs/MODEL.md §5] for p = P - P0 on the cell-centred grid,
// each equation multiplied by the node's control area, l^2 (written below), l h_top in the top row
// (core/gas_grid.hpp: that row ends at the top wall):
//
//   (phi_c l^2/h)(p_c^{n+1} - p_c^n) = sum_f K_f [theta (p_nb - p_c)^{n+1} + (1-theta)(p_nb - p_c)^n]
//                                      - l^2 phi_c u_c . (grad p)_c - P_c^n l^2 (div u)_c
//
//  - K = P kappa(rho_eff)/mu at the nodes (P = P0 + p^n, or P0 when linearised), K_f the harmonic
//    mean of the two nodes of a face; closed walls carry no flux (Neumann); an open wall (Dirichlet,
//    p = 0 on the face, ghost value -p_c) contributes 2 K_c (0 - p_c) over the half cell; an open top
//    wall K_c l / d (0 - p_c) over the top node's distance d = h_top - l/2 to it, ghost (1 - l/d) p_c.
//  - l^2 (div u)_c = l sum_f u_f . n_f with u_f the mean of the two nodes' u and u . n = 0 on every
//    wall, so sum_c l^2 (div u)_c = 0 exactly.
//  - Advection: Symmetric system: explicit, central differences of p^n (ghost = p_c at a closed wall,
//    -p_c at an open one) on the right-hand side. NonSymmetric system: implicit first-order upwind
//    in the matrix (same ghosts), backward Euler.
//  - Conservative form (gas.form = "conservative", phi_prev given): the capacity and grain terms
//    become (l^2/h)(phi_c^n P_c^{n+1} - phi_c^{n-1} P_c^n) + sum_f L_f (phi P)_f u_f . n_f, with
//    (phi P)_f the mean of the face's two nodes at p^n, L_f the face's length (hr for east and west,
//    l for north and south) and u . n = 0 on every wall: every face's flux leaves one node and enters
//    the other, so with closed walls sum_c area_c phi_c^n P_c^{n+1} = sum_c area_c phi_c^{n-1} P_c^n up
//    to the linear solve's residual.
//  - BDF2 (gas.scheme = "bdf2", p_prev given; theta = 1): the capacity term becomes
//    (phi_c l^2/h)(3/2 p_c^{n+1} - 2 p_c^n + 1/2 p_c^{n-1}), the diffusion stays implicit at n+1, and
//    the explicit terms (advection, the P_c of the source) see p* = 2 p^n - p^{n-1} (p_star), p
//    extrapolated to t_{n+1}, so that the gas alone is second order (SBDF2). phi, K's kappa and u are
//    the grains' at t_n for all levels: see GasPhase::Impl::solvePressure for the coupling's order.
//
// The 5-point pattern is built once; assemble() writes the values straight into the matrix's value
// array, column by column in the stored order (checked at construction), in parallel over rows, so
// results do not depend on the number of workers and nothing is allocated per step.
#include <Eigen/SparseCore>
#include <array>
#include <span>
#include <vector>

#include "engine/gas/gas_phase.hpp"
#include "solvers/pressure/pressure_solver.hpp"

namespace gg {

struct PressureAssemblyInput {
  std::span<const double> K;        // nodal conductivity P kappa / mu (m^2/s)
  std::span<const double> phi;      // capacity porosity (-)
  std::span<const double> ux, uy;   // grain velocity field (m/s)
  std::span<const double> p;        // p^n (Pa)
  std::span<const double> p_prev;   // p^{n-1} (Pa): BDF2 capacity term; empty: the theta scheme
  std::span<const double> p_star;   // p in the explicit terms (advection, source) (Pa); empty: p^n
  double p0 = 0;                    // P0 (Pa), for P_c = P0 + p_c^n in the source term
  double h = 0;                     // time step (s)
  double theta = 1;                 // 1 = backward Euler (-)
  PressureSystem system = PressureSystem::Symmetric;
  // gas.form = "conservative": phi^{n-1}, the capacity of the previous step (-); empty: the
  // advective form (1). Needs the symmetric system and the theta scheme.
  std::span<const double> phi_prev;
};

class PressureSystemBuilder {
 public:
  // Walls: open[0..3] = left, right, bottom, top (Dirichlet p = 0 when true).
  PressureSystemBuilder(const GasGrid &grid, std::array<bool, 4> open);
  PressureMatrix &matrix() { return A_; }
  const PressureMatrix &matrix() const { return A_; }
  // Fills A's values and b for one step.
  void assemble(const PressureAssemblyInput &in, Eigen::VectorXd &b);

 private:
  GasGrid g_;
  std::array<bool, 4> open_;
  PressureMatrix A_;
  std::vector<double> fE_, fN_;  // face conductivities: east face and north face of each node (m^2/s)
};

}  // namespace gg
