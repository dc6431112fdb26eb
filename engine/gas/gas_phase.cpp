// The gas phase [docs/MODEL.md §2-§5, §7]: grid, smoothing, the implicit pressure step, the pressure force.
//
// Grid: nodes_across nodes over the width W, l = W / nodes_across, ny = round(H / l) rows. When H / l
// is not an integer the nodes keep the spacing l and the top row's control volume ends at the top
// wall, l x (H - (ny - 1) l) (paper: 68 mm / 0.35 mm = 194.29 -> 194 rows, the top one 0.45 mm high;
// flip-small: 17 mm -> 49 rows, the top one 0.2 mm): its fields divide by that area, its capacity
// and advection terms use it, so the no-flux face is where the wall is (core/gas_grid.hpp).
//
// Parallel invariants (results are bit-identical for any number of TBB workers):
//  - smooth: grains are counting-sorted (stable) by the row band of their lower-left CIC node, in
//    fixed blocks whose bounds depend only on the grain count. A band of kBandRows base rows writes
//    kBandRows + 1 grid rows, so bands of equal parity never share a node: even bands scatter in
//    parallel, then odd bands. Each node thus sums its grains in a fixed order.
//  - node passes (fields, conductivity, gradient) write only their own node;
//  - the pressure force writes only its own grain;
//  - diagnostics are serial sums in node order.
#include "engine/gas/gas_phase.hpp"

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "core/gas_grid.hpp"
#include "engine/gas/pressure_system.hpp"
#include "solvers/pressure/pressure_solver.hpp"

namespace gg {

namespace {

constexpr int kBandRows = 4;                 // base rows per smoothing band (-)
constexpr std::size_t kSortBlock = 8192;     // grains per counting-sort block (-)
constexpr double kNominalH = 1e-5;           // time step of the values UMFPACK's symbolic pass sees (s)

// Per-node accumulators of the scatter: area, velocity weight, weighted velocity.
struct NodeAcc {
  double a, w, wx, wy;
};

// The grid of the settings, after checking them (throws SceneError): the same checks as a scene's,
// the grid's rows included whether or not `enabled` is set (a GasPhase is the gas switched on).
GasGrid checkedGrid(const GasSettings &s, const CellBox &box) {
  GasSettings on = s;
  on.enabled = true;
  validateGas(on, box);
  return gasGridFor(box, s.nodes_across);
}

}  // namespace

struct GasPhase::Impl {
  GasSettings s;
  GasGrid g;
  std::size_t n = 0;            // nodes
  double inv_l = 0, inv_l2 = 0;
  double rho_lo = 0, rho_hi = 0;  // 3-D bounds of rho_eff (-)
  double d = 0;                 // diameter in kappa (m)
  std::size_t d_count = std::numeric_limits<std::size_t>::max();  // grain count d was computed for

  // Node fields.
  std::vector<NodeAcc> acc;
  std::vector<double> rho2, rho_eff, phi, kappa, ux, uy, K;
  Eigen::VectorXd p, p_new, b;
  Eigen::VectorXd p1, p2;       // p^(n-1), p^(n-2) (Pa): the extrapolated guess; p1 also BDF2's p^(n-1)
  Eigen::VectorXd p_star;       // BDF2: 2 p^n - p^(n-1), p in the explicit terms (Pa)
  int history = 0;              // how many of p1, p2 hold a past pressure (0..2)
  // gas.form = "conservative": phi of the last pressure solve, phi^{n-1} of the next (-); empty
  // before the first solve and after the grain count changed (then phi^{n-1} = phi^n for one step:
  // an inserted grain takes its pore space without compressing the gas, as in the advective form).
  std::vector<double> phi_prev;
  std::vector<double> gx, gy;   // scratch of applyPressureForce: (grad p)_k / rho_eff,k

  // Smoothing bins.
  int nbands = 0;
  std::vector<int> key;              // band of each grain
  std::vector<uint32_t> order;       // grains sorted by band (stable)
  std::vector<std::size_t> offset;   // per (block, band): write cursor
  std::vector<std::size_t> band_begin;

  PressureSystemBuilder system;
  PressureSolver solver;
  PressureSolveStatus last;
  std::vector<double> analysis_values;  // the matrix values analyze() saw (checkpoints)

