#include "solvers/pressure/petsc_solver.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cstdlib>
#include <stdexcept>

#include "core/errors.hpp"

#ifdef GASGRAIN_HAVE_PETSC
#include <petscksp.h>
#endif

namespace gg {

#ifndef GASGRAIN_HAVE_PETSC

bool petscAvailable() { return false; }
void petscFinalizeIfInitialized() {}
struct PetscPressureSolver::Impl {};
PetscPressureSolver::PetscPressureSolver(const GasSettings &) {
  throw SceneError("gas.solver", "petsc", "this build has no PETSc (tools/setup.sh installs libpetsc-real-dev; reconfigure)");
}
PetscPressureSolver::~PetscPressureSolver() = default;
PetscPressureSolver::PetscPressureSolver(PetscPressureSolver &&) noexcept = default;
PetscPressureSolver &PetscPressureSolver::operator=(PetscPressureSolver &&) noexcept = default;
bool PetscPressureSolver::analyze(const Eigen::SparseMatrix<double, Eigen::ColMajor, int> &) { return false; }
PressureSolveStatus PetscPressureSolver::solve(const Eigen::SparseMatrix<double, Eigen::ColMajor, int> &,
                                               const Eigen::VectorXd &, Eigen::VectorXd &) {
  return {false, 0, 0, "petsc: not in this build"};
}
long PetscPressureSolver::solves() const { return 0; }
const std::vector<double> &PetscPressureSolver::refreshValues() const {
  static const std::vector<double> none;
  return none;
}
bool PetscPressureSolver::restore(Eigen::SparseMatrix<double, Eigen::ColMajor, int> &, long, const std::vector<double> &) {
  return false;
}

#else

namespace {

bool g_started = false;  // this program called PetscInitialize (the one piece of process state PETSc needs)

void finalizeAtExit() { petscFinalizeIfInitialized(); }

void startPetsc() {
  PetscBool done = PETSC_FALSE;
  PetscInitialized(&done);
  if (done) return;
  // PETSc's own handlers would take over SIGSEGV and friends from the run's; its options database
  // stays empty (nothing is read from the command line or files).
  PetscOptionsSetValue(nullptr, "-no_signal_handler", nullptr);
  if (PetscInitializeNoArguments() != 0) throw std::runtime_error("petsc: PetscInitialize failed");
  g_started = true;
  std::atexit(finalizeAtExit);
}

void check(PetscErrorCode e, const char *what) {
  if (e != 0) throw std::runtime_error(fmt::format("petsc: {} failed (error {})", what, static_cast<int>(e)));
}

}  // namespace

bool petscAvailable() { return true; }

void petscFinalizeIfInitialized() {
  PetscBool done = PETSC_FALSE;
  PetscFinalized(&done);
  if (g_started && !done) PetscFinalize();
  g_started = false;
}

struct PetscPressureSolver::Impl {
  GasSettings s;
  Mat A = nullptr;
  Vec b = nullptr, x = nullptr, all = nullptr;
  KSP ksp = nullptr;
  VecScatter to_all = nullptr;
  PetscInt lo = 0, hi = 0, n = 0;
  int lag = 1, refresh_iterations = 0;
  long solves = 0;
  std::vector<double> refresh_values;  // A's values when the hierarchy was last built
  // A's values of this rank's rows into the PETSc matrix (A symmetric: column k is row k).
  void setMatrix(const Eigen::SparseMatrix<double, Eigen::ColMajor, int> &M) {
    static_assert(sizeof(PetscInt) == sizeof(int) && sizeof(PetscScalar) == sizeof(double));
    const int *outer = M.outerIndexPtr(), *inner = M.innerIndexPtr();
    const double *val = M.valuePtr();
    for (PetscInt k = lo; k < hi; ++k) {
      const int first = outer[k], last = outer[k + 1];  // compressed: no inner non-zeros counts
      check(MatSetValues(A, 1, &k, last - first, inner + first, val + first, INSERT_VALUES), "MatSetValues");
    }
    check(MatAssemblyBegin(A, MAT_FINAL_ASSEMBLY), "MatAssemblyBegin");
    check(MatAssemblyEnd(A, MAT_FINAL_ASSEMBLY), "MatAssemblyEnd");
  }
  // A fresh KSP at every refresh, so that a rebuilt hierarchy depends on nothing before it (a resumed
  // run's first refresh is its first set-up).
  void makeKsp() {
    if (ksp) KSPDestroy(&ksp);
    check(KSPCreate(PETSC_COMM_WORLD, &ksp), "KSPCreate");
    check(KSPSetType(ksp, KSPCG), "KSPSetType");
    PC pc;
    check(KSPGetPC(ksp, &pc), "KSPGetPC");
    // hypre's BoomerAMG: a resumed run continues it bit-identically (PETSc's GAMG did not: its
    // set-up depends on what the process did before), and it took half GAMG's time per step here.
    check(PCSetType(pc, PCHYPRE), "PCSetType");
    check(PCHYPRESetType(pc, "boomeramg"), "PCHYPRESetType");
    // Relative to |b|, as the other CG solvers' gas.tolerance. No divergence test on the residual's
    // size: an extrapolated guess (gas.guess_order) can start 1e5 |b| away after a fast decay, and CG
    // still converges from there; non-finite values are caught on their own.
    check(KSPSetTolerances(ksp, s.tolerance, 0.0, 1e300, s.max_iterations), "KSPSetTolerances");
    check(KSPSetNormType(ksp, KSP_NORM_UNPRECONDITIONED), "KSPSetNormType");
    check(KSPSetInitialGuessNonzero(ksp, PETSC_TRUE), "KSPSetInitialGuessNonzero");
    // $PETSC_OPTIONS may tune the solver (e.g. "-pc_hypre_boomeramg_strong_threshold 0.5"); empty, these
    // settings hold.
    check(KSPSetFromOptions(ksp), "KSPSetFromOptions");
  }
  // The hierarchy from the matrix now set.
  void rebuild(const Eigen::SparseMatrix<double, Eigen::ColMajor, int> &M) {
    refresh_values.assign(M.valuePtr(), M.valuePtr() + M.nonZeros());
    makeKsp();
    check(KSPSetOperators(ksp, A, A), "KSPSetOperators");
    check(KSPSetUp(ksp), "KSPSetUp");
    check(KSPSetReusePreconditioner(ksp, PETSC_TRUE), "KSPSetReusePreconditioner");
  }
  ~Impl() {
    PetscBool done = PETSC_FALSE;
    PetscFinalized(&done);
    if (done) return;
    if (ksp) KSPDestroy(&ksp);
    if (to_all) VecScatterDestroy(&to_all);
    if (all) VecDestroy(&all);
    if (x) VecDestroy(&x);
    if (b) VecDestroy(&b);
    if (A) MatDestroy(&A);
  }
};

PetscPressureSolver::PetscPressureSolver(const GasSettings &settings) : impl_(std::make_unique<Impl>()) {
  impl_->s = settings;
  impl_->lag = std::max(1, settings.lag);
  impl_->refresh_iterations = std::max(0, settings.refresh_iterations);
  startPetsc();
}
PetscPressureSolver::~PetscPressureSolver() = default;
PetscPressureSolver::PetscPressureSolver(PetscPressureSolver &&) noexcept = default;
PetscPressureSolver &PetscPressureSolver::operator=(PetscPressureSolver &&) noexcept = default;

bool PetscPressureSolver::analyze(const Eigen::SparseMatrix<double, Eigen::ColMajor, int> &M) {
  Impl &m = *impl_;
  m.n = static_cast<PetscInt>(M.rows());
  check(MatCreate(PETSC_COMM_WORLD, &m.A), "MatCreate");
  check(MatSetSizes(m.A, PETSC_DECIDE, PETSC_DECIDE, m.n, m.n), "MatSetSizes");
  check(MatSetType(m.A, MATAIJ), "MatSetType");
  // The 5-point pattern: at most 5 entries per row, in or out of the rank's diagonal block.
  check(MatSeqAIJSetPreallocation(m.A, 5, nullptr), "MatSeqAIJSetPreallocation");
  check(MatMPIAIJSetPreallocation(m.A, 5, nullptr, 5, nullptr), "MatMPIAIJSetPreallocation");
  check(MatGetOwnershipRange(m.A, &m.lo, &m.hi), "MatGetOwnershipRange");
  // The symmetric system (diffusion + capacity) is positive definite.
  check(MatSetOption(m.A, MAT_SPD, PETSC_TRUE), "MatSetOption");
  check(MatCreateVecs(m.A, &m.x, &m.b), "MatCreateVecs");
  check(VecScatterCreateToAll(m.x, &m.to_all, &m.all), "VecScatterCreateToAll");
  m.makeKsp();
  return true;
}

PressureSolveStatus PetscPressureSolver::solve(const Eigen::SparseMatrix<double, Eigen::ColMajor, int> &M,
                                               const Eigen::VectorXd &rhs, Eigen::VectorXd &out) {
  Impl &m = *impl_;
  try {
    m.setMatrix(M);
    if (m.solves++ % m.lag == 0) m.rebuild(M);
    else check(KSPSetOperators(m.ksp, m.A, m.A), "KSPSetOperators");  // new values, the hierarchy kept
    PetscScalar *pb, *px;
    check(VecGetArray(m.b, &pb), "VecGetArray");
    check(VecGetArray(m.x, &px), "VecGetArray");
    for (PetscInt k = m.lo; k < m.hi; ++k) {
      pb[k - m.lo] = rhs[k];
      px[k - m.lo] = out[k];
    }
    check(VecRestoreArray(m.b, &pb), "VecRestoreArray");
    check(VecRestoreArray(m.x, &px), "VecRestoreArray");
    check(KSPSolve(m.ksp, m.b, m.x), "KSPSolve");
    PetscInt its = 0;
    KSPConvergedReason why;
    PetscReal rnorm = 0, bnorm = 0;
    check(KSPGetIterationNumber(m.ksp, &its), "KSPGetIterationNumber");
    check(KSPGetConvergedReason(m.ksp, &why), "KSPGetConvergedReason");
    check(KSPGetResidualNorm(m.ksp, &rnorm), "KSPGetResidualNorm");
    check(VecNorm(m.b, NORM_2, &bnorm), "VecNorm");
    check(VecScatterBegin(m.to_all, m.x, m.all, INSERT_VALUES, SCATTER_FORWARD), "VecScatterBegin");
    check(VecScatterEnd(m.to_all, m.x, m.all, INSERT_VALUES, SCATTER_FORWARD), "VecScatterEnd");
    const PetscScalar *pa;
    check(VecGetArrayRead(m.all, &pa), "VecGetArrayRead");
    Eigen::VectorXd sol = Eigen::Map<const Eigen::VectorXd>(pa, m.n);
    check(VecRestoreArrayRead(m.all, &pa), "VecRestoreArrayRead");
    PressureSolveStatus st;
    st.iterations = static_cast<int>(its);
    st.residual = bnorm > 0 ? rnorm / bnorm : rnorm;
    if (!sol.allFinite()) return {false, st.iterations, st.residual, "petsc: non-finite pressure"};
    out = sol;
    if (m.refresh_iterations > 0 && its > m.refresh_iterations) m.solves = 0;
    if (why < 0) {
      st.ok = false;
      st.message = fmt::format("petsc: CG + BoomerAMG not converged after {} iterations (reason {}, residual {:.3g})", its,
                               static_cast<int>(why), st.residual);
    }
    return st;
  } catch (const std::exception &e) {
    return {false, 0, 0, e.what()};
  }
}

long PetscPressureSolver::solves() const { return impl_->solves; }
const std::vector<double> &PetscPressureSolver::refreshValues() const { return impl_->refresh_values; }

bool PetscPressureSolver::restore(Eigen::SparseMatrix<double, Eigen::ColMajor, int> &M, long solves,
                                  const std::vector<double> &values) {
  Impl &m = *impl_;
  m.solves = solves;
  if (solves % m.lag == 0) return true;  // the next solve rebuilds the hierarchy anyway
  if (values.size() != static_cast<std::size_t>(M.nonZeros())) return false;
  try {
    std::copy(values.begin(), values.end(), M.valuePtr());
    m.setMatrix(M);
    m.rebuild(M);
    return true;
  } catch (const std::exception &) {
    return false;
  }
}

#endif

}  // namespace gg
