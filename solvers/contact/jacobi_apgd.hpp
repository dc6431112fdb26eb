#pragma once
// Two whole-vector contact solvers for the solver comparison (docs/STUDIES.md), behind the interface
// of the Gauss-Seidel solvers [docs/MODEL.md §6]: every row is updated from the same velocities, then the
// velocities are rebuilt from the impulses, v = v_free + M^-1 J^T p.
//  - JacobiSolver: relaxed projected Jacobi with a mass-split step;
//  - ApgdSolver: Nesterov-accelerated projected gradient (Mazhar, Heyn, Negrut, Tasora, ACM TOG 2015;
//    Chrono's ChSolverAPGD) on 1/2 p^T N p + r^T p, p >= 0, N = J M^-1 J^T, whose gradient at row
//    r is u_r + bias_r.
// Invariant (determinism): the row loops write only their own rows; the velocities are rebuilt by
// a loop over grains that gathers each grain's rows in a fixed order (GrainRows, ascending row
// index); sums are kept per chunk whose bounds depend only on the loop length and merged in chunk
// order. No atomics, no scheduling-dependent reduction: bit-identical for any number of workers.
// Both take the rows in detection order (Layout = DetectionOrder).
#include <cstdint>
#include <span>
#include <vector>

#include "core/contact_rows.hpp"
#include "solvers/contact/gauss_seidel.hpp"

namespace gg {

// Rows of each grain in compressed rows: rows touching grain k (as i or as j) are
// row[start[k] .. start[k+1]), in ascending row order. Walls have no entry. Rebuilt each solve.
struct GrainRows {
  std::vector<uint32_t> start;
  std::vector<uint32_t> row;
  std::vector<uint32_t> cursor;  // scratch of build
  void build(std::span<const ContactRow> rows, std::size_t n_grains);
  uint32_t count(std::size_t k) const { return start[k + 1] - start[k]; }
};

// Relaxed projected Jacobi, p_r <- max(0, p_r - omega s_r (u_r + bias_r)) for all r at once.
// Plain Jacobi (s_r = w_inv_r, omega = 1) may diverge [docs/MODEL.md §6]: a grain with c contacts receives
// c corrections that each assume they act alone. The step is mass-split instead (Tonge, Benevolenski,
// Voroshilov, ACM TOG 2012): s_r = 1 / (c_i/m_i + c_j/m_j), c_k the number of rows of grain k (walls
// count for their grain). By Cauchy-Schwarz on each grain's rows, x^T N x <= sum_r x_r^2 / s_r, so
// this is a projected gradient step in a metric that bounds N, and it converges for any
// 0 < omega < 2: omega is `contacts.relaxation` (validated in (0, 2)). The fixed point does not
// depend on s or omega.
class JacobiSolver {
 public:
  using Layout = DetectionOrder;
  ContactSolveStats solve(std::span<ContactRow> rows, const Layout &layout, std::span<Vec2> v,
                          std::span<const double> inv_mass, const ContactSolveParams &prm);

 private:
  GrainRows csr_;
  std::vector<Vec2> v_free_;
  std::vector<double> step_;     // omega s_r per row
  std::vector<double> partial_;  // per-chunk sums
};

// APGD as in Mazhar et al. 2015 (and ChSolverAPGD): L_0 = |N(p_0 - 1)| / |p_0 - 1|,
// step t = 1/L, backtracking (L <- 2L) until the quadratic upper bound holds, Nesterov momentum
// theta/beta, gradient restart when g^T (p_{k+1} - p_k) > 0, then L <- 0.9 L. `relaxation` is not
// used. An iteration (reported as a sweep) costs two row passes and one grain pass, plus one row
// and one grain pass per backtracking step.
//
// Stopping: the same rule as the Gauss-Seidel solvers, sum|p_{k+1} - p_k| / sum p_{k+1} < tolerance,
// capped by max_sweeps. For a gradient method this rule can stop early: the change per iteration
// is t |projected gradient|, and with t = 1/L small on an ill-conditioned pile the iterates can move
// slowly far from the solution (the paper stops on the projected-gradient residual and returns the
// best iterate by it). The comparison study judges accuracy by observables against a reference,
// not by this number.
class ApgdSolver {
 public:
  using Layout = DetectionOrder;
  ContactSolveStats solve(std::span<ContactRow> rows, const Layout &layout, std::span<Vec2> v,
                          std::span<const double> inv_mass, const ContactSolveParams &prm);

 private:
  GrainRows csr_;
  std::vector<Vec2> v_free_;
  std::vector<double> x_, xn_, y_, g_;  // per row: p_k, p_{k+1}, the extrapolated point, the gradient there
  std::vector<Vec2> vx_, vxn_, vy_;      // per grain: v(p_k), v(p_{k+1}), v(y)
  std::vector<double> partial_;
};

}  // namespace gg
