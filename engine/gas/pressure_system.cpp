// Assembly of the pressure system (see pressure_system.hpp for the discretisation).
// Parallel invariant: the loop runs over grid rows; node c writes only b[c] and the entries (c, *) of
// the matrix, whose positions are disjoint across c. Every value is a pure function of the inputs.
#include "engine/gas/pressure_system.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <stdexcept>

namespace gg {

namespace {
// Harmonic mean of two nodal conductivities; 0 when both vanish (no grains, d = 0).
inline double harmonic(double a, double b) {
  const double s = a + b;
  return s > 0.0 ? 2.0 * a * b / s : 0.0;
}
}  // namespace

PressureSystemBuilder::PressureSystemBuilder(const GasGrid &grid, std::array<bool, 4> open)
    : g_(grid), open_(open) {
  const int nx = g_.nx, ny = g_.ny, n = nx * ny;
  std::vector<Eigen::Triplet<double, int>> t;
  t.reserve(static_cast<std::size_t>(5) * n);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const int c = j * nx + i;
      if (j > 0) t.emplace_back(c, c - nx, 0.0);
      if (i > 0) t.emplace_back(c, c - 1, 0.0);
      t.emplace_back(c, c, 0.0);
      if (i < nx - 1) t.emplace_back(c, c + 1, 0.0);
      if (j < ny - 1) t.emplace_back(c, c + nx, 0.0);
    }
  A_.resize(n, n);
  A_.setFromTriplets(t.begin(), t.end());
  A_.makeCompressed();

  // Position of entry (row c, column nb) inside column nb's storage.
  auto find = [&](int row, int col) {
    const int *outer = A_.outerIndexPtr(), *inner = A_.innerIndexPtr();
    const int *b = inner + outer[col], *e = inner + outer[col + 1];
    const int *it = std::lower_bound(b, e, row);
    if (it == e || *it != row) throw std::logic_error("pressure pattern: missing entry");
    return static_cast<int>(it - inner);
  };
  pos_.assign(static_cast<std::size_t>(5) * n, -1);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const int c = j * nx + i;
      int *q = &pos_[static_cast<std::size_t>(5) * c];
      if (j > 0) q[S] = find(c, c - nx);
      if (i > 0) q[W] = find(c, c - 1);
      q[C] = find(c, c);
      if (i < nx - 1) q[E] = find(c, c + 1);
      if (j < ny - 1) q[N] = find(c, c + nx);
    }
}

void PressureSystemBuilder::assemble(const PressureAssemblyInput &in, Eigen::VectorXd &b) {
  const int nx = g_.nx, ny = g_.ny;
  const double l = g_.l, l2 = l * l, inv2l = 0.5 / l;
  const double theta = in.theta, expl = 1.0 - theta, inv_h = 1.0 / in.h;
  const bool implicit_adv = in.system == PressureSystem::NonSymmetric;
  const bool openL = open_[0], openR = open_[1], openB = open_[2], openT = open_[3];
  const double *K = in.K.data(), *phi = in.phi.data(), *ux = in.ux.data(), *uy = in.uy.data(), *p = in.p.data();
  const double p0 = in.p0;
  double *val = A_.valuePtr();
  double *rhs_out = b.data();
  const int *pos = pos_.data();

  tbb::parallel_for(tbb::blocked_range<int>(0, ny), [=](const tbb::blocked_range<int> &rows) {
    for (int j = rows.begin(); j != rows.end(); ++j) {
      for (int i = 0; i < nx; ++i) {
        const int c = j * nx + i;
        const bool has[5] = {j > 0, i > 0, true, i < nx - 1, j < ny - 1};
        const int nb[5] = {c - nx, c - 1, c, c + 1, c + nx};
        const bool open[5] = {openB, openL, false, openR, openT};
        const double pc = p[c], Kc = K[c], phc = phi[c];
        const double m = phc * l2 * inv_h;
        double diag = m, rhs = m * pc, lap = 0.0;
        double off[5] = {0, 0, 0, 0, 0};
        double pg[5];  // neighbour or ghost values of p^n
        for (int s : {S, W, E, N}) {
          if (has[s]) {
            const double Kf = harmonic(Kc, K[nb[s]]);
            off[s] -= theta * Kf;
            diag += theta * Kf;
            lap += Kf * (p[nb[s]] - pc);
            pg[s] = p[nb[s]];
          } else if (open[s]) {
            diag += theta * 2.0 * Kc;
            lap -= 2.0 * Kc * pc;
            pg[s] = -pc;
          } else {
            pg[s] = pc;
          }
        }
        // Advection phi u . grad p.
        if (!implicit_adv) {
          const double gx = (pg[E] - pg[W]) * inv2l, gy = (pg[N] - pg[S]) * inv2l;
          rhs -= l2 * phc * (ux[c] * gx + uy[c] * gy);
        } else {
          // Upwind: a (p_c - p_up) for a > 0, a (p_down - p_c) for a < 0; a ghost gives 0 (closed)
          // or doubles the diagonal term (open, p_ghost = -p_c).
          auto upwind = [&](double a, int lo, int hi) {
            if (a > 0) {
              if (has[lo]) { diag += a; off[lo] -= a; }
              else if (open[lo]) diag += 2.0 * a;
            } else if (a < 0) {
              if (has[hi]) { diag -= a; off[hi] += a; }
              else if (open[hi]) diag -= 2.0 * a;
            }
          };
          upwind(l * phc * ux[c], W, E);
          upwind(l * phc * uy[c], S, N);
        }
        // Source -P_c l^2 div u, flux form with u . n = 0 on the walls.
        const double uE = has[E] ? 0.5 * (ux[c] + ux[c + 1]) : 0.0;
        const double uW = has[W] ? 0.5 * (ux[c - 1] + ux[c]) : 0.0;
        const double uN = has[N] ? 0.5 * (uy[c] + uy[c + nx]) : 0.0;
        const double uS = has[S] ? 0.5 * (uy[c - nx] + uy[c]) : 0.0;
        rhs -= (p0 + pc) * l * ((uE - uW) + (uN - uS));
        if (expl != 0.0) rhs += expl * lap;

        const int *q = pos + static_cast<std::size_t>(5) * c;
        val[q[C]] = diag;
        for (int s : {S, W, E, N})
          if (has[s]) val[q[s]] = off[s];
        rhs_out[c] = rhs;
      }
    }
  });
}

}  // namespace gg
