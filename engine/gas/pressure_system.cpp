// Assembly of the pressure system (see pressure_system.hpp for the discretisation).
// Parallel invariant: the loops run over grid rows; node c writes only its faces fE[c], fN[c], b[c] and
// column c of the matrix (contiguous, disjoint across c). Every value is a pure function of the inputs.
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

  // assemble() writes each column in row order S, W, C, E, N; check that this is the stored layout.
  const int *outer = A_.outerIndexPtr(), *inner = A_.innerIndexPtr();
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const int c = j * nx + i;
      int k = outer[c];
      auto expect = [&](bool has, int row) {
        if (has && inner[k++] != row) throw std::logic_error("pressure pattern: unexpected column layout");
      };
      expect(j > 0, c - nx);
      expect(i > 0, c - 1);
      expect(true, c);
      expect(i < nx - 1, c + 1);
      expect(j < ny - 1, c + nx);
      if (k != outer[c + 1]) throw std::logic_error("pressure pattern: unexpected column length");
    }
  fE_.assign(static_cast<std::size_t>(n), 0.0);
  fN_.assign(static_cast<std::size_t>(n), 0.0);
}

void PressureSystemBuilder::assemble(const PressureAssemblyInput &in, Eigen::VectorXd &b) {
  const int nx = g_.nx, ny = g_.ny;
  const double l = g_.l, inv2l = 0.5 / l;
  // The top row's height (its control volume ends at the wall), its node's distance to the top wall
  // and the ghost factor of an open top wall (core/gas_grid.hpp).
  const double h_top = g_.rowHeight(ny - 1), d_top = g_.topNodeToWall(), ghost_top = g_.openTopGhost();
  const double theta = in.theta, expl = 1.0 - theta, inv_h = 1.0 / in.h;
  const bool nonsym = in.system == PressureSystem::NonSymmetric;
  const bool openL = open_[0], openR = open_[1], openB = open_[2], openT = open_[3];
  const double *K = in.K.data(), *phi = in.phi.data(), *ux = in.ux.data(), *uy = in.uy.data(), *p = in.p.data();
  // BDF2: p^{n-1} for the capacity term; the explicit terms read q = p* (theta = 1: no explicit
  // diffusion). The theta scheme: q = p^n, the same array, so its arithmetic is unchanged.
  const bool bdf2 = !in.p_prev.empty();
  if (bdf2 && (theta != 1.0 || in.p_prev.size() != in.p.size() || in.p_star.size() != in.p.size()))
    throw std::logic_error("pressure assembly: BDF2 needs theta = 1, p^{n-1} and p* of every node");
  const double *pm = in.p_prev.data(), *q = in.p_star.empty() ? p : in.p_star.data();
  const bool cons = !in.phi_prev.empty();
  if (cons && (bdf2 || nonsym || in.phi_prev.size() != in.p.size()))
    throw std::logic_error("pressure assembly: the conservative form needs the theta scheme, the symmetric system "
                           "and phi^{n-1} of every node");
  const double *phm = in.phi_prev.data();
  const double p0 = in.p0;
  double *fE = fE_.data(), *fN = fN_.data();
  double *val = A_.valuePtr();
  const int *outer = A_.outerIndexPtr();
  double *rhs_out = b.data();

  // Face conductivities, each face once: fE[c] between c and c+1, fN[c] between c and c+nx (0 on walls).
  tbb::parallel_for(tbb::blocked_range<int>(0, ny), [=](const tbb::blocked_range<int> &rows) {
    for (int j = rows.begin(); j != rows.end(); ++j) {
      const int c0 = j * nx;
      for (int i = 0; i < nx - 1; ++i) fE[c0 + i] = harmonic(K[c0 + i], K[c0 + i + 1]);
      fE[c0 + nx - 1] = 0.0;
      if (j < ny - 1)
        for (int i = 0; i < nx; ++i) fN[c0 + i] = harmonic(K[c0 + i], K[c0 + nx + i]);
      else
        for (int i = 0; i < nx; ++i) fN[c0 + i] = 0.0;
    }
  });

  // One node per iteration: its equation (diagonal, b) and its column of A, written contiguously in
  // pattern order S, W, C, E, N. Column c holds the coefficients of p_c in the equations of c's
  // neighbours: -theta K_f (symmetric diffusion) plus, for the non-symmetric system, that neighbour's
  // upwind advection towards c.
  tbb::parallel_for(tbb::blocked_range<int>(0, ny), [=](const tbb::blocked_range<int> &rows) {
    for (int j = rows.begin(); j != rows.end(); ++j) {
      const bool hasS = j > 0, hasN = j < ny - 1;
      for (int i = 0; i < nx; ++i) {
        const int c = j * nx + i;
        const bool hasW = i > 0, hasE = i < nx - 1;
        const double pc = p[c], qc = q[c], Kc = K[c], phc = phi[c];
        const double kE = fE[c], kW = hasW ? fE[c - 1] : 0.0, kN = fN[c], kS = hasS ? fN[c - nx] : 0.0;
        // q (p^n, or p* with BDF2) at the neighbours, or the ghost value: q_c (closed wall), -q_c (open).
        const double pE = hasE ? q[c + 1] : (openR ? -qc : qc);
        const double pW = hasW ? q[c - 1] : (openL ? -qc : qc);
        const double pN = hasN ? q[c + nx] : (openT ? ghost_top * qc : qc);
        const double pS = hasS ? q[c - nx] : (openB ? -qc : qc);
        // Open walls: K_c (0 - p_c) over the node's distance to the face, l/2 (l / d_top at the top).
        const double kWall = 2.0 * Kc * ((!hasE && openR) + (!hasW && openL) + (!hasS && openB)) +
                             (!hasN && openT ? Kc * l / d_top : 0.0);
        // The node's control area l hr and that of its north neighbour's row.
        const double hr = j < ny - 1 ? l : h_top, hrN = j + 1 < ny - 1 ? l : h_top, area = l * hr;
        const double m = phc * area * inv_h;
        double diag = (bdf2 ? 1.5 * m : m) + theta * (kE + kW + kN + kS + kWall);
        double rhs = bdf2 ? m * (2.0 * pc - 0.5 * pm[c]) : m * pc;
        if (cons) rhs = area * inv_h * (phm[c] * pc - p0 * (phc - phm[c]));
        if (expl != 0.0)  // the theta scheme only: q = p^n here
          rhs += expl * (kE * (pE - pc) + kW * (pW - pc) + kN * (pN - pc) + kS * (pS - pc) - kWall * pc);
        const double uE = hasE ? 0.5 * (ux[c] + ux[c + 1]) : 0.0;
        const double uW = hasW ? 0.5 * (ux[c - 1] + ux[c]) : 0.0;
        const double uN = hasN ? 0.5 * (uy[c] + uy[c + nx]) : 0.0;
        const double uS = hasS ? 0.5 * (uy[c - nx] + uy[c]) : 0.0;
        if (cons) {
          // Net outflow of phi P u: each face's (phi P)_f u_f L_f, the same for its two nodes.
          const double fc = phc * (p0 + qc);
          const auto face = [&](bool has, int nb) { return has ? 0.5 * (fc + phi[nb] * (p0 + q[nb])) : 0.0; };
          rhs -= hr * (face(hasE, c + 1) * uE - face(hasW, c - 1) * uW) +
                 l * (face(hasN, c + nx) * uN - face(hasS, c - nx) * uS);
        } else {
          // Source -P_c l^2 div u, flux form with u . n = 0 on the walls.
          rhs -= (p0 + qc) * l * ((uE - uW) + (uN - uS));
        }

        double oS = -theta * kS, oW = -theta * kW, oE = -theta * kE, oN = -theta * kN;
        if (cons) {
          // The conservative form's advection is in its flux above.
        } else if (!nonsym) {
          // Explicit advection phi u . grad p^n, central differences.
          rhs -= area * phc * (ux[c] * (pE - pW) + uy[c] * (pN - pS)) * inv2l;
        } else {
          // Implicit upwind: a (p_c - p_up) for a > 0, a (p_down - p_c) for a < 0, a = l phi u; at a
          // wall the ghost gives 0 (closed) or 2 a p_c (open).
          const double ax = hr * phc * ux[c], ay = hr * phc * uy[c];
          if (ax > 0) diag += hasW ? ax : (openL ? 2.0 * ax : 0.0);
          if (ax < 0) diag -= hasE ? ax : (openR ? 2.0 * ax : 0.0);
          if (ay > 0) diag += hasS ? ay : (openB ? 2.0 * ay : 0.0);
          if (ay < 0) diag -= hasN ? ay : (openT ? (1.0 - ghost_top) * ay : 0.0);
          // Neighbours' upwind terms that involve p_c (column c).
          if (hasS) oS += std::min(l * phi[c - nx] * uy[c - nx], 0.0);   // S's downstream neighbour is c
          if (hasW) oW += std::min(hr * phi[c - 1] * ux[c - 1], 0.0);
          if (hasE) oE -= std::max(hr * phi[c + 1] * ux[c + 1], 0.0);     // E's upstream neighbour is c
          if (hasN) oN -= std::max(hrN * phi[c + nx] * uy[c + nx], 0.0);
        }
        double *col = val + outer[c];
        if (hasS) *col++ = oS;
        if (hasW) *col++ = oW;
        *col++ = diag;
        if (hasE) *col++ = oE;
        if (hasN) *col = oN;
        rhs_out[c] = rhs;
      }
    }
  });
}

}  // namespace gg
