#include "solvers/contact/contact_error.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "solvers/contact/gauss_seidel.hpp"

namespace gg {

namespace {
// max |r_k| and rms of r_k at v and, with v_free, ||r||_2 / ||q||_2 with q_k = u_k(v_free) + b_k.
ContactError evaluate(std::span<const ContactRow> rows, const Vec2 *vp, const Vec2 *free) {
  ContactError e;
  const std::size_t n = rows.size();
  if (n == 0) {
    if (free) e.rel_l2 = 0.0;
    return e;
  }
  // Chunk bounds depend only on n: the result does not depend on the worker count.
  constexpr std::size_t kChunk = 4096;
  const std::size_t chunks = (n + kChunk - 1) / kChunk;
  std::vector<double> max_abs(chunks, 0.0), sum_sq(chunks, 0.0), sum_q(free ? chunks : 0, 0.0);
  const ContactRow *rp = rows.data();
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, chunks), [&](const tbb::blocked_range<std::size_t> &rc) {
    for (std::size_t c = rc.begin(); c < rc.end(); ++c) {
      double m = 0, s = 0, sq = 0;
      for (std::size_t k = c * kChunk, end = std::min(n, k + kChunk); k < end; ++k) {
        const ContactRow &r = rp[k];
        const double gap_rate = normalVelocity(r, vp) + r.bias;    // u_k + b_k (m/s)
        const double push = r.p / static_cast<double>(r.w_inv);    // W_kk p_k (m/s)
        const double res = std::min(gap_rate, push);
        m = std::max(m, std::fabs(res));
        s += res * res;
        if (free) {
          const double q = normalVelocity(r, free) + r.bias;       // q_k (m/s)
          sq += q * q;
        }
      }
      max_abs[c] = m;
      sum_sq[c] = s;
      if (free) sum_q[c] = sq;
    }
  });
  double rr = 0, qq = 0;
  for (std::size_t c = 0; c < chunks; ++c) {
    e.max_abs = std::max(e.max_abs, max_abs[c]);
    rr += sum_sq[c];
    if (free) qq += sum_q[c];
  }
  e.rms = std::sqrt(rr / static_cast<double>(n));
  if (free) {
    // q = 0 with r != 0 has no finite relative error; report it as such rather than an absolute one.
    if (qq > 0) e.rel_l2 = std::sqrt(rr / qq);
    else e.rel_l2 = rr > 0 ? std::numeric_limits<double>::infinity() : 0.0;
  }
  return e;
}
}  // namespace

ContactError contactError(std::span<const ContactRow> rows, std::span<const Vec2> v) {
  return evaluate(rows, v.data(), nullptr);
}

ContactError contactError(std::span<const ContactRow> rows, std::span<const Vec2> v, std::span<const double> inv_mass) {
  // v_free = v - M^-1 J^T p: each row's impulse applied with the opposite sign (exact: negation
  // commutes with rounding), row by row in row order, so the bits do not depend on the worker count.
  std::vector<Vec2> free(v.begin(), v.end());
  for (ContactRow r : rows) {
    r.p = -r.p;
    applyImpulse(r, free.data(), inv_mass.data());
  }
  return evaluate(rows, v.data(), free.data());
}

}  // namespace gg
