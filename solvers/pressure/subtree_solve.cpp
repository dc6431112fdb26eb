// Two-worker triangular solves of a simplicial LDL^T factor; see subtree_solve.hpp.
#include "solvers/pressure/subtree_solve.hpp"

#include <tbb/parallel_invoke.h>

#include <algorithm>

namespace gg {

namespace {
// Below this share of the subtree work on the lighter worker, or above this share of all of L in
// the serial top part, two workers would gain too little over CHOLMOD's own solve.
constexpr double kMinLighterShare = 0.35;
constexpr double kMaxTopShare = 0.25;
}  // namespace

bool SubtreeLdlSolve::plan(const LdlFactorView &L) {
  planned_ = false;
  const int n = L.n;
  if (n < 3) return false;
  // Elimination tree (the parent of column j is its first off-diagonal row) and subtree sizes in
  // entries of L; children have smaller indices than their parents.
  std::vector<int> parent(n, -1), child_count(n + 1, 0);
  std::vector<long> subtree(n);
  long total = 0;
  for (int j = 0; j < n; ++j) {
    int par = n;
    for (int k = L.p[j] + 1, e = L.p[j] + L.nz[j]; k < e; ++k) par = std::min(par, L.i[k]);
    if (par < n) {
      if (par <= j) return false;  // not a factor's pattern
      parent[j] = par;
      ++child_count[par + 1];
    }
    subtree[j] = L.nz[j];
    total += L.nz[j];
  }
  for (int j = 0; j < n; ++j)
    if (parent[j] >= 0) subtree[parent[j]] += subtree[j];
  std::vector<int> first_child(child_count);  // children of j: kids[first_child[j] .. first_child[j + 1])
  for (int j = 0; j < n; ++j) first_child[j + 1] += first_child[j];
  std::vector<int> kids(static_cast<std::size_t>(first_child[n])), fill(first_child.begin(), first_child.end() - 1);
  for (int j = 0; j < n; ++j)
    if (parent[j] >= 0) kids[static_cast<std::size_t>(fill[parent[j]]++)] = j;

  // Start from the roots; while the subtrees cannot be dealt to two workers evenly, move the largest
  // into the serial top part and deal its children instead. With nested dissection this peels the
  // top separator (a chain) and stops at its two halves.
  std::vector<int> frontier;
  for (int j = 0; j < n; ++j)
    if (parent[j] < 0) frontier.push_back(j);
  std::vector<char> in_top(n, 0);
  std::vector<int> worker_of(n, -1);
  top_work_ = 0;
  for (;;) {
    std::stable_sort(frontier.begin(), frontier.end(), [&](int a, int b) { return subtree[a] > subtree[b]; });
    work_ = {0, 0};
    for (int r : frontier) {
      const int w = work_[1] < work_[0] ? 1 : 0;
      worker_of[r] = w;
      work_[w] += subtree[r];
    }
    if (std::min(work_[0], work_[1]) >= kMinLighterShare * static_cast<double>(work_[0] + work_[1])) break;
    const int r = frontier.front();
    top_work_ += L.nz[r];
    if (top_work_ > kMaxTopShare * static_cast<double>(total) || first_child[r] == first_child[r + 1])
      return false;
    in_top[r] = 1;
    frontier.erase(frontier.begin());
    frontier.insert(frontier.end(), kids.begin() + first_child[r], kids.begin() + first_child[r + 1]);
  }
  // Each column below the top part works on its frontier root's worker (parents before children).
  for (auto &c : cols_) c.clear();
  top_cols_.clear();
  for (int j = n - 1; j >= 0; --j)
    if (!in_top[j] && worker_of[j] < 0) worker_of[j] = worker_of[parent[j]];
  for (int j = 0; j < n; ++j) {
    if (in_top[j])
      top_cols_.push_back(j);
    else
      cols_[worker_of[j]].push_back(j);
  }
  n_ = n;
  for (auto &a : acc_) a.assign(n, 0.0);
  y_.assign(n, 0.0);
  planned_ = true;
  return true;
}

void SubtreeLdlSolve::solve(const LdlFactorView &L, const double *b, double *x) {
  const int *p = L.p, *ri = L.i, *nz = L.nz, *perm = L.perm;
  const double *lx = L.x;
  double *y = y_.data();
  // Forward, L y = P b (unit diagonal), column by column. A worker's rows receive updates only from
  // its own columns, in the serial order; the top part's rows collect each worker's updates apart.
  auto forward = [&](int w) {
    double *a = acc_[w].data();
    for (int t : top_cols_) a[t] = 0.0;
    for (int j : cols_[w]) a[j] = b[perm[j]];
    for (int j : cols_[w]) {
      const double yj = a[j];
      y[j] = yj;
      for (int k = p[j] + 1, e = p[j] + nz[j]; k < e; ++k) a[ri[k]] -= lx[k] * yj;
    }
  };
  tbb::parallel_invoke([&] { forward(0); }, [&] { forward(1); });
  for (int j : top_cols_) y[j] = b[perm[j]] + acc_[0][j] + acc_[1][j];
  for (int j : top_cols_) {
    const double yj = y[j];
    for (int k = p[j] + 1, e = p[j] + nz[j]; k < e; ++k) y[ri[k]] -= lx[k] * yj;
  }
  // Backward, L^T z = D^{-1} y, in place: z(j) reads only z of j's ancestors (the top part, or its
  // own worker's subtrees), so the top part goes first and then both workers.
  auto backward = [&](int j) {
    double s = y[j] / lx[p[j]];
    for (int k = p[j] + 1, e = p[j] + nz[j]; k < e; ++k) s -= lx[k] * y[ri[k]];
    y[j] = s;
  };
  for (auto it = top_cols_.rbegin(); it != top_cols_.rend(); ++it) backward(*it);
  auto backwardWorker = [&](int w) {
    for (auto it = cols_[w].rbegin(); it != cols_[w].rend(); ++it) backward(*it);
  };
  tbb::parallel_invoke([&] { backwardWorker(0); }, [&] { backwardWorker(1); });
  for (int k = 0; k < n_; ++k) x[perm[k]] = y[k];
}

}  // namespace gg
