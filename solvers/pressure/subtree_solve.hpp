#pragma once
// The two triangular solves of a simplicial LDL^T factor on two workers [docs/MODEL.md §5].
//
// CHOLMOD's simplicial solve is one serial loop whose steps wait on each other (latency, not
// bandwidth: a single-precision copy of L was not faster, bench/README.md). With a nested-dissection
// ordering the elimination tree is a chain of separator columns (the last ones) above independent
// subtrees. Column j of L updates only rows that are its ancestors, so the subtrees can be solved at
// once: forward, each worker accumulates into its own buffer (its subtrees' rows and the top part's
// rows); the top part is then summed and solved serially; backward, the top part first, then the
// subtrees at once (each reads only its ancestors). The split is fixed by the factor's pattern, not
// by the worker count, so the result is the same bits on one worker or two. It differs from
// CHOLMOD's serial solve only in the order of the top part's sums (round-off).
#include <array>
#include <vector>

namespace gg {

// A simplicial LDL^T factor in CHOLMOD's layout (int indices): L L^T = P A P^T with P given by
// perm (row k of PAP^T is row perm[k] of A); column j holds nz[j] entries from p[j], the first the
// diagonal D(j), the rest the strictly lower L(i, j), i > j.
struct LdlFactorView {
  int n = 0;
  const int *perm = nullptr, *p = nullptr, *i = nullptr, *nz = nullptr;
  const double *x = nullptr;
  bool operator==(const LdlFactorView &) const = default;
};

// The view of a CHOLMOD cholmod_factor (simplicial LDL^T, int indices, real; the caller checks);
// a template so that this header needs no CHOLMOD include.
template <class CholmodFactorStruct>
LdlFactorView ldlFactorView(const CholmodFactorStruct &L) {
  return {static_cast<int>(L.n), static_cast<const int *>(L.Perm), static_cast<const int *>(L.p),
          static_cast<const int *>(L.i), static_cast<const int *>(L.nz), static_cast<const double *>(L.x)};
}

class SubtreeLdlSolve {
 public:
  // Builds the split from L's pattern. False (no plan) when no set of subtrees can be dealt to the
  // two workers evenly with at most a quarter of L left in the serial top part; the caller then
  // uses the serial solve.
  bool plan(const LdlFactorView &L);
  bool planned() const { return planned_; }
  // x = A^{-1} b with L's current values (the pattern plan() saw). b and x must not alias.
  void solve(const LdlFactorView &L, const double *b, double *x);

  // For tests and reports: entries of L in each worker's subtrees and in the serial top part.
  std::array<long, 2> subtreeEntries() const { return work_; }
  long topEntries() const { return top_work_; }

 private:
  bool planned_ = false;
  int n_ = 0;
  std::vector<int> top_cols_;             // the top part, solved serially, ascending
  std::array<std::vector<int>, 2> cols_;  // each worker's columns, ascending
  std::array<long, 2> work_{};
  long top_work_ = 0;
  std::array<std::vector<double>, 2> acc_;  // per-worker forward accumulators, length n
  std::vector<double> y_;                   // the permuted solution, length n
};

}  // namespace gg
