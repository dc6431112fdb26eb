#pragma once
// A contact solver of the Newton family [docs/MODEL.md §6.4]: the same LCP as the Gauss-Seidel
// solvers, 0 <= p_k _|_ u_k + b_k >= 0 with v = v_free + M^-1 J^T p, solved to rounding by a
// primal-dual active-set (semismooth Newton) iteration on the natural map min(u + b, W_kk p)
// (Hintermueller, Ito, Kunisch, SIAM J. Optim. 13, 2003), with an interior-point fall-back. Every
// linear system is a sparse LDL^T of rows of the Delassus matrix W = J M^-1 J^T, built from the rows
// (W_kl = sum over the grains g shared by rows k and l of +-(n_k . n_l) / m_g), factorised by
// CHOLMOD's simplicial LDL^T: no threads, no BLAS.
//
// Active-set iteration, from p >= 0 (the warm start) and its velocities:
//  1. r = u + b on every row; stop when the contact error max_k |min(r_k, p_k / w_inv_k)| (the one
//     of contactError()) is below the threshold (below);
//  2. A = {k : p_k / w_inv_k > r_k}, the rows where the natural map takes u + b; p_I = 0;
//  3. the Newton point: (W_AA + eps D_A) dp_A = -(u_A + b_A) evaluated with p_I = 0, p_A += dp_A;
//  4. its projection max(0, .) is taken if it lowers the dual energy
//     f(p) = 1/2 p^T W p + p^T (J v_free + b) by Armijo's rule (or solves the rows to the threshold),
//     else halved twice along the projection arc; a step still rejected ends the iteration.
// A repeated active set reuses its factorisation. On a warm-started step of a settling heap it
// converges in a few iterations, with the full step every time.
//
// Regularisation: W_AA is singular in a loaded packing (more rows than degrees of freedom: the
// impulses are not unique, the velocities are). Step 3 adds eps D, D = diag W, eps = 1e-10, to the
// Newton matrix only: a step on the exact residual with a Jacobian regularised by a tiny proximal
// term, the correction of least D-norm that zeroes the residual (to 1e-10), i.e. the impulses
// nearest the current ones among the many of the same velocities. The residual is always evaluated
// without eps, so the fixed point is the LCP's (Tikhonov on W itself would leave r_k = -eps W_kk p_k
// on the active rows); eps only keeps the LDL^T positive definite.
//
// Why a fall-back: when the equations u_A + b_A = 0 are inconsistent (A holds a row that must open,
// in a hyperstatic part of a packing), the Newton point moves the impulses by 1/eps along a
// self-stress (J^T y = 0) and its projection is rejected. Then Mehrotra's predictor-corrector
// interior point on the monotone LCP takes over from the current p (x, s > 0, s = W x + q, each step
// one LDL^T of W + diag(s / x) on all rows, the pattern analysed once), which converges to the
// analytic centre of the solutions' impulses whatever their degeneracy; each time its natural-map
// error falls below 1e-3, 1e-5, ... of e_0, the active-set iteration is tried from its point
// (crossover), which then ends exact.
//
// An LCP with no solution is reported as not converged, with the best iterate: a compressive
// self-stress y >= 0 (J^T y = 0) with y^T b < 0, e.g. a layer of discs that spans the cell wall to
// wall with overlaps that overlap correction asks to open faster than its gaps allow. The
// interior point then stops after three steps shorter than 1e-3 of the way to the boundary.
//
// Stopping threshold: contact error <= max(tolerance * e_0, 16 eps_mach * s) (error_tolerance in
// place of tolerance * e_0 when it is > 0: the contact-error stop rule in m/s), e_0 = max_k
// max(-(J_k v_free + b_k), 0) the largest violation of the free velocity (the velocity the solve has
// to remove), s = max(|b_k|, |v_free|) the rounding floor of u + b. contacts.tolerance is thus read
// as a relative contact error, not as the Gauss-Seidel relative impulse change; stats.residual
// reports the relative impulse change sum|dp| / sum p of the last accepted step, as the other solvers
// do. sweeps counts active-set and interior-point iterations (one linear solve each, two for an
// interior-point step), capped by contacts.max_sweeps.
//
// Determinism: every loop is a per-row or per-grain write or a serial sum in row order, and the
// factorisations use no threads: the same bits for any worker count.
#include <cstdint>
#include <memory>
#include <span>

#include "core/contact_rows.hpp"
#include "core/solve_status.hpp"
#include "core/vec2.hpp"

namespace gg {

// What the last solve did beyond ContactSolveStats (for tests and benchmarks).
struct NewtonDiagnostics {
  int newton_iterations = 0;  // active-set iterations
  int ipm_iterations = 0;     // interior-point iterations (0: the active-set iteration converged alone)
  int factorisations = 0;     // numeric LDL^T factorisations
  int analyses = 0;           // symbolic analyses (a repeated active set reuses the factor)
  int backtracks = 0;         // halvings along the projection arc
  std::size_t active_rows = 0;  // |A| of the last factorisation
  double error = 0.0;         // contact error at the end (m/s)
  double threshold = 0.0;     // the stopping threshold used (m/s)
};

class NewtonSolver {
 public:
  using Layout = DetectionOrder;
  NewtonSolver();
  ~NewtonSolver();
  // The solver holds only scratch (the factor and work vectors, rebuilt by every solve): a copy
  // starts with fresh scratch.
  NewtonSolver(const NewtonSolver &);
  NewtonSolver &operator=(const NewtonSolver &);
  NewtonSolver(NewtonSolver &&) noexcept;
  NewtonSolver &operator=(NewtonSolver &&) noexcept;

  // sweeps = active-set + interior-point iterations, row_updates = 0, error = the final contact error.
  ContactSolveStats solve(std::span<ContactRow> rows, const Layout &layout, std::span<Vec2> v,
                          std::span<const double> inv_mass, const ContactSolveParams &prm);
  const NewtonDiagnostics &diagnostics() const { return diag_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  NewtonDiagnostics diag_;
};

}  // namespace gg
