#pragma once
// The gas phase [docs/MODEL.md §2-§5]: grid, smoothing of grains onto it, the implicit pressure step and the
// pressure force back on the grains. Exists only when the scene enables gas: a dry World holds no
// GasPhase, so no grid is allocated and no pressure code runs. Eigen/SuiteSparse stay behind the pimpl.
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "core/gas_grid.hpp"
#include "core/grains.hpp"
#include "core/scene.hpp"
#include "core/solve_status.hpp"

namespace gg {


// What the gas phase carries from one step to the next besides p^n (pressure()/pressureMutable()):
// a checkpoint saves it and a resumed run restores it, so that the resumed run continues
// bit-identically. Node fields are not in it: smooth() recomputes them at the start of every step.
struct GasRestartState {
  double diameter = 0;                   // d in kappa (m), as computed for diameter_count grains
  uint64_t diameter_count = 0;           // grain count d was computed for (recomputed when it changes)
  std::vector<double> analysis_values;   // matrix values the symbolic analysis saw (UMFPACK reads them)
  int64_t solver_solves = 0;             // cg-lagged: solves so far (refresh every gas.lag)
  std::vector<double> factor_values;     // cg-lagged: matrix values of the preconditioner in use
  // p^(n-1), p^(n-2) (Pa) for the extrapolated guess, p^(n-1) also for gas.scheme = "bdf2"; kept
  // whatever gas.guess_order is; empty: none yet (the next step is then backward Euler with bdf2).
  std::vector<double> p_prev1, p_prev2;
  // gas.form = "conservative": phi^(n-1) (-), the capacity of the last solve; empty otherwise.
  std::vector<double> phi_prev;
};


// A distributed run's sum over its ranks: replaces each value by the sum of that value over all
// ranks, the same bits on every rank (parallel/). Empty on one process.
using RankSum = std::function<void(std::span<double>)>;

class GasPhase {
 public:
  GasPhase(const GasSettings &settings, const CellBox &box, const Grains &grains);
  ~GasPhase();
  GasPhase(GasPhase &&) noexcept;
  GasPhase &operator=(GasPhase &&) noexcept;

  // Stage 1: grains -> rho2, rho, rho_eff, phi, u on the grid (bilinear weights, wall fold-back).
  void smooth(const Grains &grains);
  // The same where `grains` are one rank's share: the node sums and the diameter's grain sums are
  // summed over the ranks by `sum` before the fields are formed, so every rank holds the whole grid.
  void smooth(const Grains &grains, const RankSum &sum);
  // Stage 2: p^n -> p^{n+1} with conductivities from t_n; h in s (constant from step to step with
  // gas.scheme = "bdf2": its coefficients assume h_{n-1} = h_n).
  PressureSolveStatus solvePressure(double h);
  // Stage 3: v_i += h F_P,i / m_i with F_P,i = -V_i sum_k s_ik (grad p)_k / rho_eff,k.
  void applyPressureForce(Grains &grains, double h) const;

  const GasGrid &grid() const;
  std::span<const double> rho2() const;   // 2-D solid fraction (-)
  std::span<const double> pressure() const;  // p = P - P0 (Pa)
  std::span<const double> ux() const;     // grain velocity field (m/s)
  std::span<const double> uy() const;
  std::span<double> pressureMutable();    // for tests and checkpoint restore (Pa)
  double pBottom() const;   // mean p over the bottom grid row (Pa)
  double pTop() const;      // mean p over the top grid row (Pa)
  double gasMass() const;   // integral of phi P dA (Pa m^2)

  // Node fields of the last smooth() and the last solve, for tests, benchmarks and outputs.
  std::span<const double> rhoEff() const;  // 3-D solid fraction after the cutoffs (-)
  std::span<const double> phi() const;     // porosity used as the capacity in (1) and in gasMass (-)
  std::span<const double> kappa() const;   // Carman-Kozeny permeability (m^2)
  double diameter() const;                 // d used in kappa: mean or <d^3>/<d^2> (m)
  const PressureSolveStatus &lastSolveStatus() const;

  // Checkpoint support. restore() takes a state of restartState() from a GasPhase of the same
  // settings and grid (p is restored separately through pressureMutable()): it redoes the symbolic
  // analysis on the saved values, rebuilds the lagged preconditioner, then smooths `grains` so that
  // the node fields match them. Throws std::runtime_error when the state does not fit.
  GasRestartState restartState() const;
  void restore(const GasRestartState &state, const Grains &grains);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace gg
