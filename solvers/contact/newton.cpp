// The primal-dual active-set (semismooth Newton) contact solver with its interior-point fall-back;
// the method, its regularisation and its stopping rule are described in newton.hpp.
#include "solvers/contact/newton.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/CholmodSupport>
#include <Eigen/SparseCore>
#include <algorithm>
#include <cfloat>
#include <cmath>
#include <vector>

#include "solvers/contact/gauss_seidel.hpp"
#include "solvers/contact/jacobi_apgd.hpp"  // GrainRows

namespace gg {

namespace {

using SpMat = Eigen::SparseMatrix<double, Eigen::ColMajor, int>;

constexpr double kEps = 1e-10;    // the proximal term eps D of every Newton matrix, relative to diag W
constexpr double kArmijo = 1e-4;  // sufficient decrease of the dual energy, relative to its slope
constexpr int kHalvings = 2;      // halvings along the projection arc before a step counts as rejected
constexpr double kFloor = 16.0;   // rounding floor of the stopping threshold, in eps_mach * s
constexpr int kStall = 3;         // active-set iterations in a row that do not halve the error: stop
constexpr int kActiveSetIterations = 30;  // of the first active-set phase, before the interior point
// Interior point: at most kIpmIterations; from the point where its natural-map error is below each
// level (times e_0) in turn, an active-set polish of at most kPolish iterations is tried.
constexpr int kIpmIterations = 100;
constexpr double kCrossoverLevels[] = {1e-3, 1e-5, 1e-7, 1e-9, 1e-11, 1e-13};
constexpr int kPolish = 6;
constexpr double kToBoundary = 0.995;  // fraction of the step to the boundary p, s >= 0
constexpr double kShortStep = 1e-3;    // kShortSteps steps in a row shorter than this: stop
constexpr int kShortSteps = 3;

// (J^T x)_g: the impulse on grain g of the row values x, summed in the CSR's fixed (ascending row)
// order; i is pushed along -n, j along +n.
inline Vec2 impulseOn(const GrainRows &csr, const ContactRow *rows, uint32_t g, const double *x) {
  double sx = 0, sy = 0;
  for (uint32_t q = csr.start[g]; q < csr.start[g + 1]; ++q) {
    const uint32_t k = csr.row[q];
    const ContactRow &r = rows[k];
    const double a = r.i == static_cast<int32_t>(g) ? -x[k] : x[k];
    sx += a * r.nx;
    sy += a * r.ny;
  }
  return {sx, sy};
}

// Per-element loops: each index writes only its own outputs, so the partition does not matter.
template <class Body>
void forEach(std::size_t n, Body &&body) {
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 1024), [&](const tbb::blocked_range<std::size_t> &rc) {
    for (std::size_t k = rc.begin(); k < rc.end(); ++k) body(k);
  });
}

// A simplicial LDL^T of W restricted to a set of rows, with a diagonal added per factorisation.
struct Factor {
  std::vector<int> outer, inner;
  std::vector<double> values;
  std::vector<double> diagonal;  // W_kk of each column (its first stored entry)
  std::vector<uint32_t> rows;    // the rows of the analysed pattern, ascending
  SpMat w;
  Eigen::CholmodSimplicialLDLT<SpMat, Eigen::Lower> ldlt;
  bool ok = false;  // a valid factorisation of the current pattern