  Impl(const GasSettings &gs, const CellBox &box)
      : s(gs), g(checkedGrid(gs, box)),
        system(g, {gs.open_left, gs.open_right, gs.open_bottom, gs.open_top}),
        solver(gs) {
    n = static_cast<std::size_t>(g.nx) * g.ny;
    inv_l = 1.0 / g.l;
    inv_l2 = inv_l * inv_l;
    rho_lo = s.cutoff_basis == CutoffBasis::TwoD ? (2.0 / 3.0) * s.rho2_min : s.rho2_min;
    rho_hi = s.rho_max;
    acc.resize(n);
    for (auto *f : {&rho2, &rho_eff, &phi, &kappa, &ux, &uy, &K, &gx, &gy}) f->assign(n, 0.0);
    p = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(n));
    p_new = p;
    b = p;
    if (s.scheme == GasScheme::Bdf2) p_star = p;  // allocated once, not in the first BDF2 step
    nbands = (g.ny - 2) / kBandRows + 1;  // base rows 0 .. ny-2
    band_begin.resize(static_cast<std::size_t>(nbands) + 1);
  }

  void updateDiameter(const Grains &gr, const RankSum &sum = {}) {
    double s1 = 0, s2 = 0, s3 = 0;
    for (double r : gr.radius) {
      const double dd = 2.0 * r;
      s1 += dd;
      s2 += dd * dd;
      s3 += dd * dd * dd;
    }
    std::size_t N = gr.size();
    if (sum) {
      double all[4] = {s1, s2, s3, static_cast<double>(N)};
      sum(all);
      s1 = all[0], s2 = all[1], s3 = all[2], N = static_cast<std::size_t>(all[3]);
    }
    if (N == 0)
      d = 0;
    else if (s.diameter_basis == DiameterBasis::Mean)
      d = s1 / static_cast<double>(N);
    else
      d = s2 > 0 ? s3 / s2 : 0.0;
    d_count = N;
  }

  // Stable counting sort of grain indices by band, in blocks fixed by the grain count.
  void bin(const Grains &gr) {
    const std::size_t N = gr.size();
    const std::size_t nblk = (N + kSortBlock - 1) / kSortBlock;
    const std::size_t nb = static_cast<std::size_t>(nbands);
    key.resize(N);
    order.resize(N);
    offset.assign(nblk * nb, 0);
    const Vec2 *x = gr.x.data();
    const double inv = inv_l;
    const GasGrid grid = g;
    tbb::parallel_for(std::size_t(0), nblk, [&, x, inv, grid](std::size_t blk) {
      std::size_t *cnt = &offset[blk * nb];
      const std::size_t e = std::min(N, (blk + 1) * kSortBlock);
      for (std::size_t i = blk * kSortBlock; i < e; ++i) {
        int j0;
        double fy;
        cicAxis(x[i].y, inv, grid.ny, j0, fy);
        const int k = j0 / kBandRows;
        key[i] = k;
        ++cnt[k];
      }
    });
    std::size_t at = 0;
    for (std::size_t band = 0; band < nb; ++band) {
      band_begin[band] = at;
      for (std::size_t blk = 0; blk < nblk; ++blk) {
        const std::size_t c = offset[blk * nb + band];
        offset[blk * nb + band] = at;
        at += c;
      }
    }
    band_begin[nb] = at;
    tbb::parallel_for(std::size_t(0), nblk, [&](std::size_t blk) {
      std::size_t *cur = &offset[blk * nb];
      const std::size_t e = std::min(N, (blk + 1) * kSortBlock);
      for (std::size_t i = blk * kSortBlock; i < e; ++i) order[cur[key[i]]++] = static_cast<uint32_t>(i);
    });
  }

