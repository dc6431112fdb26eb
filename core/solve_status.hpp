#pragma once
// What a solver is asked for and what it reports, shared by the solvers and the engine.
#include <cstdint>
#include <string>

namespace gg {

struct ContactSolveParams {
  double tolerance = 1e-4;   // stop when sum|dP| / sum|P| < tolerance (-)
  int max_sweeps = 2000;     // cap (-)
  double relaxation = 1.0;   // over-relaxation factor (-)
  // Coloured and banded GS: between full sweeps, sweep only the rows whose impulse was not zero after
  // the last full sweep; stop only on a full sweep below the tolerance (the same rule as without it).
  bool active_set = false;
  // > 0 (Gauss-Seidel solvers): stop when the contact error max_k |r_k| (ContactError) is below this
  // (m/s) instead of on the relative change; the error is evaluated on a schedule of sweep counts.
  double error_tolerance = 0.0;
};

struct ContactSolveStats {
  int sweeps = 0;            // sweeps done (-)
  double residual = 0.0;     // last relative impulse change (-)
  bool converged = true;     // false: the cap was hit
  uint64_t row_updates = 0;  // rows visited over all sweeps (-), GS solvers (0 for jacobi, apgd): the cost when sweeps differ in length
  double error = -1.0;       // contact error max_k |r_k| when last evaluated (m/s); -1: not evaluated
};

// How far the rows' impulses and velocities are from solving the contact law, in velocity units
// (docs/MODEL.md §6.4): per row the natural-map residual r_k = min(u_k + b_k, W_kk p_k), u_k the
// row's normal velocity, b_k its bias, W_kk = 1/m_i + 1/m_j; r_k = 0 exactly when
// 0 <= p_k _|_ u_k + b_k >= 0. It means the same in a falling column and in a loaded heap, where
// the relative impulse change does not.
struct ContactError {
  double max_abs = 0.0;  // max_k |r_k| (m/s)
  double rms = 0.0;      // sqrt(mean_k r_k^2) (m/s); 0 without rows
  // ||r||_2 / ||q||_2 (-), q_k = u_k(v_free) + b_k the LCP's q in velocity units, v_free = v - M^-1 J^T p:
  // the relative measure Siconos and fclib report, comparable with their solvers but not across
  // regimes (||q|| grows with the rows and the free fall). -1: not evaluated; 0 when q = r = 0;
  // +inf when q = 0 and r != 0.
  double rel_l2 = -1.0;
};

struct PressureSolveStatus {
  bool ok = true;           // false: the solve failed or did not converge
  int iterations = 0;       // solver iterations (1 for a direct solve) (-)
  double residual = 0.0;    // relative residual |b - A p| / |b| (-)
  std::string message;      // what went wrong, when !ok
};

}  // namespace gg
