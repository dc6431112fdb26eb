// The two-worker triangular solves of a simplicial LDL^T factor (solvers/pressure/subtree_solve.hpp)
// against CHOLMOD's own serial solve, on CHOLMOD's factor of a variable-coefficient 5-point grid
// matrix (the pressure system's shape): the plan splits a nested-dissection tree evenly, the solution
// matches CHOLMOD's to round-off, and one worker gives the same bits as two.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <Eigen/CholmodSupport>
#include <Eigen/SparseCore>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <vector>

#include "solvers/pressure/subtree_solve.hpp"

namespace gg {
namespace {

using SpMat = Eigen::SparseMatrix<double, Eigen::ColMajor, int>;

// -div(k grad p) + c p on an nx x ny grid, k log-uniform over 2 decades (the air gap against the
// packing), c > 0: symmetric positive definite.
SpMat gridMatrix(int nx, int ny, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int n = nx * ny;
  std::vector<double> kx(n), ky(n);
  for (int q = 0; q < n; ++q) {
    kx[q] = std::pow(10.0, 2 * u(rng));
    ky[q] = std::pow(10.0, 2 * u(rng));
  }
  std::vector<Eigen::Triplet<double, int>> t;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const int q = i + nx * j;
      double diag = 0.01 * (1 + u(rng));
      auto link = [&](int r, double k) {
        t.emplace_back(q, r, -k);
        diag += k;
      };
      if (i > 0) link(q - 1, kx[q - 1]);
      if (i + 1 < nx) link(q + 1, kx[q]);
      if (j > 0) link(q - nx, ky[q - nx]);
      if (j + 1 < ny) link(q + nx, ky[q]);
      t.emplace_back(q, q, diag);
    }
  SpMat A(n, n);
  A.setFromTriplets(t.begin(), t.end());
  return A;
}

// CHOLMOD's simplicial LDL^T, with the ordering choice the pressure solver uses, and a view of L.
class Factor : public Eigen::CholmodSimplicialLDLT<SpMat, Eigen::Lower> {
 public:
  explicit Factor(const SpMat &A, bool natural_ordering = false) {
    if (natural_ordering) {
      cholmod().nmethods = 1;
      cholmod().method[0].ordering = CHOLMOD_NATURAL;
      cholmod().postorder = 0;
    } else {
      cholmod().nmethods = 4;
    }
    compute(A);
  }
  LdlFactorView view() const { return ldlFactorView(*m_cholmodFactor); }
};

TEST(SubtreeSolve, MatchesCholmodAndGivesTheSameBitsOnOneWorker) {
  const SpMat A = gridMatrix(80, 97, 3);  // the paper grid's aspect, a quarter of its nodes
  Factor f(A);
  ASSERT_EQ(f.info(), Eigen::Success);
  SubtreeLdlSolve s;
  ASSERT_TRUE(s.plan(f.view()));
  const auto w = s.subtreeEntries();
  const double total = static_cast<double>(w[0] + w[1] + s.topEntries());
  std::printf("  subtree solve on %ld rows: entries of L per worker %ld, %ld, in the serial top part %ld (%.1f %%)\n",
              static_cast<long>(A.rows()), w[0], w[1], s.topEntries(), 100.0 * s.topEntries() / total);
  EXPECT_GE(std::min(w[0], w[1]), 0.35 * (w[0] + w[1]));
  EXPECT_LE(s.topEntries(), 0.25 * total);

  std::mt19937_64 rng(7);
  std::normal_distribution<double> nd;
  Eigen::VectorXd b(A.rows());
  for (auto &v : b) v = nd(rng);
  const Eigen::VectorXd ref = f.solve(b);
  Eigen::VectorXd x2(A.rows()), x1(A.rows());
  {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, 2);
    s.solve(f.view(), b.data(), x2.data());
  }
  {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, 1);
    s.solve(f.view(), b.data(), x1.data());
  }
  // Only the top part's sums are taken in another order than CHOLMOD's: the two solutions differ
  // by round-off amplified at most by the condition number (< 1e5 here: diagonal up to ~400 against
  // a capacity of 0.01), so below 1e-16 * 1e5 = 1e-11 relative; both satisfy A x = b to ~1e-14.
  const double diff = (x2 - ref).norm() / ref.norm();
  const double res2 = (A * x2 - b).norm() / b.norm(), res_ref = (A * ref - b).norm() / b.norm();
  std::printf("  |x - x_cholmod| / |x_cholmod| = %.3e; residual %.3e (CHOLMOD's %.3e)\n", diff, res2, res_ref);
  EXPECT_LT(diff, 1e-11);
  EXPECT_LT(res2, 1e-12);
  EXPECT_EQ(0, std::memcmp(x1.data(), x2.data(), sizeof(double) * x1.size())) << "1 and 2 workers differ";

  // New values on the same pattern (what a refresh does): the plan still holds.
  const SpMat B = gridMatrix(80, 97, 4);
  f.factorize(B);
  ASSERT_EQ(f.info(), Eigen::Success);
  s.solve(f.view(), b.data(), x2.data());
  const Eigen::VectorXd refB = f.solve(b);
  EXPECT_LT((x2 - refB).norm() / refB.norm(), 1e-11);
}

TEST(SubtreeSolve, NoPlanWhenTheTreeIsAChain) {
  // Natural ordering of a 1-D line: each column's parent is the next one, nothing to split.
  const SpMat A = gridMatrix(200, 1, 5);
  Factor f(A, /*natural_ordering=*/true);
  ASSERT_EQ(f.info(), Eigen::Success);
  SubtreeLdlSolve s;
  EXPECT_FALSE(s.plan(f.view()));
  EXPECT_FALSE(s.planned());
}

}  // namespace
}  // namespace gg
