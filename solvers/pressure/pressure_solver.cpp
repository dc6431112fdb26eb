// Pressure solvers [docs/MODEL.md §5]: CHOLMOD, UMFPACK, CG and CG preconditioned by a lagged CHOLMOD factor.
// Lifecycle as Eigen documents it: analyzePattern once, factorize when values change, solve, check
// info(). All work vectors are sized at analyze(); a solve allocates nothing of ours (CHOLMOD's solve
// reuses its workspaces through cholmod_solve2; Eigen's CG keeps four internal vectors per call and
// UMFPACK its refinement workspace, which we do not control).
#include "solvers/pressure/pressure_solver.hpp"
#include "solvers/pressure/petsc_solver.hpp"

#include <fmt/format.h>

#include <Eigen/CholmodSupport>
#include <Eigen/IterativeLinearSolvers>
#include <Eigen/UmfPackSupport>
#include <algorithm>
#include <type_traits>
#include <variant>

#include "solvers/pressure/subtree_solve.hpp"

namespace gg {

namespace {

using Vec = Eigen::VectorXd;

// Eigen's CHOLMOD wrapper (Decomp = CholmodSimplicialLDLT or CholmodSupernodalLLT) plus a solve into
// the caller's memory via cholmod_solve2, which keeps its result and workspace between calls.
template <class Decomp>
class CholmodFactor : public Decomp {
 public:
  CholmodFactor() = default;
  CholmodFactor(const CholmodFactor &) = delete;
  CholmodFactor &operator=(const CholmodFactor &) = delete;
  ~CholmodFactor() {
    cholmod_common &c = this->cholmod();
    if (X_) cholmod_free_dense(&X_, &c);
    if (Y_) cholmod_free_dense(&Y_, &c);
    if (E_) cholmod_free_dense(&E_, &c);
  }
  // x = A^{-1} b with the current factor; false when CHOLMOD reports a failure.
  bool solveInto(const double *b, double *x, int n) {
    cholmod_dense B{};
    B.nrow = B.nzmax = B.d = static_cast<std::size_t>(n);
    B.ncol = 1;
    B.x = const_cast<double *>(b);  // read only: CHOLMOD's API takes a non-const pointer
    B.xtype = CHOLMOD_REAL;
    B.dtype = CHOLMOD_DOUBLE;
    if (!cholmod_solve2(CHOLMOD_A, this->m_cholmodFactor, &B, nullptr, &X_, nullptr, &Y_, &E_, &this->cholmod()))
      return false;
    std::copy_n(static_cast<const double *>(X_->x), n, x);
    return true;
  }
  const cholmod_factor *factor() const { return this->m_cholmodFactor; }

 private:
  cholmod_dense *X_ = nullptr, *Y_ = nullptr, *E_ = nullptr;
};

using SimplicialFactor = CholmodFactor<Eigen::CholmodSimplicialLDLT<PressureMatrix, Eigen::Lower>>;
using SupernodalFactor = CholmodFactor<Eigen::CholmodSupernodalLLT<PressureMatrix, Eigen::Lower>>;

// A CHOLMOD factorisation of the symmetric system, simplicial or supernodal, chosen at construction.
// The full matrix is passed; CHOLMOD reads its lower triangle.
class DirectFactor {
 public:
  DirectFactor(bool supernodal, bool parallel_solve) : parallel_solve_(parallel_solve) {
    if (supernodal)
      f_ = std::make_unique<SupernodalFactor>();
    else
      f_ = std::make_unique<SimplicialFactor>();
    // Fill-reducing ordering: try AMD, METIS and CHOLMOD's nested dissection and keep the best
    // (CHOLMOD's default stops at AMD for our matrices). Paid once at analysis (~0.2 s on the paper
    // grid); on 160 x 194 nested dissection gives 10 % less fill and ~35 % faster factorisations.
    std::visit([](auto &f) { f->cholmod().nmethods = 4; }, f_);
  }
  bool analyze(const PressureMatrix &A) {
    return std::visit([&](auto &f) { f->analyzePattern(A); return f->info() == Eigen::Success; }, f_);
  }
  bool factorize(const PressureMatrix &A) {
    const bool ok = std::visit([&](auto &f) { f->factorize(A); return f->info() == Eigen::Success; }, f_);
    if (ok) planSubtreeSolve();
    return ok;
  }
  bool solveInto(const double *b, double *x, int n) {
    if (subtree_.planned() && n == view_.n) {
      subtree_.solve(view_, b, x);
      return true;
    }
    return std::visit([&](auto &f) { return f->solveInto(b, x, n); }, f_);
  }
  int status() const {
    return std::visit([](auto &f) { return f->cholmod().status; }, f_);
  }

