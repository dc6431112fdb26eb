#include "solvers/contact/jacobi_apgd.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>

#include <algorithm>
#include <array>
#include <cmath>

namespace gg {

void GrainRows::build(std::span<const ContactRow> rows, std::size_t n_grains) {
  start.assign(n_grains + 1, 0);
  for (const ContactRow &r : rows) {
    ++start[r.i + 1];
    if (r.j >= 0) ++start[r.j + 1];
  }
  for (std::size_t k = 0; k < n_grains; ++k) start[k + 1] += start[k];
  row.resize(start.back());
  cursor.assign(start.begin(), start.end() - 1);
  for (uint32_t q = 0; q < rows.size(); ++q) {  // rows in order: each grain's list is ascending
    row[cursor[rows[q].i]++] = q;
    if (rows[q].j >= 0) row[cursor[rows[q].j]++] = q;
  }
}

namespace {

// (J^T x)_k: the impulse sum on grain k of row values x, gathered in the CSR's fixed order.
template <class Value>
inline Vec2 gatherImpulse(const GrainRows &csr, const ContactRow *rows, uint32_t k, Value &&x) {
  double sx = 0, sy = 0;
  for (uint32_t q = csr.start[k]; q < csr.start[k + 1]; ++q) {
    const uint32_t ri = csr.row[q];
    const ContactRow &r = rows[ri];
    const double a = r.i == static_cast<int32_t>(k) ? -x(ri) : x(ri);  // i is pushed along -n, j along +n
    sx += a * r.nx;
    sy += a * r.ny;
  }
  return {sx, sy};
}

// Chunk bounds depend only on n (>= kMinChunk items, at most kChunks chunks); body(b, e, out) adds
// its S sums into out; chunks are merged in chunk order: independent of the worker count.
constexpr std::size_t kChunks = 64, kMinChunk = 256;

template <std::size_t S, class Body>
std::array<double, S> chunked(std::size_t n, std::vector<double> &partial, Body &&body) {
  const std::size_t chunks = std::clamp<std::size_t>(n / kMinChunk, 1, kChunks);
  partial.assign(chunks * S, 0.0);
  double *part = partial.data();
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, chunks, 1),
                    [&](const tbb::blocked_range<std::size_t> &rc) {
                      for (std::size_t c = rc.begin(); c < rc.end(); ++c)
                        body(n * c / chunks, n * (c + 1) / chunks, part + S * c);
                    },
                    tbb::static_partitioner{});
  std::array<double, S> sum{};
  for (std::size_t c = 0; c < chunks; ++c)
    for (std::size_t s = 0; s < S; ++s) sum[s] += part[S * c + s];
  return sum;
}

}  // namespace

// ---- relaxed projected Jacobi --------------------------------------------------------------------

ContactSolveStats JacobiSolver::solve(std::span<ContactRow> rows, const Layout &, std::span<Vec2> v,
                                      std::span<const double> inv_mass, const ContactSolveParams &prm) {
  ContactSolveStats st;
  st.converged = rows.empty();
  if (rows.empty()) return st;
  const std::size_t n = rows.size(), ng = v.size();
  ContactRow *rp = rows.data();
  Vec2 *vp = v.data();
  const double *im = inv_mass.data();
  csr_.build(rows, ng);
  v_free_.assign(v.begin(), v.end());
  step_.resize(n);
  const GrainRows &csr = csr_;
  const Vec2 *vf = v_free_.data();
  double *step = step_.data();
  const double omega = prm.relaxation;
  chunked<0>(n, partial_, [&](std::size_t b, std::size_t e, double *) {
    for (std::size_t q = b; q < e; ++q) {
      const ContactRow &r = rp[q];
      double w = csr.count(r.i) * im[r.i];
      if (r.j >= 0) w += csr.count(r.j) * im[r.j];
      step[q] = omega / w;
    }
  });
  auto rebuild = [&] {  // v = v_free + M^-1 J^T p
    chunked<0>(ng, partial_, [&](std::size_t b, std::size_t e, double *) {
      for (std::size_t k = b; k < e; ++k) {
        const Vec2 s = gatherImpulse(csr, rp, static_cast<uint32_t>(k), [&](uint32_t q) { return rp[q].p; });
        vp[k] = {vf[k].x + im[k] * s.x, vf[k].y + im[k] * s.y};
      }
    });
  };
  rebuild();  // warm start
  while (st.sweeps < prm.max_sweeps) {
    const auto [dsum, psum] = chunked<2>(n, partial_, [&](std::size_t b, std::size_t e, double *out) {
      double ds = 0, ps = 0;
      for (std::size_t q = b; q < e; ++q) {
        ContactRow &r = rp[q];
        const double pn = projectNonNegative(r.p - step[q] * (normalVelocity(r, vp) + r.bias));
        ds += std::fabs(pn - r.p);
        ps += pn;
        r.p = pn;
      }
      out[0] = ds;
      out[1] = ps;
    });
    rebuild();
    ++st.sweeps;
    st.residual = relativeChange(dsum, psum);
    if (st.residual < prm.tolerance) { st.converged = true; break; }
  }
  return st;
}