  void smooth(const Grains &gr, const RankSum &sum = {}) {
    // A rank's share changes size when grains migrate: the diameter is then recomputed every step.
    const std::size_t count_before = d_count;
    if (sum) updateDiameter(gr, sum);
    else if (gr.size() != d_count) updateDiameter(gr);
    if (d_count != count_before) phi_prev.clear();
    bin(gr);
    NodeAcc *A = acc.data();
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n), [=](const tbb::blocked_range<std::size_t> &r) {
      std::fill(A + r.begin(), A + r.end(), NodeAcc{0, 0, 0, 0});
    });
    const bool mass_avg = s.velocity_average == VelocityAverage::Mass;
    const Vec2 *x = gr.x.data(), *v = gr.v.data();
    const double *rad = gr.radius.data(), *im = gr.inv_mass.data();
    const uint32_t *ord = order.data();
    const int nx = g.nx;
    const double inv = inv_l;
    const GasGrid grid = g;
    auto scatterBand = [&, A, x, v, rad, im, ord, nx, inv, grid, mass_avg](int band) {
      const std::size_t b0 = band_begin[band], b1 = band_begin[band + 1];
      for (std::size_t q = b0; q < b1; ++q) {
        const uint32_t i = ord[q];
        const CicStencil st = cicStencil(x[i], grid, inv);
        const double area = std::numbers::pi * rad[i] * rad[i];
        const double w = mass_avg ? 1.0 / im[i] : area;
        const double wvx = w * v[i].x, wvy = w * v[i].y;
        const double s00 = (1 - st.fx) * (1 - st.fy), s10 = st.fx * (1 - st.fy);
        const double s01 = (1 - st.fx) * st.fy, s11 = st.fx * st.fy;
        NodeAcc *n0 = A + static_cast<std::size_t>(st.j0) * nx + st.i0;
        NodeAcc *n1 = n0 + nx;
        auto add = [&](NodeAcc &a, double sw) {
          a.a += sw * area;
          a.w += sw * w;
          a.wx += sw * wvx;
          a.wy += sw * wvy;
        };
        add(n0[0], s00);
        add(n0[1], s10);
        add(n1[0], s01);
        add(n1[1], s11);
      }
    };
    for (int phase = 0; phase < 2; ++phase) {
      const int count = (nbands - phase + 1) / 2;
      tbb::parallel_for(0, count, [&](int t) { scatterBand(phase + 2 * t); });
    }
    static_assert(sizeof(NodeAcc) == 4 * sizeof(double));
    if (sum) sum({reinterpret_cast<double *>(A), 4 * n});
    finaliseFields();
  }

  // rho2 -> rho -> rho_eff, phi, kappa; velocity field.
  void finaliseFields() {
    const double lo = rho_lo, hi = rho_hi;
    // 1 / the node's control area: l^2, the top row's l (H - (ny - 1) l).
    const std::size_t top = static_cast<std::size_t>(g.ny - 1) * static_cast<std::size_t>(g.nx);
    const double il2_inner = inv_l2, il2_top = 1.0 / g.cellArea(g.ny - 1);
    const double k0 = d * d / 180.0;
    const bool mass_avg = s.velocity_average == VelocityAverage::Mass;
    const bool cut_cap = s.cutoff_in_capacity;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n), [&](const tbb::blocked_range<std::size_t> &r) {
      for (std::size_t k = r.begin(); k != r.end(); ++k) {
        const NodeAcc &a = acc[k];
        const double il2 = k < top ? il2_inner : il2_top;
        const double r2 = a.a * il2;
        const double rho = (2.0 / 3.0) * r2;
        const double re = std::clamp(rho, lo, hi);
        rho2[k] = r2;
        rho_eff[k] = re;
        phi[k] = 1.0 - (cut_cap ? re : std::min(rho, hi));
        const double one = 1.0 - re;
        kappa[k] = k0 * one * one * one / (re * re);
        if (mass_avg) {
          ux[k] = a.w > 0 ? a.wx / a.w : 0.0;
          uy[k] = a.w > 0 ? a.wy / a.w : 0.0;
        } else {
          const double inv_rho2_eff = 1.0 / (1.5 * re);  // 2-D fraction after the cutoff
          ux[k] = a.wx * il2 * inv_rho2_eff;
          uy[k] = a.wy * il2 * inv_rho2_eff;
        }
      }
    });
  }

  PressureSolveStatus solvePressure(double h) {
    if (!(h > 0) || !std::isfinite(h)) {
      last = {false, 0, 0, fmt::format("pressure: time step h = {} s is not > 0", h)};
      return last;
    }
    const double p0 = s.p0, inv_mu = 1.0 / s.viscosity;
    const bool lin = s.linearised;
    // BDF2 [docs/MODEL.md §5]: (phi l^2/h)(3/2 p^{n+1} - 2 p^n + 1/2 p^{n-1}) = diffusion at n+1 + the
    // explicit terms. Without p^{n-1} (the first step, or after a non-finite result) the step is
    // backward Euler, whose local error O(h^2) keeps the global order 2. p^{n-1} is p1, which the
    // restart state carries whenever history >= 1 (whatever gas.guess_order), so a resume continues
    // with BDF2 where the uninterrupted run does. The pressure in the explicit parts (the P of the
    // conductivity, the P_c of the source, the advected p) is extrapolated, p* = 2 p^n - p^{n-1}, so
    // that they too are taken at t_{n+1} to O(h^2): the gas alone (frozen grains) is second order.
    // Order of the coupling: phi, kappa and u come from the grains at x^n, v^n (smooth() at the start
    // of the step) and stand in for their values at t_{n+1}, an O(h) lag. With moving grains the
    // local error is thus O(h^2) and the coupled step first order, as with backward Euler: second
    // order would need phi, kappa and u at t_{n+1}, which depend on p^{n+1} through the pressure force
    // (3) and the symplectic Euler step of the grains (itself first order). phi^n serves all three
    // levels of the capacity term (phi changes slowly; it keeps one matrix per step).
    const bool bdf2 = s.scheme == GasScheme::Bdf2 && history >= 1;
    if (bdf2) p_star = 2.0 * p - p1;
    const double *pe = bdf2 ? p_star.data() : p.data();  // p^n, or p* with BDF2
    // K = P kappa / mu. An absolute pressure P <= 0 has no physical meaning (the step was far too
    // large or the state exploded); its conductivity is clamped at 0 so that the matrix stays
    // positive definite, and the step is reported as failed. min is exact in any order.
    const double p_min = tbb::parallel_reduce(
        tbb::blocked_range<std::size_t>(0, n), std::numeric_limits<double>::infinity(),
        [&](const tbb::blocked_range<std::size_t> &r, double lo) {
          for (std::size_t k = r.begin(); k != r.end(); ++k) {
            const double P = lin ? p0 : p0 + pe[k];
            lo = std::min(lo, P);
            K[k] = (P > 0 ? P : 0.0) * kappa[k] * inv_mu;
          }
          return lo;
        },
        [](double a, double c) { return std::min(a, c); });
    // The conservative form [docs/MODEL.md §5]: phi^{n-1} from the last solve, phi^n itself on the
    // first step (no compaction term then).
    const bool cons = s.form == GasForm::Conservative;
    if (cons && phi_prev.size() != n) phi_prev = phi;
    PressureAssemblyInput in{K,
                             phi,
                             ux,
                             uy,
                             {p.data(), n},
                             bdf2 ? std::span<const double>(p1.data(), n) : std::span<const double>{},
                             bdf2 ? std::span<const double>(p_star.data(), n) : std::span<const double>{},
                             p0,
                             h,
                             s.theta,
                             solver.system(),
                             cons ? std::span<const double>(phi_prev) : std::span<const double>{}};
    system.assemble(in, b);
    if (cons) phi_prev = phi;  // same size: no allocation
    setGuess(p_new);
    last = solver.solve(system.matrix(), b, p_new);
    if (!(p_min > 0)) {
      last.ok = false;
      last.message = fmt::format("pressure: absolute pressure {} <= 0 (min {:.4g} Pa) at t_n; conductivity "
                                 "clamped at 0 there. {}",
                                 bdf2 ? "P* = P0 + 2p^n - p^(n-1)" : "P^n", p_min, last.message);
    }
    // Accept any finite result: a failed factorisation left the guess, a non-converged CG its last
    // iterate; the status says which. A non-finite result is never propagated.
    if (p_new.allFinite()) {
      p2.swap(p1);  // p1, p2 <- p^n, p^(n-1); no copies
      p1.swap(p);
      p.swap(p_new);
      history = std::min(history + 1, 2);
    } else {
      if (last.ok) last = {false, last.iterations, last.residual, "pressure: non-finite result, p^n kept"};
      history = 0;
    }
    return last;
  }

  // Extrapolation in time of the pressures so far, of the order the scene asks for and the history
  // allows. The direct solvers ignore it.
  void setGuess(Eigen::VectorXd &x) const {
    const int guess = std::min(s.guess_order, history);
    if (guess >= 2)
      x = 3.0 * (p - p1) + p2;
    else if (guess == 1)
      x = 2.0 * p - p1;
    else
      x = p;  // same size: no allocation
  }

  void applyPressureForce(Grains &gr, double h) {
    const int nx = g.nx, ny = g.ny;
    const double inv2l = 0.5 * inv_l;
    const bool oL = s.open_left, oR = s.open_right, oB = s.open_bottom, oT = s.open_top;
    const double *pp = p.data();
    const double ghost_top = g.openTopGhost();  // open top wall: p = 0 on its face (core/gas_grid.hpp)
    // (grad p)_k / rho_eff,k by central differences; ghost = p_c (closed wall) or -p_c (open wall).
    tbb::parallel_for(tbb::blocked_range<int>(0, ny), [&](const tbb::blocked_range<int> &rows) {
      for (int j = rows.begin(); j != rows.end(); ++j)
        for (int i = 0; i < nx; ++i) {
          const int c = j * nx + i;
          const double pc = pp[c];
          const double pW = i > 0 ? pp[c - 1] : (oL ? -pc : pc);
          const double pE = i < nx - 1 ? pp[c + 1] : (oR ? -pc : pc);
          const double pS = j > 0 ? pp[c - nx] : (oB ? -pc : pc);
          const double pN = j < ny - 1 ? pp[c + nx] : (oT ? ghost_top * pc : pc);
          const double ir = 1.0 / rho_eff[c];
          gx[c] = (pE - pW) * inv2l * ir;
          gy[c] = (pN - pS) * inv2l * ir;
        }
    });
    Vec2 *v = gr.v.data();
    const Vec2 *x = gr.x.data();
    const double *rad = gr.radius.data(), *im = gr.inv_mass.data();
    const double *GX = gx.data(), *GY = gy.data();
    const GasGrid grid = g;
    const double inv = inv_l;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, gr.size()), [=](const tbb::blocked_range<std::size_t> &r) {
      for (std::size_t i = r.begin(); i != r.end(); ++i) {
        const CicStencil st = cicStencil(x[i], grid, inv);
        const std::size_t c = static_cast<std::size_t>(st.j0) * nx + st.i0;
        const double s00 = (1 - st.fx) * (1 - st.fy), s10 = st.fx * (1 - st.fy);
        const double s01 = (1 - st.fx) * st.fy, s11 = st.fx * st.fy;
        const double fx = s00 * GX[c] + s10 * GX[c + 1] + s01 * GX[c + nx] + s11 * GX[c + nx + 1];
        const double fy = s00 * GY[c] + s10 * GY[c + 1] + s01 * GY[c + nx] + s11 * GY[c + nx + 1];
        // dv = h F_P / m with F_P = -V_i sum_k s_ik (grad p)_k / rho_eff,k.
        const double a = -h * Grains::sphereVolume(rad[i]) * im[i];
        v[i].x += a * fx;
        v[i].y += a * fy;
      }
    });
  }

  double rowMean(int j) const {
    double sum = 0;
    for (int i = 0; i < g.nx; ++i) sum += p[static_cast<Eigen::Index>(j) * g.nx + i];
    return sum / g.nx;
  }
};

