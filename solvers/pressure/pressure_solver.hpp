#pragma once
// Linear solvers for the implicit pressure step [docs/MODEL.md §5], behind one interface.
//
// The gas phase assembles A p^{n+1} = b on a fixed 5-point pattern (built and analysed once) and hands
// the matrix to a PressureSolver chosen once from GasSettings::solver:
//   cholmod    CHOLMOD LDL^T (simplicial) or LL^T (supernodal, gas.supernodal) of the symmetric system,
//              symbolic analysis once, numeric refactorisation every step;
//   umfpack    UMFPACK LU of the non-symmetric system (implicit upwind advection), symbolic once;
//   cg         Eigen's conjugate gradient (Jacobi preconditioner) warm-started from p^n;
//   cg-lagged  the same CG preconditioned by a CHOLMOD factorisation refreshed every gas.lag steps.
// With the simplicial factor, cholmod's and cg-lagged's triangular solves run on two workers
// (subtree_solve.hpp, gas.parallel_solve).
// The concrete solver is a std::variant inside the pimpl: one dispatch per solve, nothing per entry.
// Only engine/gas/*.cpp, the tests and the benchmarks include this header; GasPhase's public header
// never sees Eigen.
#include <Eigen/SparseCore>
#include <cstdint>
#include <memory>
#include <vector>

#include "core/scene.hpp"
#include "core/solve_status.hpp"

namespace gg {

// Column-major, compressed; the pattern never changes after construction.
using PressureMatrix = Eigen::SparseMatrix<double, Eigen::ColMajor, int>;

// Which system a solver needs assembled.
enum class PressureSystem {
  Symmetric,     // diffusion + capacity in A; advection explicit, on the right-hand side
  NonSymmetric,  // also the implicit upwind advection in A
};

class PressureSolver {
 public:
  explicit PressureSolver(const GasSettings &settings);
  ~PressureSolver();
  PressureSolver(PressureSolver &&) noexcept;
  PressureSolver &operator=(PressureSolver &&) noexcept;

  PressureSystem system() const;
  // Symbolic analysis of A's pattern; once, before the first solve. A's values may be anything finite.
  void analyze(const PressureMatrix &A);
  // Solves A x = b with A's current values. On entry x is the initial guess (p^n), on exit the
  // solution. A failed factorisation leaves x as it was; a non-converged CG leaves its last iterate.
  // The status carries ok = false and a message for: info() != Success, a non-finite result, CG not
  // converged within gas.max_iterations.
  PressureSolveStatus solve(const PressureMatrix &A, const Eigen::VectorXd &b, Eigen::VectorXd &x);

  // What a solver carries from one solve to the next (checkpoints): cg-lagged's solve counter and the
  // matrix values its current preconditioner factor was computed from; nothing for the others.
  struct State {
    int64_t solves = 0;                 // solves since construction, modulo the refresh logic (-)
    std::vector<double> factor_values;  // A's values at the last refresh (empty: no factor in use)
  };
  State state() const;
  // Restores a State of a solver with the same settings, after analyze(). A (the analysed pattern)
  // is scratch: it receives factor_values, which are factorised when the lagged factor is in use.
  // Returns false when the sizes do not match or the factorisation fails.
  bool restore(PressureMatrix &A, const State &s);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace gg