// ---- APGD ------------------------------------------------------------------------------------------

ContactSolveStats ApgdSolver::solve(std::span<ContactRow> rows, const Layout &, std::span<Vec2> v,
                                    std::span<const double> inv_mass, const ContactSolveParams &prm) {
  ContactSolveStats st;
  st.converged = rows.empty();
  if (rows.empty()) return st;
  const std::size_t n = rows.size(), ng = v.size();
  const ContactRow *rp = rows.data();
  const double *im = inv_mass.data();
  csr_.build(rows, ng);
  const GrainRows &csr = csr_;
  v_free_.assign(v.begin(), v.end());
  for (auto *a : {&x_, &xn_, &y_, &g_}) a->resize(n);
  for (auto *a : {&vx_, &vxn_, &vy_}) a->resize(ng);
  const Vec2 *vf = v_free_.data();
  for (std::size_t q = 0; q < n; ++q) x_[q] = rp[q].p;  // warm start

  double L0 = 1.0;
  // L_0 = |N d| / |d|, d = p_0 - 1 (ChSolverAPGD: gamma_hat_0 = 1); N d = J (M^-1 J^T d), with
  // M^-1 J^T d in vxn_ and d in xn_ for the moment.
  {
    double *d = xn_.data();
    Vec2 *dv = vxn_.data();
    for (std::size_t q = 0; q < n; ++q) d[q] = x_[q] - 1.0;
    chunked<0>(ng, partial_, [&](std::size_t b, std::size_t e, double *) {
      for (std::size_t k = b; k < e; ++k) {
        const Vec2 s = gatherImpulse(csr, rp, static_cast<uint32_t>(k), [&](uint32_t q) { return d[q]; });
        dv[k] = {im[k] * s.x, im[k] * s.y};
      }
    });
    const auto [nd2, d2] = chunked<2>(n, partial_, [&](std::size_t b, std::size_t e, double *out) {
      for (std::size_t q = b; q < e; ++q) {
        const double nd = normalVelocity(rp[q], dv);
        out[0] += nd * nd;
        out[1] += d[q] * d[q];
      }
    });
    L0 = d2 > 0.0 && nd2 > 0.0 ? std::sqrt(nd2 / d2) : 1.0;
  }
  double L = L0, t = 1.0 / L, theta = 1.0;

  // v(p) for the row values p: v_free + M^-1 J^T p, gathered from scratch. With yv = y it also
  // returns sum_k m_k |M^-1 J^T (p - y)|_k^2 = (p - y)^T N (p - y): the exact quadratic term of the
  // backtracking test, from the impulse difference directly (no cancellation of f(p) - f(y)).
  auto velocities = [&](const double *p, const double *yv, Vec2 *out) {
    return chunked<1>(ng, partial_, [&](std::size_t b, std::size_t e, double *sum) {
      double s2 = 0;
      for (std::size_t k = b; k < e; ++k) {
        double sx = 0, sy = 0, dx = 0, dy = 0;  // (J^T p)_k and (J^T (p - y))_k in one pass over the rows
        for (uint32_t q = csr.start[k]; q < csr.start[k + 1]; ++q) {
          const uint32_t ri = csr.row[q];
          const ContactRow &r = rp[ri];
          const bool is_i = r.i == static_cast<int32_t>(k);
          const double a = is_i ? -p[ri] : p[ri];
          sx += a * r.nx;
          sy += a * r.ny;
          if (yv) {
            const double c = is_i ? yv[ri] - p[ri] : p[ri] - yv[ri];
            dx += c * r.nx;
            dy += c * r.ny;
          }
        }
        out[k] = {vf[k].x + im[k] * sx, vf[k].y + im[k] * sy};
        s2 += im[k] * (dx * dx + dy * dy);  // m |M^-1 J^T (p - y)|^2
      }
      sum[0] = s2;
    })[0];
  };
  velocities(x_.data(), nullptr, vx_.data());
  std::copy(x_.begin(), x_.end(), y_.begin());
  std::copy(vx_.begin(), vx_.end(), vy_.begin());

  constexpr int kMaxBacktracks = 60;  // L grows by 2^60 at most; never reached in practice
  while (st.sweeps < prm.max_sweeps) {
    double *x = x_.data(), *xn = xn_.data(), *y = y_.data(), *g = g_.data();
    const Vec2 *vy = vy_.data();
    std::array<double, 4> sums{};  // sum (xn - y)^2, sum |xn - x|, sum xn, g.(xn - x)
    for (int bt = 0;; ++bt) {
      const bool gradient = bt == 0;  // the gradient at y: first pass only, kept in g
      sums = chunked<4>(n, partial_, [&](std::size_t b, std::size_t e, double *out) {
        double dd = 0, ds = 0, ps = 0, gd = 0;
        for (std::size_t q = b; q < e; ++q) {
          if (gradient) g[q] = normalVelocity(rp[q], vy) + rp[q].bias;
          const double pn = projectNonNegative(y[q] - t * g[q]);
          xn[q] = pn;
          dd += (pn - y[q]) * (pn - y[q]);
          ds += std::fabs(pn - x[q]);
          ps += pn;
          gd += g[q] * (pn - x[q]);
        }
        out[0] = dd;
        out[1] = ds;
        out[2] = ps;
        out[3] = gd;
      });
      const double qn = velocities(xn, y, vxn_.data());
      // f(xn) <= f(y) + g.(xn - y) + L/2 |xn - y|^2, which for this quadratic f is exactly
      // (xn - y)^T N (xn - y) <= L |xn - y|^2.
      if (qn <= L * sums[0] || bt == kMaxBacktracks) break;
      L *= 2.0;
      t = 1.0 / L;
    }
    ++st.sweeps;
    st.residual = relativeChange(sums[1], sums[2]);
    std::swap(x_, xn_);  // p_k <- p_{k+1}; xn_ now holds p_{k-1}
    std::swap(vx_, vxn_);
    if (st.residual < prm.tolerance) { st.converged = true; break; }
    double theta_n = 0.5 * (-theta * theta + theta * std::sqrt(theta * theta + 4.0));
    double beta = theta * (1.0 - theta) / (theta * theta + theta_n);
    if (sums[3] > 0.0) {  // gradient restart: the step went uphill of the momentum direction
      beta = 0.0;
      theta_n = 1.0;
    }
    theta = theta_n;
    {  // y = p_k + beta (p_k - p_{k-1}), and its velocities by linearity of v in p
      const double *xk = x_.data(), *xo = xn_.data();
      const Vec2 *vk = vx_.data(), *vo = vxn_.data();
      Vec2 *vyw = vy_.data();
      chunked<0>(n, partial_, [&](std::size_t b, std::size_t e, double *) {
        for (std::size_t q = b; q < e; ++q) y[q] = xk[q] + beta * (xk[q] - xo[q]);
      });
      chunked<0>(ng, partial_, [&](std::size_t b, std::size_t e, double *) {
        for (std::size_t k = b; k < e; ++k)
          vyw[k] = {vk[k].x + beta * (vk[k].x - vo[k].x), vk[k].y + beta * (vk[k].y - vo[k].y)};
      });
    }
    L *= 0.9;
    t = 1.0 / L;
  }
  // The final iterate: impulses into the rows, v = v(p) (gathered from scratch in velocities()).
  for (std::size_t q = 0; q < n; ++q) rows[q].p = x_[q];
  std::copy(vx_.begin(), vx_.end(), v.begin());
  return st;
}

}  // namespace gg
