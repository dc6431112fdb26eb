#include "solvers/contact/colour_sweep.hpp"

#include "solvers/contact/gauss_seidel.hpp"

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define GG_HAVE_AVX2_KERNEL 1
#include <immintrin.h>
#endif

namespace gg {

namespace {

// The residual sums of a range go into four lanes, row k of [b, e) into lane (k - b) % 4, folded
// as (l0 + l1) + (l2 + l3) at the end: the AVX2 kernel then adds four rows' |dP| and P with one
// vector add each, where one running sum was a chain of eight dependent adds per four rows. The
// one-row kernel sums the same way, so both give the same sums to the last bit.
struct LaneSums {
  alignas(32) double d[4] = {0, 0, 0, 0};
  alignas(32) double p[4] = {0, 0, 0, 0};
};

// solveRow over rows [b, e), b - (the range's begin) a multiple of 4.
[[gnu::always_inline]] inline void solveRowsInLanes(ContactRow *rows, uint32_t b, uint32_t e, Vec2 *v,
                                                    const double *inv_m, double omega, LaneSums &s) {
  for (uint32_t k = b; k < e; ++k) {
    const uint32_t l = (k - b) & 3;
    s.d[l] += solveRow(rows[k], v, inv_m, omega);
    s.p[l] += rows[k].p;
  }
}

void foldLanes(const LaneSums &s, double sums[2]) {
  sums[0] += (s.d[0] + s.d[1]) + (s.d[2] + s.d[3]);
  sums[1] += (s.p[0] + s.p[1]) + (s.p[2] + s.p[3]);
}

#if GG_HAVE_AVX2_KERNEL
// Four rows r[0..3] of a colour at once, lanes in row order. Each operation is the one solveRow
// does, on the same operands in the same order; GCC and clang do not contract a*b+c into an FMA
// here because the target has none. The grains' velocities are loaded and stored as (x, y) pairs.
// kWalls: some of the four rows are wall rows (j < 0); those lanes read v_j = 0 and 1/m_j = 0 (from
// grain i's slots, masked) and store no v_j, which is solveRow's wall branch to the last bit:
// (0 - v_i).n = -(v_i.n) exactly. Adds the four |dP| and P to the lanes of dacc and pacc.
template <bool kWalls>
__attribute__((target("avx2"), always_inline)) inline void solveFourRows(ContactRow *r, Vec2 *v, const double *inv_m,
                                                                          __m256d vomega, __m256d &dacc, __m256d &pacc) {
  const __m256d zero = _mm256_setzero_pd();
  const __m256d sign = _mm256_set1_pd(-0.0);
  // De-interleaves (nx, ny) pairs of four rows into nx lanes (low half) and ny lanes (high half).
  const __m256i split = _mm256_setr_epi32(0, 2, 4, 6, 1, 3, 5, 7);
  const int32_t i0 = r[0].i, i1 = r[1].i, i2 = r[2].i, i3 = r[3].i;
  int32_t j0 = r[0].j, j1 = r[1].j, j2 = r[2].j, j3 = r[3].j;
  const bool w0 = kWalls && j0 < 0, w1 = kWalls && j1 < 0, w2 = kWalls && j2 < 0, w3 = kWalls && j3 < 0;
  if constexpr (kWalls) {
    if (w0) j0 = i0;
    if (w1) j1 = i1;
    if (w2) j2 = i2;
    if (w3) j3 = i3;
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
  __m256d vjx = _mm256_unpacklo_pd(vj02, vj13), vjy = _mm256_unpackhi_pd(vj02, vj13);
  const __m256d mi = _mm256_setr_pd(inv_m[i0], inv_m[i1], inv_m[i2], inv_m[i3]);
  __m256d mj = _mm256_setr_pd(inv_m[j0], inv_m[j1], inv_m[j2], inv_m[j3]);
  if constexpr (kWalls) {  // grain lanes all ones, wall lanes zero
    const __m256d grain = _mm256_castsi256_pd(_mm256_setr_epi64x(w0 ? 0 : -1, w1 ? 0 : -1, w2 ? 0 : -1, w3 ? 0 : -1));
    vjx = _mm256_and_pd(vjx, grain);
    vjy = _mm256_and_pd(vjy, grain);
    mj = _mm256_and_pd(mj, grain);
  }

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
  if (!w0) _mm_storeu_pd(&v[j0].x, _mm256_castpd256_pd128(vj02n));
  if (!w1) _mm_storeu_pd(&v[j1].x, _mm256_castpd256_pd128(vj13n));
  if (!w2) _mm_storeu_pd(&v[j2].x, _mm256_extractf128_pd(vj02n, 1));
  if (!w3) _mm_storeu_pd(&v[j3].x, _mm256_extractf128_pd(vj13n, 1));

  const __m128d p01 = _mm256_castpd256_pd128(pn), p23 = _mm256_extractf128_pd(pn, 1);
  _mm_storel_pd(&r[0].p, p01);
  _mm_storeh_pd(&r[1].p, p01);
  _mm_storel_pd(&r[2].p, p23);
  _mm_storeh_pd(&r[3].p, p23);
  dacc = _mm256_add_pd(dacc, _mm256_andnot_pd(sign, dp));
  pacc = _mm256_add_pd(pacc, pn);
}

// Rows [b, e) four at a time; the last e - b mod 4 rows through solveRow, inlined here (no call:
// see the end).
__attribute__((target("avx2"))) void sweepAvx2(ContactRow *rows, uint32_t b, uint32_t e, Vec2 *v,
                                               const double *inv_m, double omega, double sums[2]) {
  __m256d dacc = _mm256_setzero_pd(), pacc = _mm256_setzero_pd();
  const __m256d vomega = _mm256_set1_pd(omega);
  uint32_t k = b;
  for (; k + 4 <= e; k += 4) {
    ContactRow *r = rows + k;
    if ((r[0].j | r[1].j | r[2].j | r[3].j) < 0) solveFourRows<true>(r, v, inv_m, vomega, dacc, pacc);  // rare
    else solveFourRows<false>(r, v, inv_m, vomega, dacc, pacc);
  }
  LaneSums lanes;
  _mm256_store_pd(lanes.d, dacc);
  _mm256_store_pd(lanes.p, pacc);
  solveRowsInLanes(rows, k, e, v, inv_m, omega, lanes);
  foldLanes(lanes, sums);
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
  LaneSums lanes;  // a local: through `sums`, which might alias the rows, every row would store
  solveRowsInLanes(rows, b, e, v, inv_m, omega, lanes);
  foldLanes(lanes, sums);
}

}  // namespace gg
