#pragma once
// Projected Gauss-Seidel for frictionless contacts with Newton restitution [docs/MODEL.md §6].
// The Gauss-Seidel solvers behind the common interface (the std::variant ContactSolver of
// contact_solver.hpp, chosen at scene load, no virtual call per row; Jacobi and APGD are in
// jacobi_apgd.hpp). Each names the row layout its solve takes (Layout, core/contact_rows.hpp):
//  - SequentialGS: the reference, rows in detection order, one thread;
//  - ColouredGS: rows in colour order; each colour is a parallel loop (its rows share no grain),
//    the overflow colour runs serially. Work is cut into chunks whose bounds depend only on the
//    row count, residual sums are merged in chunk order: the result is bit-identical for any
//    number of workers.
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <cmath>
#include <span>
#include <utility>
#include <vector>

#include "core/contact_rows.hpp"
#include "core/solve_status.hpp"
#include "solvers/contact/colour_sweep.hpp"

namespace gg {

// The stopping rule of every contact solver: sum|dP| / sum P (1 when P = 0 and dP != 0).
inline double relativeChange(double dsum, double psum) {
  return psum > 0.0 ? dsum / psum : (dsum > 0.0 ? 1.0 : 0.0);
}

// Relative normal velocity of a row, u = (v_j - v_i).n, or -(v_i.n) for a wall.
inline double normalVelocity(const ContactRow &r, const Vec2 *v) {
  const double nx = r.nx, ny = r.ny;
  const Vec2 vi = v[r.i];
  if (r.j >= 0) {
    const Vec2 vj = v[r.j];
    return (vj.x - vi.x) * nx + (vj.y - vi.y) * ny;
  }
  return -(vi.x * nx + vi.y * ny);
}

// max(x, 0) as one maxsd: x > 0 ? x : +0 (NaN and -0 give +0). GCC 12 compiles the same ternary to a
// conditional jump, whose outcome flips from sweep to sweep under over-relaxation; those
// mispredictions were two thirds of a sweep (bench/README.md).
inline double projectNonNegative(double x) {
#if defined(__SSE2__)
  return _mm_cvtsd_f64(_mm_max_sd(_mm_set_sd(x), _mm_setzero_pd()));
#else
  return x > 0.0 ? x : 0.0;  // same result; other targets may or may not branch
#endif
}

// The per-row update, shared by the Gauss-Seidel solvers and the floor benchmark. Returns |dP|.
inline double solveRow(ContactRow &r, Vec2 *v, const double *inv_m, double omega) {
  const double nx = r.nx, ny = r.ny;
  const Vec2 vi = v[r.i];
  const double u = normalVelocity(r, v);
  const double pn = projectNonNegative(r.p - omega * (u + r.bias) * r.w_inv);
  const double dp = pn - r.p;
  r.p = pn;
  const double ai = dp * inv_m[r.i];
  v[r.i].x = vi.x - ai * nx;
  v[r.i].y = vi.y - ai * ny;
  if (r.j >= 0) {
    const double aj = dp * inv_m[r.j];
    v[r.j].x += aj * nx;
    v[r.j].y += aj * ny;
  }
  return std::fabs(dp);
}

// solveRow over rows [b, e) in order, adding |dP| to dsum and P to psum row by row: the loop of the
// sequential sweep and of the coloured sweep's one-row kernel. Always inlined, so that inside the
// AVX2 kernel it is compiled as AVX code rather than called as SSE code.
[[gnu::always_inline]] inline void solveRows(ContactRow *rows, uint32_t b, uint32_t e, Vec2 *v, const double *inv_m,
                                             double omega, double &dsum, double &psum) {
  for (uint32_t k = b; k < e; ++k) {
    dsum += solveRow(rows[k], v, inv_m, omega);
    psum += rows[k].p;
  }
}

// Applies the rows' current impulses to the velocities (warm start).
inline void applyImpulse(const ContactRow &r, Vec2 *v, const double *inv_m) {
  const double ai = r.p * inv_m[r.i];
  v[r.i].x -= ai * r.nx;
  v[r.i].y -= ai * r.ny;
  if (r.j >= 0) {
    const double aj = r.p * inv_m[r.j];
    v[r.j].x += aj * r.nx;
    v[r.j].y += aj * r.ny;
  }
}

class SequentialGS {
 public:
  using Layout = DetectionOrder;
  ContactSolveStats solve(std::span<ContactRow> rows, const Layout &layout, std::span<Vec2> v,
                          std::span<const double> inv_mass, const ContactSolveParams &prm);
};

class ColouredGS {
 public:
  using Layout = ColourLayout;
  explicit ColouredGS(SweepKernel kernel = bestSweepKernel()) : kernel_(kernel) {}
  ContactSolveStats solve(std::span<ContactRow> rows, const Layout &colours, std::span<Vec2> v,
                          std::span<const double> inv_mass, const ContactSolveParams &prm);
  // One sweep (no warm start, no stopping test); returns {sum|dP|, sum P}. For benchmarks.
  std::pair<double, double> sweep(std::span<ContactRow> rows, const Layout &colours, std::span<Vec2> v,
                                  std::span<const double> inv_mass, double omega);
  SweepKernel kernel() const { return kernel_; }