GasPhase::GasPhase(const GasSettings &settings, const CellBox &box, const Grains &grains)
    : impl_(std::make_unique<Impl>(settings, box)) {
  Impl &m = *impl_;
  m.smooth(grains);
  // Symbolic analysis once, on the pattern with representative values (UMFPACK's symbolic pass
  // looks at them; CHOLMOD's does not).
  for (std::size_t k = 0; k < m.n; ++k) m.K[k] = m.s.p0 * m.kappa[k] / m.s.viscosity;
  PressureAssemblyInput in{m.K,  m.phi, m.ux, m.uy, {m.p.data(), m.n}, {}, {}, m.s.p0, kNominalH, m.s.theta,
                           m.solver.system(), {}};
  m.system.assemble(in, m.b);
  const PressureMatrix &A = m.system.matrix();
  m.analysis_values.assign(A.valuePtr(), A.valuePtr() + A.nonZeros());
  m.solver.analyze(A);
}
GasPhase::~GasPhase() = default;
GasPhase::GasPhase(GasPhase &&) noexcept = default;
GasPhase &GasPhase::operator=(GasPhase &&) noexcept = default;

void GasPhase::smooth(const Grains &grains) { impl_->smooth(grains); }
void GasPhase::smooth(const Grains &grains, const RankSum &sum) { impl_->smooth(grains, sum); }
PressureSolveStatus GasPhase::solvePressure(double h) { return impl_->solvePressure(h); }
// const in the interface (it changes grains, not the gas state); writes only the gradient scratch.
void GasPhase::applyPressureForce(Grains &grains, double h) const { impl_->applyPressureForce(grains, h); }