 private:
  // A simplicial LDL^T factor is solved on two workers (subtree_solve.hpp); the plan depends only
  // on L's pattern, so it is made again only when CHOLMOD has moved L's arrays.
  void planSubtreeSolve() {
    const auto *simplicial = parallel_solve_ ? std::get_if<std::unique_ptr<SimplicialFactor>>(&f_) : nullptr;
    const cholmod_factor *L = simplicial ? (*simplicial)->factor() : nullptr;
    if (!L || L->is_super || L->is_ll || L->itype != CHOLMOD_INT || L->xtype != CHOLMOD_REAL) {
      view_ = {};
      return;
    }
    const LdlFactorView v = ldlFactorView(*L);
    if (v == view_) return;
    view_ = v;
    subtree_.plan(view_);
  }

  std::variant<std::unique_ptr<SimplicialFactor>, std::unique_ptr<SupernodalFactor>> f_;
  bool parallel_solve_;
  SubtreeLdlSolve subtree_;
  LdlFactorView view_;
};

// Eigen preconditioner concept around a DirectFactor owned by CgLaggedSolver: compute/factorize are
// no-ops because the owner refreshes the factor itself every `lag` steps (Eigen's CG calls compute on
// every solve). solve(r) applies the lagged A^{-1}.
class LaggedCholmodPreconditioner {
 public:
  using Scalar = double;
  using StorageIndex = int;
  enum { ColsAtCompileTime = Eigen::Dynamic, MaxColsAtCompileTime = Eigen::Dynamic };

  LaggedCholmodPreconditioner() = default;
  template <typename M>
  explicit LaggedCholmodPreconditioner(const M &) {}

  void attach(DirectFactor *f, int n) { factor_ = f; n_ = n; }
  Eigen::Index rows() const { return n_; }
  Eigen::Index cols() const { return n_; }
  template <typename M>
  LaggedCholmodPreconditioner &analyzePattern(const M &) { return *this; }
  template <typename M>
  LaggedCholmodPreconditioner &factorize(const M &) { return *this; }
  template <typename M>
  LaggedCholmodPreconditioner &compute(const M &) { return *this; }

  template <typename Rhs, typename Dest>
  void _solve_impl(const Rhs &b, Dest &x) const {
    const Eigen::Ref<const Vec> bb(b);
    x.resize(n_);
    if (!factor_->solveInto(bb.data(), x.data(), n_)) x = bb;  // fall back to no preconditioning
  }
  template <typename Rhs>
  Eigen::Solve<LaggedCholmodPreconditioner, Rhs> solve(const Eigen::MatrixBase<Rhs> &b) const {
    return Eigen::Solve<LaggedCholmodPreconditioner, Rhs>(*this, b.derived());
  }
  Eigen::ComputationInfo info() const { return Eigen::Success; }