  // The lower triangle of W on `set` in compressed columns, columns in the order of `set`:
  // W_kl = sum over the grains g shared by rows k and l of s_k(g) s_l(g) (n_k . n_l) / m_g,
  // s(g) = -1 where g is the row's i, +1 where it is its j; then the symbolic analysis.
  void analyse(const GrainRows &csr, const ContactRow *rs, const double *im, const std::vector<uint32_t> &set,
               const std::vector<int32_t> &pos) {
    rows = set;
    const std::size_t na = set.size();
    outer.assign(1, 0);
    inner.clear();
    values.clear();
    diagonal.clear();
    for (std::size_t a = 0; a < na; ++a) {
      const uint32_t k = set[a];
      const ContactRow &rk = rs[k];
      const double nkx = rk.nx, nky = rk.ny;
      // The rows of grain i and of grain j, both ascending, merged: k itself is in both lists.
      uint32_t qi = csr.start[rk.i], ei = csr.start[rk.i + 1], qj = 0, ej = 0;
      if (rk.j >= 0) qj = csr.start[rk.j], ej = csr.start[rk.j + 1];
      auto term = [&](uint32_t l, int32_t g, double sk) {
        const ContactRow &rl = rs[l];
        const double sl = rl.i == g ? -1.0 : 1.0;
        return sk * sl * (nkx * rl.nx + nky * rl.ny) * im[g];
      };
      while (qi < ei || qj < ej) {
        const uint32_t li = qi < ei ? csr.row[qi] : UINT32_MAX, lj = qj < ej ? csr.row[qj] : UINT32_MAX;
        const uint32_t l = std::min(li, lj);
        double wv = 0;
        if (li == l) wv += term(l, rk.i, -1.0), ++qi;
        if (lj == l) wv += term(l, rk.j, 1.0), ++qj;
        if (l < k || pos[l] < 0) continue;
        if (l == k) diagonal.push_back(wv);
        inner.push_back(pos[l]);
        values.push_back(wv);
      }
      outer.push_back(static_cast<int>(inner.size()));
    }
    w.resize(static_cast<Eigen::Index>(na), static_cast<Eigen::Index>(na));
    w.resizeNonZeros(static_cast<Eigen::Index>(inner.size()));
    std::copy(outer.begin(), outer.end(), w.outerIndexPtr());
    std::copy(inner.begin(), inner.end(), w.innerIndexPtr());
    std::copy(values.begin(), values.end(), w.valuePtr());
    ldlt.analyzePattern(w);
    ok = false;
  }
  // W + diag(extra(a)) on the analysed rows.
  template <class Extra>
  bool factorise(Extra &&extra) {
    for (std::size_t a = 0; a < diagonal.size(); ++a) w.valuePtr()[outer[a]] = diagonal[a] + extra(a);
    ldlt.factorize(w);
    ok = ldlt.info() == Eigen::Success;
    return ok;
  }
};

}  // namespace

struct NewtonSolver::Impl {
  GrainRows csr;
  std::vector<Vec2> vf;     // v_free
  std::vector<Vec2> vt;     // velocities of trial or auxiliary impulses
  std::vector<Vec2> force;  // J^T of a step, per grain
  std::vector<double> p;    // the iterate, >= 0
  std::vector<double> r;    // u + b at p
  std::vector<double> pt;   // p with p_I = 0
  std::vector<double> target;  // the Newton point: pt + dp on A, 0 on I (not projected)
  std::vector<double> trial, step, best;
  std::vector<int32_t> pos, pos_all;  // row -> column of W_AA (-1 off A); the identity
  std::vector<uint32_t> active, all;
  std::vector<double> x, s, rd, dx, ds, dxa, dsa;  // interior point
  Eigen::VectorXd rhs, rhs_full, sol;  // of the active-set and of the interior-point systems
  Factor active_factor, full_factor;

  // out = base + M^-1 J^T x (base null: 0).
  void velocities(const ContactRow *rows, const double *im, const Vec2 *base, const double *xs, Vec2 *out) {
    forEach(csr.start.size() - 1, [&](std::size_t g) {
      const Vec2 f = impulseOn(csr, rows, static_cast<uint32_t>(g), xs);
      const Vec2 b = base ? base[g] : Vec2{0.0, 0.0};
      out[g] = {b.x + im[g] * f.x, b.y + im[g] * f.y};
    });
  }

  // res = u + b at v; returns the contact error max_k |min(res_k, x_k / w_inv_k)| (contactError's).
  double residual(const ContactRow *rows, const Vec2 *v, const double *xs, double *res, std::size_t n) {
    forEach(n, [&](std::size_t k) { res[k] = normalVelocity(rows[k], v) + rows[k].bias; });
    double e = 0;
    for (std::size_t k = 0; k < n; ++k)
      e = std::max(e, std::fabs(std::min(res[k], xs[k] / static_cast<double>(rows[k].w_inv))));
    return e;
  }
};

NewtonSolver::NewtonSolver() : impl_(std::make_unique<Impl>()) {}
NewtonSolver::~NewtonSolver() = default;
NewtonSolver::NewtonSolver(const NewtonSolver &o) : impl_(std::make_unique<Impl>()), diag_(o.diag_) {}
NewtonSolver &NewtonSolver::operator=(const NewtonSolver &o) {
  if (this != &o) {
    impl_ = std::make_unique<Impl>();
    diag_ = o.diag_;
  }
  return *this;
}
NewtonSolver::NewtonSolver(NewtonSolver &&) noexcept = default;
NewtonSolver &NewtonSolver::operator=(NewtonSolver &&) noexcept = default;