const GasGrid &GasPhase::grid() const { return impl_->g; }
std::span<const double> GasPhase::rho2() const { return impl_->rho2; }
std::span<const double> GasPhase::pressure() const { return {impl_->p.data(), impl_->n}; }
std::span<const double> GasPhase::ux() const { return impl_->ux; }
std::span<const double> GasPhase::uy() const { return impl_->uy; }
std::span<double> GasPhase::pressureMutable() { return {impl_->p.data(), impl_->n}; }
std::span<const double> GasPhase::rhoEff() const { return impl_->rho_eff; }
std::span<const double> GasPhase::phi() const { return impl_->phi; }
std::span<const double> GasPhase::kappa() const { return impl_->kappa; }
double GasPhase::diameter() const { return impl_->d; }
const PressureSolveStatus &GasPhase::lastSolveStatus() const { return impl_->last; }
double GasPhase::pBottom() const { return impl_->rowMean(0); }
double GasPhase::pTop() const { return impl_->rowMean(impl_->g.ny - 1); }
double GasPhase::gasMass() const {
  const Impl &m = *impl_;
  // Row by row, each times its control area (the top row's is smaller or larger than l^2).
  double total = 0;
  for (int j = 0; j < m.g.ny; ++j) {
    double sum = 0;
    for (int i = 0; i < m.g.nx; ++i) {
      const std::size_t k = static_cast<std::size_t>(j) * m.g.nx + i;
      sum += m.phi[k] * (m.s.p0 + m.p[static_cast<Eigen::Index>(k)]);
    }
    total += sum * m.g.cellArea(j);
  }
  return total;
}