 private:
  DirectFactor *factor_ = nullptr;
  int n_ = 0;
};

bool allFinite(const Vec &x) { return x.allFinite(); }

double relativeResidual(const PressureMatrix &A, const Vec &b, const Vec &x, Vec &r) {
  r.noalias() = A * x;
  r -= b;
  const double bn = b.norm();
  return bn > 0 ? r.norm() / bn : r.norm();
}

PressureSolveStatus failed(std::string msg, int iterations = 0, double residual = 0) {
  PressureSolveStatus st;
  st.ok = false;
  st.iterations = iterations;
  st.residual = residual;
  st.message = std::move(msg);
  return st;
}

// cholmod: refactorise every step.
struct CholmodSolver {
  DirectFactor factor;
  Vec x_tmp, r;
  explicit CholmodSolver(const GasSettings &s) : factor(s.supernodal, s.parallel_solve) {}
  static constexpr PressureSystem system = PressureSystem::Symmetric;
  bool analyze(const PressureMatrix &A) {
    x_tmp.resize(A.rows());
    r.resize(A.rows());
    return factor.analyze(A);
  }
  PressureSolveStatus solve(const PressureMatrix &A, const Vec &b, Vec &x) {
    if (!factor.factorize(A))
      return failed(fmt::format("cholmod: factorisation failed (not positive definite?), status {}", factor.status()));
    if (!factor.solveInto(b.data(), x_tmp.data(), static_cast<int>(b.size())))
      return failed(fmt::format("cholmod: solve failed, status {}", factor.status()));
    if (!allFinite(x_tmp)) return failed("cholmod: non-finite pressure", 1);
    x.swap(x_tmp);
    PressureSolveStatus st;
    st.iterations = 1;
    st.residual = relativeResidual(A, b, x, r);
    return st;
  }
};

// umfpack: LU of the non-symmetric system, symbolic once, numeric every step.
struct UmfpackSolver {
  Eigen::UmfPackLU<PressureMatrix> lu;
  Vec x_tmp, r;
  explicit UmfpackSolver(const GasSettings &) {}
  static constexpr PressureSystem system = PressureSystem::NonSymmetric;
  bool analyze(const PressureMatrix &A) {
    x_tmp.resize(A.rows());
    r.resize(A.rows());
    lu.analyzePattern(A);
    return lu.info() == Eigen::Success;
  }
  PressureSolveStatus solve(const PressureMatrix &A, const Vec &b, Vec &x) {
    lu.factorize(A);
    if (lu.info() != Eigen::Success) return failed("umfpack: numeric factorisation failed (singular matrix?)");
    x_tmp = lu.solve(b);
    if (lu.info() != Eigen::Success) return failed("umfpack: solve failed");
    if (!allFinite(x_tmp)) return failed("umfpack: non-finite pressure", 1);
    x.swap(x_tmp);
    PressureSolveStatus st;
    st.iterations = 1;
    st.residual = relativeResidual(A, b, x, r);
    return st;
  }
};

// Common CG driver: Eigen's ConjugateGradient on the full (Lower|Upper) matrix, warm start from x.
// Reported iterations = updates of x (matrix-vector products after the initial residual). Eigen's
// iterations() counts one less when it converges (the converging update breaks the loop before the
// count), max_iterations when it does not, and 0 when the guess already meets the tolerance and x is
// returned untouched. x0 is scratch for telling the last two apart.
template <class Cg>
PressureSolveStatus runCg(Cg &cg, const PressureMatrix &A, const Vec &b, Vec &x, Vec &x0, const char *name) {
  cg.compute(A);
  x0 = x;
  x = cg.solveWithGuess(b, x);
  const int eigen_it = static_cast<int>(cg.iterations());
  const int it = cg.info() != Eigen::Success ? eigen_it : (eigen_it > 0 || x != x0 ? eigen_it + 1 : 0);
  const double err = cg.error();
  if (!allFinite(x)) return failed(fmt::format("{}: non-finite pressure after {} iterations", name, it), it, err);
  if (cg.info() != Eigen::Success)
    return failed(fmt::format("{}: not converged after {} iterations (residual {:.3g} > tolerance {:.3g})", name, it,
                              err, cg.tolerance()),
                  it, err);
  PressureSolveStatus st;
  st.iterations = it;
  st.residual = err;
  return st;
}

struct CgSolver {
  Eigen::ConjugateGradient<PressureMatrix, Eigen::Lower | Eigen::Upper> cg;
  Vec x0;
  explicit CgSolver(const GasSettings &s) {
    cg.setTolerance(s.tolerance);
    cg.setMaxIterations(s.max_iterations);
  }
  static constexpr PressureSystem system = PressureSystem::Symmetric;
  bool analyze(const PressureMatrix &A) {
    x0.resize(A.rows());
    return true;
  }
  PressureSolveStatus solve(const PressureMatrix &A, const Vec &b, Vec &x) { return runCg(cg, A, b, x, x0, "cg"); }
};

// cg-lagged: CHOLMOD factor refreshed every `lag` solves (the first solve included), and after a
// solve that needed more than `refresh_iterations` iterations (> 0), CG on top. The refresh is
// due when solves % lag == 0, so a solve that asks for one sets solves = 0: the checkpoint's
// counter carries the request.
struct CgLaggedSolver {
  DirectFactor factor;
  Eigen::ConjugateGradient<PressureMatrix, Eigen::Lower | Eigen::Upper, LaggedCholmodPreconditioner> cg;
  Vec x0;
  int lag, refresh_iterations;
  long solves = 0;
  std::vector<double> factor_values;  // A's values at the last refresh, for checkpoints
  explicit CgLaggedSolver(const GasSettings &s)
      : factor(s.supernodal, s.parallel_solve), lag(std::max(1, s.lag)), refresh_iterations(std::max(0, s.refresh_iterations)) {
    cg.setTolerance(s.tolerance);
    cg.setMaxIterations(s.max_iterations);
  }
  static constexpr PressureSystem system = PressureSystem::Symmetric;
  bool analyze(const PressureMatrix &A) {
    cg.preconditioner().attach(&factor, static_cast<int>(A.rows()));
    x0.resize(A.rows());
    return factor.analyze(A);
  }
  PressureSolveStatus solve(const PressureMatrix &A, const Vec &b, Vec &x) {
    if (solves++ % lag == 0) {
      factor_values.assign(A.valuePtr(), A.valuePtr() + A.nonZeros());
      if (!factor.factorize(A)) {
        solves = 0;  // retry the refresh next step
        return failed(fmt::format("cg-lagged: preconditioner factorisation failed, status {}", factor.status()));
      }
    }
    PressureSolveStatus st = runCg(cg, A, b, x, x0, "cg-lagged");
    if (refresh_iterations > 0 && st.iterations > refresh_iterations) solves = 0;
    return st;
  }
};

// petsc: CG + BoomerAMG across the ranks (petsc_solver.hpp), the hierarchy refreshed as cg-lagged's factor.
struct PetscSolver {
  PetscPressureSolver p;
  explicit PetscSolver(const GasSettings &s) : p(s) {}
  static constexpr PressureSystem system = PressureSystem::Symmetric;
  bool analyze(const PressureMatrix &A) { return p.analyze(A); }
  PressureSolveStatus solve(const PressureMatrix &A, const Vec &b, Vec &x) { return p.solve(A, b, x); }
};

}  // namespace

// Restart state: only cg-lagged carries any (its factor is rebuilt from the saved values).
namespace {
PressureSolver::State solverState(const CgLaggedSolver &s) { return {s.solves, s.factor_values}; }
PressureSolver::State solverState(const PetscSolver &s) { return {s.p.solves(), s.p.refreshValues()}; }
template <class S>
PressureSolver::State solverState(const S &) { return {}; }

bool restoreSolver(CgLaggedSolver &s, PressureMatrix &A, const PressureSolver::State &st) {
  s.solves = static_cast<long>(st.solves);
  s.factor_values = st.factor_values;
  if (st.solves % s.lag == 0) return true;  // the next solve refreshes the factor anyway
  if (st.factor_values.size() != static_cast<std::size_t>(A.nonZeros())) return false;
  std::copy(st.factor_values.begin(), st.factor_values.end(), A.valuePtr());
  return s.factor.factorize(A);
}
bool restoreSolver(PetscSolver &s, PressureMatrix &A, const PressureSolver::State &st) {
  return s.p.restore(A, static_cast<long>(st.solves), st.factor_values);
}
template <class S>
bool restoreSolver(S &, PressureMatrix &, const PressureSolver::State &st) {
  return st.solves == 0 && st.factor_values.empty();
}
}  // namespace

// The solvers hold library objects that cannot move (UmfPackLU), so the variant is emplaced in place.
struct PressureSolver::Impl {
  std::variant<std::monostate, CholmodSolver, UmfpackSolver, CgSolver, CgLaggedSolver, PetscSolver> s;
  PressureSystem system = PressureSystem::Symmetric;
  bool analysed = false;
};

PressureSolver::PressureSolver(const GasSettings &settings) : impl_(std::make_unique<Impl>()) {
  switch (settings.solver) {
    case PressureSolverKind::Cholmod: impl_->s.emplace<CholmodSolver>(settings); break;
    case PressureSolverKind::Umfpack: impl_->s.emplace<UmfpackSolver>(settings); break;
    case PressureSolverKind::Cg: impl_->s.emplace<CgSolver>(settings); break;
    case PressureSolverKind::CgLagged: impl_->s.emplace<CgLaggedSolver>(settings); break;
    case PressureSolverKind::Petsc: impl_->s.emplace<PetscSolver>(settings); break;
  }
  impl_->system = std::visit(
      [](auto &x) {
        if constexpr (std::is_same_v<std::decay_t<decltype(x)>, std::monostate>)
          return PressureSystem::Symmetric;
        else
          return std::decay_t<decltype(x)>::system;
      },
      impl_->s);
}
PressureSolver::~PressureSolver() = default;
PressureSolver::PressureSolver(PressureSolver &&) noexcept = default;
PressureSolver &PressureSolver::operator=(PressureSolver &&) noexcept = default;

PressureSystem PressureSolver::system() const { return impl_->system; }

void PressureSolver::analyze(const PressureMatrix &A) {
  impl_->analysed = std::visit(
      [&](auto &x) {
        if constexpr (std::is_same_v<std::decay_t<decltype(x)>, std::monostate>)
          return false;
        else
          return x.analyze(A);
      },
      impl_->s);
}

PressureSolveStatus PressureSolver::solve(const PressureMatrix &A, const Eigen::VectorXd &b, Eigen::VectorXd &x) {
  if (!impl_->analysed) return failed("pressure solver: symbolic analysis failed or was not run");
  return std::visit(
      [&](auto &s) -> PressureSolveStatus {
        if constexpr (std::is_same_v<std::decay_t<decltype(s)>, std::monostate>)
          return failed("pressure solver: none selected");
        else
          return s.solve(A, b, x);
      },
      impl_->s);
}

PressureSolver::State PressureSolver::state() const {
  return std::visit(
      [](const auto &s) -> State {
        if constexpr (std::is_same_v<std::decay_t<decltype(s)>, std::monostate>)
          return {};
        else
          return solverState(s);
      },
      impl_->s);
}

bool PressureSolver::restore(PressureMatrix &A, const State &st) {
  return std::visit(
      [&](auto &s) -> bool {
        if constexpr (std::is_same_v<std::decay_t<decltype(s)>, std::monostate>)
          return false;
        else
          return restoreSolver(s, A, st);
      },
      impl_->s);
}

}  // namespace gg