 private:
  // A sweep over each colour's chunks, chunk k's rows up to chunk_ends[k] (null: whole chunks).
  std::pair<double, double> sweepRanges(ContactRow *rows, const Layout &colours, const uint32_t *ends, Vec2 *v,
                                        const double *inv_m, double omega);
  SweepKernel kernel_;
  std::vector<double> partial_;  // per-chunk partial sums (scratch kept across sweeps)
  std::vector<uint32_t> active_end_;  // active_set: end of each chunk's rows with P != 0
  std::vector<ContactRow> idle_;      // active_set: scratch of the rows set aside
  std::vector<uint32_t> chunk_begin_; // active_set: the chunks of the colours as ranges, then the overflow
};

// Banded coloured Gauss-Seidel: the rows come in horizontal bands, each coloured on its own
// (colourBands). A sweep runs the even bands in parallel, then the odd ones; a worker sweeps its
// bands colour by colour with the coloured sweep's kernel. A band's grains (~1/16 of them) stay
// in the worker's cache through all its colours, where the coloured sweep streams every grain
// through the cache once per colour, and a sweep has two barriers instead of one per colour. Bands
// are fixed by the rows, sums are merged in band order: bit-identical for any number of workers.
class BandedGS {
 public:
  using Layout = BandColourLayout;
  explicit BandedGS(SweepKernel kernel = bestSweepKernel()) : kernel_(kernel) {}
  ContactSolveStats solve(std::span<ContactRow> rows, const Layout &bands, std::span<Vec2> v,
                          std::span<const double> inv_mass, const ContactSolveParams &prm);
  std::pair<double, double> sweep(std::span<ContactRow> rows, const Layout &bands, std::span<Vec2> v,
                                  std::span<const double> inv_mass, double omega);
  SweepKernel kernel() const { return kernel_; }

 private:
  std::pair<double, double> sweepRanges(ContactRow *rows, const Layout &bands, const uint32_t *ends, Vec2 *v,
                                        const double *inv_m, double omega);
  SweepKernel kernel_;
  std::vector<double> partial_;
  std::vector<uint32_t> active_end_;  // active_set: end of each (band, colour) range's rows with P != 0
  std::vector<ContactRow> idle_;      // active_set: scratch of the rows set aside
};

// Strip-decomposed Gauss-Seidel: the rows come in horizontal bands (partitionBands) and bands
// b, b + 2, ... share no grain. A sweep runs the even bands in parallel, then the odd ones; each
// band is swept sequentially from the top down, along the load path of a pile under gravity, so
// a weight propagates through a whole band in one sweep (a colour-ordered sweep moves it by about
// one contact per colour). Bands are fixed by the rows, not by the worker count: deterministic.
class StripGS {
 public:
  using Layout = BandLayout;
  ContactSolveStats solve(std::span<ContactRow> rows, const Layout &bands, std::span<Vec2> v,
                          std::span<const double> inv_mass, const ContactSolveParams &prm);
  std::pair<double, double> sweep(std::span<ContactRow> rows, const Layout &bands, std::span<Vec2> v,
                                  std::span<const double> inv_mass, double omega);

 private:
  std::vector<double> partial_;
};

}  // namespace gg
