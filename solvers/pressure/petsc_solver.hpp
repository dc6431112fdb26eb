#pragma once
// gas.solver = "petsc": PETSc's CG preconditioned by hypre's algebraic multigrid (BoomerAMG) on
// PETSC_COMM_WORLD. The multigrid hierarchy is built from A every gas.lag solves (and after a solve
// that needed more than gas.refresh_iterations, when > 0), as cg-lagged's factor. In a distributed run every rank holds the whole system (the
// grid is whole on every rank) and sets the rows PETSc gives it; the solve runs on all ranks, and
// the solution is gathered back to each. On one process it is one more single-process solver. Built
// where PETSc is found (GASGRAIN_PETSC); without it the setting is refused.
#include <Eigen/SparseCore>
#include <memory>
#include <vector>

#include "core/scene.hpp"
#include "core/solve_status.hpp"

namespace gg {

// True when this build has the PETSc solver.
bool petscAvailable();
// Ends PETSc if the solver started it (before MPI_Finalize: the distributed run's MPI session calls
// it; a one-process run ends PETSc at exit).
void petscFinalizeIfInitialized();

class PetscPressureSolver {
 public:
  explicit PetscPressureSolver(const GasSettings &settings);  // throws SceneError without PETSc
  ~PetscPressureSolver();
  PetscPressureSolver(PetscPressureSolver &&) noexcept;
  PetscPressureSolver &operator=(PetscPressureSolver &&) noexcept;
  bool analyze(const Eigen::SparseMatrix<double, Eigen::ColMajor, int> &A);
  PressureSolveStatus solve(const Eigen::SparseMatrix<double, Eigen::ColMajor, int> &A, const Eigen::VectorXd &b,
                            Eigen::VectorXd &x);
  // Checkpoints: solves so far and A's values at the last refresh; restore() rebuilds the hierarchy
  // from those values (A is scratch), so that a resume continues bit-identically.
  long solves() const;
  const std::vector<double> &refreshValues() const;
  bool restore(Eigen::SparseMatrix<double, Eigen::ColMajor, int> &A, long solves, const std::vector<double> &values);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace gg