GasRestartState GasPhase::restartState() const {
  const Impl &m = *impl_;
  PressureSolver::State ps = m.solver.state();
  const auto values = [&](const Eigen::VectorXd &v, int needed) {
    return m.history >= needed ? std::vector<double>(v.data(), v.data() + v.size()) : std::vector<double>{};
  };
  return {m.d,           static_cast<uint64_t>(m.d_count), m.analysis_values, ps.solves, std::move(ps.factor_values),
          values(m.p1, 1), values(m.p2, 2),  m.phi_prev};
}

void GasPhase::restore(const GasRestartState &st, const Grains &grains) {
  Impl &m = *impl_;
  PressureMatrix &A = m.system.matrix();
  if (st.analysis_values.size() != static_cast<std::size_t>(A.nonZeros()))
    throw std::runtime_error(fmt::format("gas restart state: {} matrix values for a pattern of {}",
                                         st.analysis_values.size(), A.nonZeros()));
  std::copy(st.analysis_values.begin(), st.analysis_values.end(), A.valuePtr());
  m.analysis_values = st.analysis_values;
  m.solver.analyze(A);
  if (!m.solver.restore(A, {st.solver_solves, st.factor_values}))
    throw std::runtime_error("gas restart state: the pressure solver state does not fit this solver");
  m.d = st.diameter;
  m.d_count = static_cast<std::size_t>(st.diameter_count);
  for (const auto *v : {&st.p_prev1, &st.p_prev2})
    if (!v->empty() && v->size() != m.n)
      throw std::runtime_error(fmt::format("gas restart state: a previous pressure of {} values for {} nodes", v->size(), m.n));
  if (!st.p_prev2.empty() && st.p_prev1.empty())
    throw std::runtime_error("gas restart state: p^(n-2) without p^(n-1)");
  m.history = st.p_prev2.empty() ? (st.p_prev1.empty() ? 0 : 1) : 2;
  if (m.history >= 1) m.p1 = Eigen::Map<const Eigen::VectorXd>(st.p_prev1.data(), static_cast<Eigen::Index>(m.n));
  if (m.history >= 2) m.p2 = Eigen::Map<const Eigen::VectorXd>(st.p_prev2.data(), static_cast<Eigen::Index>(m.n));
  if (!st.phi_prev.empty() && st.phi_prev.size() != m.n)
    throw std::runtime_error(fmt::format("gas restart state: phi^(n-1) of {} values for {} nodes", st.phi_prev.size(), m.n));
  m.smooth(grains);  // A's values are rewritten by the next assemble
  m.phi_prev = st.phi_prev;  // after smooth(), which drops it when a rank's share changes the count
}

}  // namespace gg
