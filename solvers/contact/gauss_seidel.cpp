#include "solvers/contact/gauss_seidel.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>

#include <algorithm>
#include <cassert>
#include <span>

#include "solvers/contact/contact_error.hpp"

namespace gg {

namespace {
// The stopping test after a full sweep. On the relative change: below prm.tolerance. On the contact
// error (prm.error_tolerance > 0): the error, a pass over the rows as dear as a sweep, is evaluated
// after sweeps 1..8 and then every eighth of the sweeps done so far, so it costs at most ~1/8 more
// and stops at most ~1/8 late; the schedule depends only on the sweep count (deterministic).
class StopTest {
 public:
  StopTest(const ContactSolveParams &prm, std::span<const ContactRow> rows, std::span<const Vec2> v)
      : prm_(prm), rows_(rows), v_(v) {}
  bool done(ContactSolveStats &st) {
    if (prm_.error_tolerance <= 0.0) return st.residual < prm_.tolerance;
    if (st.sweeps < next_) return false;
    next_ = st.sweeps + std::max(1, st.sweeps / 8);
    st.error = contactError(rows_, v_).max_abs;
    return st.error < prm_.error_tolerance;
  }

 private:
  const ContactSolveParams &prm_;
  std::span<const ContactRow> rows_;
  std::span<const Vec2> v_;
  int next_ = 1;
};

// The stopping rule's loop shared by the Gauss-Seidel solvers: sweep() -> {sum|dP|, sum P} until
// the stopping test holds or the cap is reached.
template <class Sweep>
ContactSolveStats sweepToTolerance(std::size_t n_rows, StopTest stop, const ContactSolveParams &prm, Sweep &&sweep) {
  ContactSolveStats st;
  const bool empty = n_rows == 0;
  st.converged = empty;
  while (!empty && st.sweeps < prm.max_sweeps) {
    auto [dsum, psum] = sweep();
    ++st.sweeps;
    st.row_updates += n_rows;
    st.residual = relativeChange(dsum, psum);
    if (stop.done(st)) { st.converged = true; break; }
  }
  return st;
}

// The stopping loop with contacts.active_set. In a falling packing about half the rows are open
// pairs within the margin whose impulse stays zero. Once a full sweep changes the impulses by less
// than kPartitionBelow (the set of rows at zero has settled by then), the rows with P = 0 are moved
// behind the others of their range (partition(false)); sweeps then cover only the rows before them
// (active()) until the change has fallen to kActiveGain times that of the last full sweep, and a
// full sweep follows. Only a full sweep below the tolerance ends the solve: the stopping rule is the
// one without the option, on every row. Each pass counts as a sweep. Measured on flip-small and the
// 160k packing in bench/README.md; partitioning after the first full sweep and confirming only at
// the tolerance took 3x the passes.
constexpr double kPartitionBelow = 0.3, kActiveGain = 0.5;

template <class Full, class Partition, class Active>
ContactSolveStats sweepActiveSet(std::size_t n_rows, StopTest stop, const ContactSolveParams &prm, Full &&full,
                                 Partition &&partition, Active &&active) {
  ContactSolveStats st;
  const bool empty = n_rows == 0;
  st.converged = empty;
  bool is_full = true;
  double target = prm.tolerance;  // of the active sweeps
  uint64_t n_active = n_rows;     // rows an active sweep visits: partition() returns it
  bool partitioned = false;
  double active_residual = 0;  // of the last active sweep
  while (!empty && st.sweeps < prm.max_sweeps) {
    auto [dsum, psum] = is_full ? full() : active();
    ++st.sweeps;
    st.row_updates += is_full ? n_rows : n_active;
    st.residual = relativeChange(dsum, psum);
    if (is_full && stop.done(st)) { st.converged = true; break; }
    if (!is_full && st.residual < target) {
      is_full = true;
      active_residual = st.residual;
    } else if (is_full && st.residual < kPartitionBelow) {
      // A full sweep that changed more than the active one before it met rows set aside that
      // needed an impulse: bring those back (`partition(true)`, a scan of the set-aside rows).
      if (!partitioned) n_active = partition(false);
      else if (st.residual > active_residual) n_active = partition(true);
      partitioned = true;
      is_full = false;
      target = std::max(prm.tolerance, kActiveGain * st.residual);
    }
  }
  return st;
}

// Moves the rows with P != 0 of each range [begin[c], begin[c+1]) to its front, c < n_ranges,
// ranges in parallel, keeping their order (the rows follow the grains' spatial order; std::partition
// scrambled it and made a coloured sweep of the 160k packing 2.6x dearer per row); ends[c] = the
// end of those rows. `again`: only the rows set aside before are scanned, and those with P != 0
// swapped to the end of the front part (few rows; a full stable partition of the 160k packing's
// 12 MB of rows several times per step cost more than the sweeps it saved). Ranges for which
// `keep(c)` is false (serial overflow ranges, whose row order matters) are left whole. Returns the
// number of rows an active sweep visits.
template <class Keep>
uint64_t partitionActive(bool again, ContactRow *rows, std::span<const uint32_t> begin, int n_ranges,
                         std::vector<uint32_t> &ends, std::vector<ContactRow> &scratch, Keep &&keep) {
  if (!again) {
    ends.assign(begin.begin() + 1, begin.end());
    scratch.resize(begin.back());
  }
  tbb::parallel_for(0, n_ranges, [&](int c) {
    if (!keep(c)) return;
    ContactRow *const e = rows + begin[c + 1];
    if (again) {
      ContactRow *front = rows + ends[c];
      for (ContactRow *r = front; r < e; ++r)
        if (r->p != 0.0) std::swap(*r, *front++);
      ends[c] = static_cast<uint32_t>(front - rows);
      return;
    }
    ContactRow *front = rows + begin[c];
    ContactRow *const s0 = scratch.data() + begin[c];
    ContactRow *s = s0;
    for (const ContactRow *r = front; r < e; ++r) {  // front never passes r: in place
      if (r->p != 0.0) *front++ = *r;
      else *s++ = *r;
    }
    ends[c] = static_cast<uint32_t>(front - rows);
    std::copy(s0, s, front);
  });
  uint64_t n = 0;
  for (int c = 0; c < n_ranges; ++c) n += ends[c] - begin[c];
  return n;
}

// {sum|dP|, sum P} from per-chunk or per-band partial sums {d0, p0, d1, p1, ...}, added in that
// order: the same for any number of workers.
std::pair<double, double> mergePartials(const std::vector<double> &partial) {
  double dsum = 0, psum = 0;
  for (std::size_t k = 0; k < partial.size(); k += 2) { dsum += partial[k]; psum += partial[k + 1]; }
  return {dsum, psum};
}
}  // namespace

ContactSolveStats SequentialGS::solve(std::span<ContactRow> rows, const Layout &, std::span<Vec2> v,
                                      std::span<const double> inv_mass, const ContactSolveParams &prm) {
  Vec2 *vp = v.data();
  const double *im = inv_mass.data();
  for (const ContactRow &r : rows) applyImpulse(r, vp, im);
  return sweepToTolerance(rows.size(), StopTest(prm, rows, v), prm, [&] {
    double dsum = 0, psum = 0;
    solveRows(rows.data(), 0, static_cast<uint32_t>(rows.size()), vp, im, prm.relaxation, dsum, psum);
    return std::pair{dsum, psum};
  });
}

namespace {
// Chunk bounds depend only on the colour's size: a chunk is >= kMinChunk rows, at most kChunks per colour.
constexpr uint32_t kChunks = 16, kMinChunk = 256;

// A colour of n rows starting at row b is cut into chunkCount(n) chunks; chunk k starts at
// chunkBegin(b, n, k, chunks) (k = chunks: the colour's end).
uint32_t chunkCount(uint32_t n) { return std::clamp<uint32_t>(n / kMinChunk, 1, kChunks); }
uint32_t chunkBegin(uint32_t b, uint32_t n, uint32_t k, uint32_t chunks) { return b + uint32_t(uint64_t(n) * k / chunks); }

// body(begin, end, partial sums, independent): `independent` says that no two of the rows share a
// grain (false for the serial overflow colour). chunk_ends: the end of the rows to visit in each
// chunk, chunks numbered over all colours in order (null: whole chunks); the overflow colour is
// always visited whole.
template <class Body>
void forEachColour(const ColourLayout &col, std::vector<double> &partial, Body &&body, const uint32_t *chunk_ends = nullptr) {
  const int n_par = col.parallelColours();
  partial.assign(std::size_t(n_par + 1) * kChunks * 2, 0.0);
  uint32_t first = 0;  // number of the colour's first chunk
  for (int c = 0; c < n_par; ++c) {
    const uint32_t b = col.begin[c], n = col.begin[c + 1] - b;
    const uint32_t chunks = chunkCount(n);
    double *part = &partial[std::size_t(c) * kChunks * 2];
    // static_partitioner hands each worker the same contiguous block of chunks in every colour, so
    // a worker keeps touching the same (spatially sorted) grains: cache lines stay on one core.
    tbb::parallel_for(tbb::blocked_range<uint32_t>(0, chunks, 1),
                      [&](const tbb::blocked_range<uint32_t> &rc) {
                        for (uint32_t k = rc.begin(); k < rc.end(); ++k)
                          body(chunkBegin(b, n, k, chunks),
                               chunk_ends ? chunk_ends[first + k] : chunkBegin(b, n, k + 1, chunks), part + 2 * k, true);
                      },
                      tbb::static_partitioner{});
    first += chunks;
  }
  body(col.begin[n_par], col.begin[n_par + 1], &partial[std::size_t(n_par) * kChunks * 2], false);
}
}  // namespace

std::pair<double, double> ColouredGS::sweepRanges(ContactRow *rp, const ColourLayout &col, const uint32_t *ends, Vec2 *vp,
                                                  const double *im, double omega) {
  forEachColour(
      col, partial_,
      [&](uint32_t b, uint32_t e, double *out, bool independent) {
        sweepColourRange(independent ? kernel_ : SweepKernel::Scalar, rp, b, e, vp, im, omega, out);  // out: {0, 0}
      },
      ends);
  return mergePartials(partial_);
}

std::pair<double, double> ColouredGS::sweep(std::span<ContactRow> rows, const ColourLayout &col, std::span<Vec2> v,
                                            std::span<const double> inv_mass, double omega) {
  return sweepRanges(rows.data(), col, nullptr, v.data(), inv_mass.data(), omega);
}

ContactSolveStats ColouredGS::solve(std::span<ContactRow> rows, const ColourLayout &col, std::span<Vec2> v,
                                    std::span<const double> inv_mass, const ContactSolveParams &prm) {
  assert(col.begin.size() >= 2 && col.begin.front() == 0 && col.begin.back() == rows.size() &&
         "the colour layout must be the one of these rows");
  Vec2 *vp = v.data();
  const double *im = inv_mass.data();
  ContactRow *rp = rows.data();
  forEachColour(col, partial_, [&](uint32_t b, uint32_t e, double *, bool) {
    for (uint32_t k = b; k < e; ++k) applyImpulse(rp[k], vp, im);
  });
  const double w = prm.relaxation;
  auto full = [&] { return sweepRanges(rp, col, nullptr, vp, im, w); };
  if (!prm.active_set) return sweepToTolerance(rows.size(), StopTest(prm, rows, v), prm, full);
  // Rows are set aside within each chunk of a colour, not within the colour: a worker then sweeps
  // the same grains in full and in active sweeps (set aside per colour, the full sweeps' halves each
  // spanned the whole packing and the two cores fought over its cache lines: 2.95 ms per full sweep
  // of the 160k step instead of 0.9).
  const int n_par = col.parallelColours();
  chunk_begin_.clear();
  for (int c = 0; c < n_par; ++c) {
    const uint32_t b = col.begin[c], n = col.begin[c + 1] - b, chunks = chunkCount(n);
    for (uint32_t k = 0; k < chunks; ++k) chunk_begin_.push_back(chunkBegin(b, n, k, chunks));
  }
  const int n_chunks = static_cast<int>(chunk_begin_.size());
  chunk_begin_.push_back(col.begin[n_par]);  // the overflow colour: kept whole
  chunk_begin_.push_back(col.begin[n_par + 1]);
  return sweepActiveSet(
      rows.size(), StopTest(prm, rows, v), prm, full,
      [&](bool again) {
        return partitionActive(again, rp, chunk_begin_, n_chunks + 1, active_end_, idle_, [&](int c) { return c < n_chunks; });
      },
      [&] { return sweepRanges(rp, col, active_end_.data(), vp, im, w); });
}

namespace {
// Runs body(band) for the even bands of n in parallel, then for the odd ones.
template <class Body>
void forEachBandPhase(int n, Body &&body) {
  for (int phase = 0; phase < 2; ++phase) {
    const int count = (n - phase + 1) / 2;
    tbb::parallel_for(tbb::blocked_range<int>(0, count, 1),
                      [&](const tbb::blocked_range<int> &r) {
                        for (int k = r.begin(); k < r.end(); ++k) body(2 * k + phase);
                      },
                      tbb::static_partitioner{});
  }
}
}  // namespace

std::pair<double, double> StripGS::sweep(std::span<ContactRow> rows, const Layout &bands, std::span<Vec2> v,
                                         std::span<const double> inv_mass, double omega) {
  Vec2 *vp = v.data();
  const double *im = inv_mass.data();
  ContactRow *rp = rows.data();
  const int n = bands.bands();
  partial_.assign(std::size_t(std::max(n, 0)) * 2, 0.0);
  forEachBandPhase(n, [&](int b) {
    double dsum = 0, psum = 0;
    for (uint32_t k = bands.begin[b + 1]; k-- > bands.begin[b];) {  // top down: rows are bottom-up
      dsum += solveRow(rp[k], vp, im, omega);
      psum += rp[k].p;
    }
    partial_[2 * b] = dsum;
    partial_[2 * b + 1] = psum;
  });
  return mergePartials(partial_);
}

ContactSolveStats StripGS::solve(std::span<ContactRow> rows, const Layout &bands, std::span<Vec2> v,
                                 std::span<const double> inv_mass, const ContactSolveParams &prm) {
  assert(bands.begin.size() >= 2 && bands.begin.front() == 0 && bands.begin.back() == rows.size() &&
         "the band layout must be the one of these rows");
  Vec2 *vp = v.data();
  const double *im = inv_mass.data();
  ContactRow *rp = rows.data();
  forEachBandPhase(bands.bands(), [&](int b) {
    for (uint32_t k = bands.begin[b]; k < bands.begin[b + 1]; ++k) applyImpulse(rp[k], vp, im);
  });
  return sweepToTolerance(rows.size(), StopTest(prm, rows, v), prm, [&] { return sweep(rows, bands, v, inv_mass, prm.relaxation); });
}

std::pair<double, double> BandedGS::sweep(std::span<ContactRow> rows, const Layout &col, std::span<Vec2> v,
                                          std::span<const double> inv_mass, double omega) {
  return sweepRanges(rows.data(), col, nullptr, v.data(), inv_mass.data(), omega);
}

std::pair<double, double> BandedGS::sweepRanges(ContactRow *rp, const Layout &col, const uint32_t *ends, Vec2 *vp,
                                                const double *im, double omega) {
  const int n = col.bands(), slots = col.slots;
  partial_.assign(std::size_t(n) * 2, 0.0);
  forEachBandPhase(n, [&](int b) {
    double sums[2] = {0.0, 0.0};
    const uint32_t *cb = col.begin.data() + std::size_t(b) * slots;
    const uint32_t *ce = ends ? ends + std::size_t(b) * slots : cb + 1;
    for (int c = 0; c < slots; ++c)  // the last slot is the band's overflow: its rows may share grains
      if (cb[c] < ce[c])
        sweepColourRange(c + 1 < slots ? kernel_ : SweepKernel::Scalar, rp, cb[c], ce[c], vp, im, omega, sums);
    partial_[2 * b] = sums[0];
    partial_[2 * b + 1] = sums[1];
  });
  return mergePartials(partial_);
}

ContactSolveStats BandedGS::solve(std::span<ContactRow> rows, const Layout &col, std::span<Vec2> v,
                                  std::span<const double> inv_mass, const ContactSolveParams &prm) {
  assert(col.slots > 0 && (col.begin.size() - 1) % col.slots == 0 && col.begin.back() == rows.size() &&
         "the band-colour layout must be the one of these rows");
  Vec2 *vp = v.data();
  const double *im = inv_mass.data();
  ContactRow *rp = rows.data();
  const int slots = col.slots;
  forEachBandPhase(col.bands(), [&](int b) {
    for (uint32_t k = col.begin[std::size_t(b) * slots]; k < col.begin[std::size_t(b + 1) * slots]; ++k)
      applyImpulse(rp[k], vp, im);
  });
  const double w = prm.relaxation;
  auto full = [&] { return sweepRanges(rp, col, nullptr, vp, im, w); };
  if (!prm.active_set) return sweepToTolerance(rows.size(), StopTest(prm, rows, v), prm, full);
  const int ranges = static_cast<int>(col.begin.size()) - 1;
  return sweepActiveSet(
      rows.size(), StopTest(prm, rows, v), prm, full,
      [&](bool again) { return partitionActive(again, rp, col.begin, ranges, active_end_, idle_, [&](int c) { return (c + 1) % slots != 0; }); },
      [&] { return sweepRanges(rp, col, active_end_.data(), vp, im, w); });
}

}  // namespace gg
