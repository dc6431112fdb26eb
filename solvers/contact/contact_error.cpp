#include "solvers/contact/contact_error.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "solvers/contact/gauss_seidel.hpp"

namespace gg {

ContactError contactError(std::span<const ContactRow> rows, std::span<const Vec2> v) {
  ContactError e;
  const std::size_t n = rows.size();
  if (n == 0) return e;
  // Chunk bounds depend only on n: the result does not depend on the worker count.
  constexpr std::size_t kChunk = 4096;
  const std::size_t chunks = (n + kChunk - 1) / kChunk;
  std::vector<double> max_abs(chunks, 0.0), sum_sq(chunks, 0.0);
  const ContactRow *rp = rows.data();
  const Vec2 *vp = v.data();
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, chunks), [&](const tbb::blocked_range<std::size_t> &rc) {
    for (std::size_t c = rc.begin(); c < rc.end(); ++c) {
      double m = 0, s = 0;
      for (std::size_t k = c * kChunk, end = std::min(n, k + kChunk); k < end; ++k) {
        const ContactRow &r = rp[k];
        const double gap_rate = normalVelocity(r, vp) + r.bias;    // u_k + b_k (m/s)
        const double push = r.p / static_cast<double>(r.w_inv);    // W_kk p_k (m/s)
        const double res = std::min(gap_rate, push);
        m = std::max(m, std::fabs(res));
        s += res * res;
      }
      max_abs[c] = m;
      sum_sq[c] = s;
    }
  });
  double sq = 0;
  for (std::size_t c = 0; c < chunks; ++c) {
    e.max_abs = std::max(e.max_abs, max_abs[c]);
    sq += sum_sq[c];
  }
  e.rms = std::sqrt(sq / static_cast<double>(n));
  return e;
}

}  // namespace gg
