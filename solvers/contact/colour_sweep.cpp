#include "solvers/contact/colour_sweep.hpp"

#include "solvers/contact/gauss_seidel.hpp"

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define GG_HAVE_AVX2_KERNEL 1
#include <immintrin.h>
#endif

namespace gg {

namespace {

#if GG_HAVE_AVX2_KERNEL
// Four rows per iteration, lanes in row order. Each operation is the one solveRow does, on the
// same operands in the same order; GCC and clang do not contract a*b+c into an FMA here because
// the target has none. The grains' velocities are loaded and stored as (x, y) pairs. Rows left
// over, or four with a wall among them, go through solveRows inlined here (no call: see the end).
__attribute__((target("avx2"))) void sweepAvx2(ContactRow *rows, uint32_t b, uint32_t e, Vec2 *v,
                                               const double *inv_m, double omega, double sums[2]) {
  double dsum = sums[0], psum = sums[1];
  const __m256d vomega = _mm256_set1_pd(omega);
  const __m256d zero = _mm256_setzero_pd();
  const __m256d sign = _mm256_set1_pd(-0.0);
  // De-interleaves (nx, ny) pairs of four rows into nx lanes (low half) and ny lanes (high half).
  const __m256i split = _mm256_setr_epi32(0, 2, 4, 6, 1, 3, 5, 7);
  uint32_t k = b;
  for (; k + 4 <= e; k += 4) {
    ContactRow *r = rows + k;
    const int32_t i0 = r[0].i, i1 = r[1].i, i2 = r[2].i, i3 = r[3].i;
    const int32_t j0 = r[0].j, j1 = r[1].j, j2 = r[2].j, j3 = r[3].j;
    if ((j0 | j1 | j2 | j3) < 0) {  // a wall row among the four: rare, done one by one
      solveRows(rows, k, k + 4, v, inv_m, omega, dsum, psum);
      continue;
    }
    // Rows are 32 bytes: [i j | nx ny | w_inv bias | p]. Transpose the four 8-byte fields.
    const __m256i q0 = _mm256_loadu_si256(reinterpret_cast<const __m256i *>(r + 0));
    const __m256i q1 = _mm256_loadu_si256(reinterpret_cast<const __m256i *>(r + 1));
    const __m256i q2 = _mm256_loadu_si256(reinterpret_cast<const __m256i *>(r + 2));
    const __m256i q3 = _mm256_loadu_si256(reinterpret_cast<const __m256i *>(r + 3));
    const __m256i np01 = _mm256_unpackhi_epi64(q0, q1);  // [n0 n1 | p0 p1]
    const __m256i np23 = _mm256_unpackhi_epi64(q2, q3);  // [n2 n3 | p2 p3]
    const __m256i iw01 = _mm256_unpacklo_epi64(q0, q1);  // [ij0 ij1 | wb0 wb1]
    const __m256i iw23 = _mm256_unpacklo_epi64(q2, q3);
    const __m256i nn = _mm256_permute2x128_si256(np01, np23, 0x20);  // [n0 n1 n2 n3]
    const __m256d p = _mm256_castsi256_pd(_mm256_permute2x128_si256(np01, np23, 0x31));
    const __m256i wb = _mm256_permute2x128_si256(iw01, iw23, 0x31);  // [wb0 wb1 wb2 wb3]
    const __m256 nsplit = _mm256_castsi256_ps(_mm256_permutevar8x32_epi32(nn, split));
    const __m256 wsplit = _mm256_castsi256_ps(_mm256_permutevar8x32_epi32(wb, split));
    const __m256d nx = _mm256_cvtps_pd(_mm256_castps256_ps128(nsplit));
    const __m256d ny = _mm256_cvtps_pd(_mm256_extractf128_ps(nsplit, 1));
    const __m256d w_inv = _mm256_cvtps_pd(_mm256_castps256_ps128(wsplit));
    const __m256d bias = _mm256_cvtps_pd(_mm256_extractf128_ps(wsplit, 1));

    // Velocities: [x0 y0 | x2 y2] and [x1 y1 | x3 y3] unpack to x = [x0 x1 x2 x3], y likewise.
    const __m256d vi02 = _mm256_set_m128d(_mm_loadu_pd(&v[i2].x), _mm_loadu_pd(&v[i0].x));
    const __m256d vi13 = _mm256_set_m128d(_mm_loadu_pd(&v[i3].x), _mm_loadu_pd(&v[i1].x));
    const __m256d vj02 = _mm256_set_m128d(_mm_loadu_pd(&v[j2].x), _mm_loadu_pd(&v[j0].x));
    const __m256d vj13 = _mm256_set_m128d(_mm_loadu_pd(&v[j3].x), _mm_loadu_pd(&v[j1].x));
    const __m256d vix = _mm256_unpacklo_pd(vi02, vi13), viy = _mm256_unpackhi_pd(vi02, vi13);
    const __m256d vjx = _mm256_unpacklo_pd(vj02, vj13), vjy = _mm256_unpackhi_pd(vj02, vj13);
    const __m256d mi = _mm256_setr_pd(inv_m[i0], inv_m[i1], inv_m[i2], inv_m[i3]);
    const __m256d mj = _mm256_setr_pd(inv_m[j0], inv_m[j1], inv_m[j2], inv_m[j3]);

    // solveRow: u = (vj - vi).n; pn = max(p - omega (u + bias) w_inv, 0); dp = pn - p.
    const __m256d u = _mm256_add_pd(_mm256_mul_pd(_mm256_sub_pd(vjx, vix), nx),
                                    _mm256_mul_pd(_mm256_sub_pd(vjy, viy), ny));
    const __m256d step = _mm256_mul_pd(_mm256_mul_pd(vomega, _mm256_add_pd(u, bias)), w_inv);
    const __m256d pn = _mm256_max_pd(_mm256_sub_pd(p, step), zero);
    const __m256d dp = _mm256_sub_pd(pn, p);
    const __m256d ai = _mm256_mul_pd(dp, mi), aj = _mm256_mul_pd(dp, mj);
    const __m256d nvix = _mm256_sub_pd(vix, _mm256_mul_pd(ai, nx));
    const __m256d nviy = _mm256_sub_pd(viy, _mm256_mul_pd(ai, ny));
    const __m256d nvjx = _mm256_add_pd(vjx, _mm256_mul_pd(aj, nx));
    const __m256d nvjy = _mm256_add_pd(vjy, _mm256_mul_pd(aj, ny));

    const __m256d vi02n = _mm256_unpacklo_pd(nvix, nviy), vi13n = _mm256_unpackhi_pd(nvix, nviy);
    const __m256d vj02n = _mm256_unpacklo_pd(nvjx, nvjy), vj13n = _mm256_unpackhi_pd(nvjx, nvjy);
    _mm_storeu_pd(&v[i0].x, _mm256_castpd256_pd128(vi02n));
    _mm_storeu_pd(&v[i1].x, _mm256_castpd256_pd128(vi13n));
    _mm_storeu_pd(&v[i2].x, _mm256_extractf128_pd(vi02n, 1));
    _mm_storeu_pd(&v[i3].x, _mm256_extractf128_pd(vi13n, 1));
    _mm_storeu_pd(&v[j0].x, _mm256_castpd256_pd128(vj02n));
    _mm_storeu_pd(&v[j1].x, _mm256_castpd256_pd128(vj13n));
    _mm_storeu_pd(&v[j2].x, _mm256_extractf128_pd(vj02n, 1));
    _mm_storeu_pd(&v[j3].x, _mm256_extractf128_pd(vj13n, 1));

    alignas(32) double pl[4], dl[4];
    _mm256_store_pd(pl, pn);
    _mm256_store_pd(dl, _mm256_andnot_pd(sign, dp));
    r[0].p = pl[0];
    r[1].p = pl[1];
    r[2].p = pl[2];
    r[3].p = pl[3];
    // Row by row, as the scalar loop adds them: the same sums to the last bit.
    dsum += dl[0]; psum += pl[0];
    dsum += dl[1]; psum += pl[1];
    dsum += dl[2]; psum += pl[2];
    dsum += dl[3]; psum += pl[3];
  }
  solveRows(rows, k, e, v, inv_m, omega, dsum, psum);
  sums[0] = dsum;
  sums[1] = psum;
  // GCC 12 emits no vzeroupper for a target("avx2") function in a plain x86-64 build: without this
  // the dirty upper halves made every SSE instruction after the sweep (the rest of the step) about
  // twice as slow on this machine's AMD EPYC (sequential sweep 3.5 -> 6.5 ms).
  _mm256_zeroupper();
}
#endif

}  // namespace

SweepKernel bestSweepKernel() {
#if GG_HAVE_AVX2_KERNEL
  if (__builtin_cpu_supports("avx2")) return SweepKernel::Avx2;
#endif
  return SweepKernel::Scalar;
}

const char *sweepKernelName(SweepKernel k) { return k == SweepKernel::Avx2 ? "avx2" : "scalar"; }

void sweepColourRange(SweepKernel kernel, ContactRow *rows, uint32_t b, uint32_t e, Vec2 *v,
                      const double *inv_m, double omega, double sums[2]) {
#if GG_HAVE_AVX2_KERNEL
  if (kernel == SweepKernel::Avx2) return sweepAvx2(rows, b, e, v, inv_m, omega, sums);
#endif
  double dsum = sums[0], psum = sums[1];  // in registers: through `sums`, which might alias the rows, every row would store
  solveRows(rows, b, e, v, inv_m, omega, dsum, psum);
  sums[0] = dsum;
  sums[1] = psum;
}

}  // namespace gg