ContactSolveStats NewtonSolver::solve(std::span<ContactRow> rows, const Layout &, std::span<Vec2> v,
                                      std::span<const double> inv_mass, const ContactSolveParams &prm) {
  ContactSolveStats st;
  diag_ = {};
  st.converged = rows.empty();
  if (rows.empty()) return st;
  if (!impl_) impl_ = std::make_unique<Impl>();
  Impl &m = *impl_;
  const std::size_t n = rows.size(), ng = v.size();
  const ContactRow *rp = rows.data();
  Vec2 *vp = v.data();
  const double *im = inv_mass.data();
  m.csr.build(rows, ng);
  m.vf.assign(v.begin(), v.end());
  m.vt.resize(ng);
  m.force.resize(ng);
  for (auto *a : {&m.p, &m.r, &m.pt, &m.target, &m.trial, &m.step}) a->resize(n);
  m.pos.assign(n, -1);
  m.active_factor.rows.clear();
  m.active_factor.ok = false;

  // The stopping threshold (newton.hpp): the largest violation of v_free, and the rounding floor.
  double e0 = 0, scale = 0;
  for (std::size_t k = 0; k < n; ++k) {
    e0 = std::max(e0, -(normalVelocity(rp[k], m.vf.data()) + rp[k].bias));
    scale = std::max(scale, std::fabs(static_cast<double>(rp[k].bias)));
    m.p[k] = std::max(rp[k].p, 0.0);  // warm start
  }
  for (const Vec2 &u : m.vf) scale = std::max({scale, std::fabs(u.x), std::fabs(u.y)});
  const double tau = std::max(prm.error_tolerance > 0 ? prm.error_tolerance : prm.tolerance * e0,
                               kFloor * DBL_EPSILON * scale);
  diag_.threshold = tau;
  double best_error = INFINITY;
  auto noteBest = [&](double err) {
    if (err < best_error) {
      best_error = err;
      m.best = m.p;
    }
  };
  auto budgetLeft = [&] { return st.sweeps < prm.max_sweeps; };

  // --- the active-set iteration from m.p (and v = its velocities), at most `budget` iterations ----
  enum class Outcome { Converged, Rejected, Stalled, Capped };
  auto activeSet = [&](int budget) {
    double last = INFINITY;
    int stall = 0;
    for (int it = 0;; ++it) {
      const double err = m.residual(rp, vp, m.p.data(), m.r.data(), n);
      noteBest(err);
      if (err <= tau) return Outcome::Converged;
      if (it >= budget || !budgetLeft()) return Outcome::Capped;
      stall = err > 0.5 * last ? stall + 1 : 0;
      if (stall >= kStall) return Outcome::Stalled;
      last = err;
      ++st.sweeps;
      ++diag_.newton_iterations;
      // The active set and the iterate with p_I = 0.
      m.active.clear();
      for (std::size_t k = 0; k < n; ++k) {
        const bool in = m.p[k] / static_cast<double>(rp[k].w_inv) > m.r[k];
        m.pos[k] = in ? static_cast<int32_t>(m.active.size()) : -1;
        if (in) m.active.push_back(static_cast<uint32_t>(k));
        m.pt[k] = in ? m.p[k] : 0.0;
      }
      // (W_AA + eps D_A) dp_A = -(u_A + b_A) at pt; the target pt + dp.
      const std::size_t na = m.active.size();
      std::fill(m.target.begin(), m.target.end(), 0.0);
      if (na > 0) {
        Factor &f = m.active_factor;
        if (!(f.ok && f.rows == m.active)) {  // a repeated active set reuses its factor
          f.analyse(m.csr, rp, im, m.active, m.pos);
          ++diag_.analyses;
          ++diag_.factorisations;
          if (!f.factorise([&](std::size_t a) { return kEps * f.diagonal[a]; })) return Outcome::Rejected;
        }
        diag_.active_rows = na;
        m.velocities(rp, im, m.vf.data(), m.pt.data(), m.vt.data());
        m.rhs.resize(static_cast<Eigen::Index>(na));
        for (std::size_t a = 0; a < na; ++a) {
          const ContactRow &r = rp[m.active[a]];
          m.rhs[static_cast<Eigen::Index>(a)] = -(normalVelocity(r, m.vt.data()) + r.bias);
        }
        m.sol = f.ldlt.solve(m.rhs);
        if (f.ldlt.info() != Eigen::Success) return Outcome::Rejected;
        for (std::size_t a = 0; a < na; ++a) m.target[m.active[a]] = m.pt[m.active[a]] + m.sol[static_cast<Eigen::Index>(a)];
      }
      // Armijo along the projection arc max(0, p + alpha (target - p)).
      bool accepted = false;
      double alpha = 1.0;
      for (int h = 0; h <= kHalvings && !accepted; ++h, alpha *= 0.5) {
        double slope = 0, dsum = 0, psum = 0;
        for (std::size_t k = 0; k < n; ++k) {
          m.trial[k] = projectNonNegative(m.p[k] + alpha * (m.target[k] - m.p[k]));
          m.step[k] = m.trial[k] - m.p[k];
          slope += m.r[k] * m.step[k];
          dsum += std::fabs(m.step[k]);
          psum += m.trial[k];
        }
        // f(p + step) - f(p) = r^T step + 1/2 |J^T step|^2_{M^-1}
        forEach(ng, [&](std::size_t g) { m.force[g] = impulseOn(m.csr, rp, static_cast<uint32_t>(g), m.step.data()); });
        double quad = 0;
        for (std::size_t g = 0; g < ng; ++g) quad += im[g] * (m.force[g].x * m.force[g].x + m.force[g].y * m.force[g].y);
        const double df = slope + 0.5 * quad;
        accepted = slope < 0 && df <= kArmijo * slope;
        if (!accepted) {  // a step that solves the rows to the threshold is taken whatever f says
          forEach(ng, [&](std::size_t g) { m.vt[g] = {vp[g].x + im[g] * m.force[g].x, vp[g].y + im[g] * m.force[g].y}; });
          accepted = m.residual(rp, m.vt.data(), m.trial.data(), m.r.data(), n) <= tau;
          if (!accepted)  // r at p again, for the next trial
            forEach(n, [&](std::size_t k) { m.r[k] = normalVelocity(rp[k], vp) + rp[k].bias; });
        }
        if (accepted) {
          m.p.swap(m.trial);
          st.residual = relativeChange(dsum, psum);
        } else {
          ++diag_.backtracks;
        }
      }
      if (!accepted) return Outcome::Rejected;
      m.velocities(rp, im, m.vf.data(), m.p.data(), vp);
    }
  };

  // --- the interior-point fall-back: Mehrotra's predictor-corrector on the monotone LCP ----------
  // s = W x + q - rd, x, s > 0, x s -> 0; each step factorises W + diag(s / x) on all rows.
  auto interiorPoint = [&]() {
    m.all.resize(n);
    m.pos_all.resize(n);
    for (std::size_t k = 0; k < n; ++k) m.all[k] = static_cast<uint32_t>(k), m.pos_all[k] = static_cast<int32_t>(k);
    Factor &f = m.full_factor;
    f.analyse(m.csr, rp, im, m.all, m.pos_all);
    ++diag_.analyses;
    for (auto *a : {&m.x, &m.s, &m.rd, &m.dx, &m.ds, &m.dxa, &m.dsa}) a->resize(n);
    m.rhs_full.resize(static_cast<Eigen::Index>(n));
    const double c = std::max(e0, tau);  // a velocity scale for the start
    for (std::size_t k = 0; k < n; ++k) m.x[k] = m.p[k] + c * static_cast<double>(rp[k].w_inv);
    m.velocities(rp, im, m.vf.data(), m.x.data(), m.vt.data());
    m.residual(rp, m.vt.data(), m.x.data(), m.r.data(), n);
    for (std::size_t k = 0; k < n; ++k) m.s[k] = std::max(m.r[k], 0.0) + c;
    // W d via the velocities of d.
    auto applyW = [&](const std::vector<double> &d, std::vector<double> &out) {
      m.velocities(rp, im, nullptr, d.data(), m.force.data());
      forEach(n, [&](std::size_t k) { out[k] = normalVelocity(rp[k], m.force.data()); });
    };
    auto solveInto = [&](std::vector<double> &out) {
      m.sol = f.ldlt.solve(m.rhs_full);
      for (std::size_t k = 0; k < n; ++k) out[k] = m.sol[static_cast<Eigen::Index>(k)];
      return f.ldlt.info() == Eigen::Success;
    };
    auto toBoundary = [&](const std::vector<double> &ddx, const std::vector<double> &dds) {
      double a = INFINITY;
      for (std::size_t k = 0; k < n; ++k) {
        if (ddx[k] < 0) a = std::min(a, -m.x[k] / ddx[k]);
        if (dds[k] < 0) a = std::min(a, -m.s[k] / dds[k]);
      }
      return a;
    };
    int iterations = 0, short_steps = 0;
    for (double level : kCrossoverLevels) {
      while (true) {
        // r = W x + q at x, its natural-map error, rd = r - s.
        m.velocities(rp, im, m.vf.data(), m.x.data(), m.vt.data());
        const double ex = m.residual(rp, m.vt.data(), m.x.data(), m.r.data(), n);
        if (ex <= level * c) break;
        if (iterations >= kIpmIterations || short_steps >= kShortSteps || !budgetLeft()) return false;
        ++iterations;
        ++st.sweeps;
        ++diag_.ipm_iterations;
        double mu = 0;
        for (std::size_t k = 0; k < n; ++k) {
          m.rd[k] = m.r[k] - m.s[k];
          mu += m.x[k] * m.s[k];
        }
        mu /= static_cast<double>(n);
        ++diag_.factorisations;
        if (!f.factorise([&](std::size_t k) { return m.s[k] / m.x[k] + kEps * f.diagonal[k]; })) return false;
        // Predictor: (W + S/X) dx = -s - rd, ds = W dx + rd.
        for (std::size_t k = 0; k < n; ++k) m.rhs_full[static_cast<Eigen::Index>(k)] = -m.s[k] - m.rd[k];
        if (!solveInto(m.dxa)) return false;
        applyW(m.dxa, m.dsa);
        for (std::size_t k = 0; k < n; ++k) m.dsa[k] += m.rd[k];
        const double aa = std::min(1.0, toBoundary(m.dxa, m.dsa));
        double mu_aff = 0;
        for (std::size_t k = 0; k < n; ++k) mu_aff += (m.x[k] + aa * m.dxa[k]) * (m.s[k] + aa * m.dsa[k]);
        mu_aff /= static_cast<double>(n);
        const double sigma = std::pow(std::max(mu_aff, 0.0) / mu, 3);
        // Corrector: x s + x ds + s dx = sigma mu - dxa dsa.
        for (std::size_t k = 0; k < n; ++k)
          m.rhs_full[static_cast<Eigen::Index>(k)] = (sigma * mu - m.dxa[k] * m.dsa[k]) / m.x[k] - m.s[k] - m.rd[k];
        if (!solveInto(m.dx)) return false;
        applyW(m.dx, m.ds);
        for (std::size_t k = 0; k < n; ++k) m.ds[k] += m.rd[k];
        const double a = std::min(1.0, kToBoundary * toBoundary(m.dx, m.ds));
        for (std::size_t k = 0; k < n; ++k) {
          m.x[k] += a * m.dx[k];
          m.s[k] += a * m.ds[k];
        }
        // Steps that go nowhere: an infeasible problem (x grows along a self-stress), or rounding.
        short_steps = a < kShortStep ? short_steps + 1 : 0;
      }
      // Crossover: the active-set iteration from x.
      m.p = m.x;
      m.velocities(rp, im, m.vf.data(), m.p.data(), vp);
      const Outcome o = activeSet(kPolish);
      if (o == Outcome::Converged) return true;
    }
    return false;
  };

  m.velocities(rp, im, m.vf.data(), m.p.data(), vp);  // warm start
  st.converged = activeSet(kActiveSetIterations) == Outcome::Converged;
  if (!st.converged && budgetLeft()) st.converged = interiorPoint();
  if (!st.converged) {  // the best iterate seen
    m.p = m.best;
    m.velocities(rp, im, m.vf.data(), m.p.data(), vp);
  }
  diag_.error = st.converged ? m.residual(rp, vp, m.p.data(), m.r.data(), n) : best_error;
  st.error = diag_.error;
  for (std::size_t k = 0; k < n; ++k) rows[k].p = m.p[k];
  return st;
}

}  // namespace gg
