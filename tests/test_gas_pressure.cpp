// Gas phase, pressure step [docs/MODEL.md §5, §10]: decay of cosine modes at the analytic rate with first
// order in h, open walls, gas-mass conservation with frozen grains, uniform fields stay uniform, the
// four solvers agree, large steps stay bounded, solver failures are reported.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <numeric>
#include <random>
#include <vector>

#include "engine/gas/gas_phase.hpp"
#include "solvers/pressure/petsc_solver.hpp"
#include "engine/world.hpp"
#include "solvers/pressure/pressure_solver.hpp"
#include "tests/test_gas_support.hpp"

namespace gg {
namespace {

using testing_support::amplitude;
using testing_support::gasSettings;
using testing_support::ModeSetup;
using testing_support::nodeLattice;
using testing_support::relDiff;

// A packing in the upper part of the cell above an air gap (random positions, ~0.8 solid fraction),
// so that kappa jumps by ~70x across the interface as in the flipped column.
Grains gapPacking(const CellBox &box, double gap, uint64_t seed, double speed = 0.0) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double r = 70e-6;
  const double area = box.width * (box.height - gap);
  const auto n = static_cast<std::size_t>(0.8 * area / (std::numbers::pi * r * r));
  Grains g;
  for (std::size_t k = 0; k < n; ++k) {
    const double rr = r * (0.9 + 0.2 * u(rng));
    g.add({rr + (box.width - 2 * rr) * u(rng), gap + rr + (box.height - gap - 2 * rr) * u(rng)}, rr,
          {speed * (u(rng) - 0.5), -speed * u(rng)});
  }
  return g;
}

void randomPressure(GasPhase &gas, uint64_t seed, double amplitude) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (double &p : gas.pressureMutable()) p = amplitude * u(rng);
}

double maxAbs(std::span<const double> p) {
  double m = 0;
  for (double v : p) m = std::max(m, std::abs(v));
  return m;
}

// Runs the x-mode cos(k x), k = 2 pi / W (Neumann walls: an exact discrete eigenvector), to time T
// with n steps; returns the measured decay rate -ln(A(T)/A(0)) / T.
struct DecayResult {
  double rate;          // measured (1/s)
  double per_step_err;  // max over steps of |A_{n+1}/A_n / g - 1|, g the discrete amplification
  double D, k, lambda_d;
};
DecayResult runXMode(int nsteps, double T, double theta, bool linearised, double amp = 1.0) {
  ModeSetup m(64, 4);
  GasSettings s = gasSettings(m.nx);
  s.theta = theta;
  s.linearised = linearised;
  GasPhase gas(s, m.box, m.grains);
  const double W = m.box.width, k = 2 * std::numbers::pi / W;
  std::vector<double> mode(static_cast<std::size_t>(m.nx) * m.ny);
  for (int j = 0; j < m.ny; ++j)
    for (int i = 0; i < m.nx; ++i) mode[static_cast<std::size_t>(j) * m.nx + i] = std::cos(k * (i + 0.5) * m.l);
  auto p = gas.pressureMutable();
  for (std::size_t c = 0; c < mode.size(); ++c) p[c] = amp * mode[c];
  DecayResult r;
  r.D = ModeSetup::diffusivity(gas, s);
  r.k = k;
  r.lambda_d = 4.0 / (m.l * m.l) * std::pow(std::sin(k * m.l / 2), 2);
  const double h = T / nsteps, x = h * r.D * r.lambda_d;
  const double g = (1 - (1 - theta) * x) / (1 + theta * x);
  double a = amplitude(gas.pressure(), mode);
  const double a0 = a;
  r.per_step_err = 0;
  for (int n = 0; n < nsteps; ++n) {
    const PressureSolveStatus st = gas.solvePressure(h);
    EXPECT_TRUE(st.ok) << st.message;
    const double an = amplitude(gas.pressure(), mode);
    r.per_step_err = std::max(r.per_step_err, std::abs(an / a / g - 1));
    a = an;
  }
  r.rate = -std::log(a / a0) / T;
  return r;
}

TEST(GasPressure, CosineModeDecaysAtTheAnalyticRate) {
  // D = P0 kappa / (phi mu) ~ 3.7 m^2/s for d = 0.34 mm, rho = 0.5; k = 2 pi / 22.4 mm: D k^2 ~ 2.9e5
  // 1/s. Decay over one e-folding time T = 1 / (D k^2) with n = 40 ... 640 steps.
  const double T0 = [] {
    const DecayResult probe = runXMode(1, 1e-9, 1.0, true);
    return 1.0 / (probe.D * probe.k * probe.k);
  }();
  std::vector<double> err;
  double analytic_err_fine = 0;
  for (int n : {40, 80, 160, 320, 640}) {
    const DecayResult r = runXMode(n, T0, 1.0, true);
    const double semi = r.D * r.lambda_d, analytic = r.D * r.k * r.k;
    // The mode is an exact eigenvector of the assembled operator: each step multiplies it by
    // 1/(1 + h D lambda_d) up to the direct solver's round-off (1e-10 covers ~1e-13 per step with
    // margin; a wrong face conductivity or capacity fails by >1e-3).
    EXPECT_LT(r.per_step_err, 1e-10) << "n = " << n;
    err.push_back(std::abs(r.rate - semi) / semi);
    analytic_err_fine = std::abs(r.rate - analytic) / analytic;
    std::printf("  n = %4d h = %.3e s: rate %.6e 1/s, D k^2 = %.6e, D lambda_d = %.6e, err vs analytic %.3e, "
                "vs semi-discrete %.3e\n",
                n, T0 / n, r.rate, analytic, semi, analytic_err_fine, err.back());
  }
  // At the finest h the rate is within 1 % of exp(-D k^2 t) (temporal error ~ h D k^2 / 2 = 0.08 %,
  // spatial (k l)^2 / 12 = 0.08 %).
  EXPECT_LT(analytic_err_fine, 0.01);
  // Backward Euler is first order: halving h halves the temporal error (order in [0.9, 1.1]).
  for (std::size_t q = 1; q < err.size(); ++q) {
    const double order = std::log2(err[q - 1] / err[q]);
    std::printf("  observed order in h: %.4f\n", order);
    EXPECT_NEAR(order, 1.0, 0.1);
  }
}

TEST(GasPressure, ThetaSchemeAmplification) {
  // theta = 0.6: the mode is multiplied by (1 - 0.4 x) / (1 + 0.6 x) per step, x = h D lambda_d.
  const DecayResult r = runXMode(20, 1e-5, 0.6, true);
  EXPECT_LT(r.per_step_err, 1e-10);
}

TEST(GasPressure, NonlinearConductivityIsAFirstOrderCorrection) {
  // With K = (P0 + p) kappa / mu and |p| = 1 Pa the rate moves by ~|p| / P0 = 1e-5 relative at most.
  const double T = 3e-6;
  const DecayResult lin = runXMode(40, T, 1.0, true), nl = runXMode(40, T, 1.0, false);
  EXPECT_LT(std::abs(nl.rate / lin.rate - 1), 3e-5);
  EXPECT_GT(std::abs(nl.rate / lin.rate - 1), 0.0);  // and it is really used
}

TEST(GasPressure, OpenTopWallModeDecays) {
  // Closed bottom, open top (p = 0 on the top face): cos(k y) with k = pi / (2 H) is an exact discrete
  // eigenvector (ghost -p_c). Per-step factor 1/(1 + h D lambda_d) to round-off.
  ModeSetup m(4, 32);
  GasSettings s = gasSettings(m.nx);
  s.open_top = true;
  s.linearised = true;
  GasPhase gas(s, m.box, m.grains);
  const double H = m.box.height, k = std::numbers::pi / (2 * H);
  std::vector<double> mode(static_cast<std::size_t>(m.nx) * m.ny);
  for (int j = 0; j < m.ny; ++j)
    for (int i = 0; i < m.nx; ++i) mode[static_cast<std::size_t>(j) * m.nx + i] = std::cos(k * (j + 0.5) * m.l);
  auto p = gas.pressureMutable();
  for (std::size_t c = 0; c < mode.size(); ++c) p[c] = 100 * mode[c];
  const double D = ModeSetup::diffusivity(gas, s);
  const double lambda_d = 4.0 / (m.l * m.l) * std::pow(std::sin(k * m.l / 2), 2);
  const double h = 1e-5, g = 1 / (1 + h * D * lambda_d);
  double a = amplitude(gas.pressure(), mode);
  for (int n = 0; n < 10; ++n) {
    ASSERT_TRUE(gas.solvePressure(h).ok);
    const double an = amplitude(gas.pressure(), mode);
    EXPECT_NEAR(an / a / g, 1.0, 1e-10);  // the Neumann ghost instead would give factor 1 for k = 0
    a = an;
  }
}

// Every pressure solver of this build (petsc where PETSc was found).
const std::vector<PressureSolverKind> kAllSolvers = [] {
  std::vector<PressureSolverKind> k = {PressureSolverKind::Cholmod, PressureSolverKind::Umfpack, PressureSolverKind::Cg,
                                       PressureSolverKind::CgLagged};
  if (petscAvailable()) k.push_back(PressureSolverKind::Petsc);
  return k;
}();
bool iterative(PressureSolverKind k) {
  return k == PressureSolverKind::Cg || k == PressureSolverKind::CgLagged || k == PressureSolverKind::Petsc;
}

// Moving grains (no contacts: x += h v; ~0.8 solid fraction above a 4 mm gap, speeds up to 0.2 m/s,
// 200 steps of 1e-5 s = at most 0.4 mm of travel, more than a grid spacing): with the conservative
// form the discrete mass sum_c area_c phi_c^n P_c^{n+1} changes only by h sum_c r_c, r the solver
// residual (pressure_system.hpp), and P0 sum_c area_c phi_c is constant because the weights of every
// grain sum to 1; so its drift is the frozen case's (below). The advective form (1) drifts by its
// discretisation error, O(p/P0) times the mismatch of its -P div u against the change of phi.
TEST(GasPressure, ConservativeFormKeepsTheGasMassWithMovingGrains) {
  const CellBox box{0.014, 0.017};
  for (PressureSolverKind kind : {PressureSolverKind::CgLagged, PressureSolverKind::Cholmod}) {
    double drift[2] = {0, 0};
    for (GasForm form : {GasForm::Advective, GasForm::Conservative}) {
      Grains g = gapPacking(box, 4e-3, 3, 0.2);
      GasSettings gs = gasSettings(40, kind);
      gs.form = form;
      GasPhase gas(gs, box, g);
      randomPressure(gas, 5, 200.0);
      const double m0 = gas.gasMass();
      double worst = 0;
      for (int n = 0; n < 200; ++n) {
        gas.smooth(g);
        ASSERT_TRUE(gas.solvePressure(1e-5).ok) << gas.lastSolveStatus().message;
        worst = std::max(worst, std::abs(gas.gasMass() - m0) / m0);
        for (std::size_t i = 0; i < g.size(); ++i) {
          g.x[i].x += 1e-5 * g.v[i].x;
          g.x[i].y += 1e-5 * g.v[i].y;
        }
      }
      drift[form == GasForm::Conservative] = worst;
    }
    std::printf("  %-9s largest relative gas mass drift over 200 steps: advective %.3e, conservative %.3e\n",
                pressureSolverName(kind), drift[0], drift[1]);
    // The frozen case's bound for the solver residual (5e-9 of sum phi |p| dA, which is ~1e-3 of the
    // P0-dominated mass here: ~5e-12), with a factor 4 for the 4x more steps: 2e-11.
    EXPECT_LT(drift[1], 2e-11) << pressureSolverName(kind);
  }
}

TEST(GasPressure, GasMassConservedWithFrozenGrains) {
  // Frozen grains (v = 0, no smoothing update): sum_c phi_c l^2 (p^{n+1} - p^n) = h sum_c r_c, r the
  // solver residual, because the closed-wall diffusion operator has zero column sums.
  const CellBox box{0.014, 0.017};
  const Grains g = gapPacking(box, 4e-3, 3);
  for (PressureSolverKind kind : kAllSolvers) {
    GasPhase gas(gasSettings(40, kind), box, g);
    randomPressure(gas, 5, 200.0);
    const double m0 = gas.gasMass();
    double dev0 = 0, abs0 = 0;
    const GasGrid &grid = gas.grid();  // phi p times each node's control area (the top row's l h_top)
    auto area = [&](std::size_t c) { return grid.cellArea(static_cast<int>(c / static_cast<std::size_t>(grid.nx))); };
    for (std::size_t c = 0; c < gas.pressure().size(); ++c) {
      dev0 += gas.phi()[c] * gas.pressure()[c] * area(c);
      abs0 += gas.phi()[c] * std::abs(gas.pressure()[c]) * area(c);
    }
    for (int n = 0; n < 50; ++n) ASSERT_TRUE(gas.solvePressure(1e-5).ok) << gas.lastSolveStatus().message;
    double dev = 0;
    for (std::size_t c = 0; c < gas.pressure().size(); ++c) dev += gas.phi()[c] * gas.pressure()[c] * area(c);
    const double drift = std::abs(gas.gasMass() - m0) / m0;
    const double dev_drift = std::abs(dev - dev0) / abs0;
    std::printf("  %-9s gas mass drift %.3e, deviation-part drift %.3e (of sum phi|p| dA)\n",
                pressureSolverName(kind), drift, dev_drift);
    // Required: 1e-9 relative of the gas mass (P0-dominated).
    EXPECT_LT(drift, 1e-9);
    // Stronger: the deviation part alone, relative to its own size. Direct solvers: round-off (~1e-14
    // per step, 50 steps). CG stops at |r| < 1e-10 |b|; the mass error per step is bounded by
    // h sqrt(N) |r| ~ 1e-10 sqrt(N) |phi l^2 p| ~ 1e-10 of sum phi |p| l^2, 50 steps -> 5e-9.
    EXPECT_LT(dev_drift, iterative(kind) ? 5e-9 : 1e-11);
  }
}

TEST(GasPressure, UniformFieldsStayUniform) {
  // Uniform grains at rest and uniform p: no gradient, no flow, no source: p^{n+1} = p^n and no
  // force. The direct solvers reproduce p to round-off (1e-12 relative); CG sees b = A p^n with the
  // exact answer as its guess, so it stops at once.
  ModeSetup m(20, 24);
  for (PressureSolverKind kind : kAllSolvers) {
    GasPhase gas(gasSettings(m.nx, kind), m.box, m.grains);
    for (double &p : gas.pressureMutable()) p = 50.0;
    for (int n = 0; n < 10; ++n) ASSERT_TRUE(gas.solvePressure(1e-5).ok);
    for (double p : gas.pressure()) ASSERT_NEAR(p, 50.0, 50.0 * 1e-12) << pressureSolverName(kind);
    for (double u : gas.ux()) ASSERT_EQ(u, 0.0);
    Grains g = m.grains;
    gas.applyPressureForce(g, 1e-5);
    for (const Vec2 &v : g.v) {
      // grad p is a difference of values equal to ~1e-12: F = V |grad p| / rho_eff, dv ~ 1e-14 m/s.
      ASSERT_NEAR(v.x, 0.0, 1e-12);
      ASSERT_NEAR(v.y, 0.0, 1e-12);
    }
  }
}

TEST(GasPressure, SolversAgreeOnOneStep) {
  // Frozen grains over an air gap (kappa contrast ~70), random p: one step of each solver against
  // CHOLMOD simplicial. No grain motion, so the advection terms (explicit in the symmetric solvers,
  // implicit upwind in UMFPACK) vanish and all solve the same system. The system's condition number
  // is ~1e4 (air-gap diffusion vs capacity), so CG's residual tolerance is set to 1e-13 for an error
  // well below 1e-8; direct solvers agree to ~1e-14.
  const CellBox box{0.014, 0.017};
  const Grains g = gapPacking(box, 4e-3, 9);
  auto stepWith = [&](PressureSolverKind kind, bool supernodal, bool parallel_solve = true) {
    GasSettings s = gasSettings(40, kind);
    s.supernodal = supernodal;
    s.parallel_solve = parallel_solve;
    s.tolerance = 1e-13;
    GasPhase gas(s, box, g);
    randomPressure(gas, 21, 300.0);
    const PressureSolveStatus st = gas.solvePressure(1e-5);
    EXPECT_TRUE(st.ok) << st.message;
    return std::vector<double>(gas.pressure().begin(), gas.pressure().end());
  };
  const std::vector<double> ref = stepWith(PressureSolverKind::Cholmod, false);
  struct Case {
    PressureSolverKind kind;
    bool supernodal, parallel_solve;
    const char *name;
  };
  std::vector<Case> cases = {Case{PressureSolverKind::Cholmod, false, false, "cholmod-serial-solve"},
                             Case{PressureSolverKind::Cholmod, true, true, "cholmod-supernodal"},
                             Case{PressureSolverKind::Umfpack, false, true, "umfpack"}, Case{PressureSolverKind::Cg, false, true, "cg"},
                             Case{PressureSolverKind::CgLagged, false, true, "cg-lagged"},
                             Case{PressureSolverKind::CgLagged, false, false, "cg-lagged-serial"}};
  if (petscAvailable()) cases.push_back(Case{PressureSolverKind::Petsc, false, true, "petsc"});
  for (Case c : cases) {
    const double d = relDiff(stepWith(c.kind, c.supernodal, c.parallel_solve), ref);
    std::printf("  %-18s |p - p_cholmod| / |p_cholmod| = %.3e\n", c.name, d);
    EXPECT_LT(d, 1e-8) << c.name;
  }
}

TEST(GasPressure, SymmetricSolversAgreeWithMovingGrains) {
  // Moving grains (advection and the -P div u source active): CHOLMOD, CG and CG-lagged solve the
  // same symmetric system; 1e-8 relative as above. Several steps so that cg-lagged really uses a
  // stale factor (lag 10: steps 2..5 reuse step 1's).
  const CellBox box{0.014, 0.017};
  Grains g = gapPacking(box, 4e-3, 13, 0.05);
  auto run = [&](PressureSolverKind kind) {
    GasSettings s = gasSettings(40, kind);
    s.tolerance = 1e-13;
    GasPhase gas(s, box, g);
    for (int n = 0; n < 5; ++n) {
      const PressureSolveStatus st = gas.solvePressure(1e-5);
      EXPECT_TRUE(st.ok) << st.message;
    }
    return std::vector<double>(gas.pressure().begin(), gas.pressure().end());
  };
  const std::vector<double> ref = run(PressureSolverKind::Cholmod);
  EXPECT_GT(maxAbs(ref), 1.0);  // the source term really made pressure
  for (PressureSolverKind kind : {PressureSolverKind::Cg, PressureSolverKind::CgLagged}) {
    const double d = relDiff(run(kind), ref);
    std::printf("  %-9s with moving grains: rel. diff %.3e\n", pressureSolverName(kind), d);
    EXPECT_LT(d, 1e-8);
  }
}

// The extrapolated initial guess (gas.guess_order) only changes where CG starts: the converged
// pressures agree to the solver tolerance, and on smoothly moving grains (each step advanced by h v
// and re-smoothed, as in BM_PressureStep) starting closer takes fewer iterations.
TEST(GasPressure, ExtrapolatedGuessChangesIterationsNotTheResult) {
  const CellBox box{0.014, 0.017};
  const double h = 1e-5;
  struct Run { std::vector<double> p; int iterations = 0; };
  auto run = [&](int order) {
    Grains g = gapPacking(box, 4e-3, 13, 0.05);
    GasSettings s = gasSettings(40, PressureSolverKind::CgLagged);
    s.tolerance = 1e-12;
    s.guess_order = order;
    GasPhase gas(s, box, g);
    Run r;
    for (int n = 0; n < 30; ++n) {
      for (std::size_t i = 0; i < g.size(); ++i) g.x[i] += h * g.v[i];
      gas.smooth(g);
      const PressureSolveStatus st = gas.solvePressure(h);
      EXPECT_TRUE(st.ok) << st.message;
      if (n >= 3) r.iterations += st.iterations;  // from the step where order 2 has its history
    }
    r.p.assign(gas.pressure().begin(), gas.pressure().end());
    return r;
  };
  const Run r0 = run(0), r1 = run(1), r2 = run(2);
  std::printf("  cg-lagged iterations over steps 4-30 by guess order: 0: %d, 1: %d, 2: %d; rel. diff of p "
              "from order 0: %.2e, %.2e\n", r0.iterations, r1.iterations, r2.iterations, relDiff(r1.p, r0.p),
              relDiff(r2.p, r0.p));
  EXPECT_GT(maxAbs(r0.p), 1.0);
  EXPECT_LT(relDiff(r1.p, r0.p), 1e-9);  // tolerance 1e-12 on the residual, conditioning ~1e3 at most
  EXPECT_LT(relDiff(r2.p, r0.p), 1e-9);
  EXPECT_LT(r1.iterations, r0.iterations);
  EXPECT_LT(r2.iterations, r0.iterations);
}

// gas.refresh_iterations: a solve that needs more than N iterations makes the next one refactorise,
// so that solve starts from an exact factor of its own matrix (1 or 2 iterations at round-off); the
// count-based refresh is pushed out of reach (lag 1000). The pressures agree with the run without it
// to the solver tolerance.
TEST(GasPressure, IterationTriggeredRefreshRenewsTheLaggedFactor) {
  const CellBox box{0.014, 0.017};
  const double h = 1e-5;
  const int limit = 3;
  struct Run { std::vector<double> p; std::vector<int> iterations; };
  auto run = [&](int refresh) {
    Grains g = gapPacking(box, 4e-3, 13, 0.05);
    GasSettings s = gasSettings(40, PressureSolverKind::CgLagged);
    s.tolerance = 1e-12;
    s.lag = 1000;
    s.refresh_iterations = refresh;
    GasPhase gas(s, box, g);
    Run r;
    for (int n = 0; n < 40; ++n) {
      for (std::size_t i = 0; i < g.size(); ++i) g.x[i] += 5.0 * h * g.v[i];  // the matrix ages faster
      gas.smooth(g);
      const PressureSolveStatus st = gas.solvePressure(h);
      EXPECT_TRUE(st.ok) << st.message;
      r.iterations.push_back(st.iterations);
    }
    r.p.assign(gas.pressure().begin(), gas.pressure().end());
    return r;
  };
  const Run off = run(0), on = run(limit);
  auto total = [](const std::vector<int> &v) { return std::accumulate(v.begin(), v.end(), 0); };
  const int over_off = static_cast<int>(std::count_if(off.iterations.begin(), off.iterations.end(),
                                                      [&](int it) { return it > limit; }));
  std::printf("  cg-lagged, lag 1000, 40 steps: iterations %d without refresh (%d solves > %d), %d with "
              "refresh_iterations = %d; rel. diff of p %.2e\n", total(off.iterations), over_off, limit,
              total(on.iterations), limit, relDiff(on.p, off.p));
  EXPECT_GT(over_off, 0);  // the stale factor really slows CG down, so the refresh is exercised
  for (std::size_t n = 0; n + 1 < on.iterations.size(); ++n)
    if (on.iterations[n] > limit) {
      EXPECT_LE(on.iterations[n + 1], 2) << "solve " << n + 1;
    }
  EXPECT_LT(total(on.iterations), total(off.iterations));
  EXPECT_LT(relDiff(on.p, off.p), 1e-9);  // as for the guess orders above
}

// The discrete equation of docs/MODEL.md §5 written row by row, independently of the column-wise assembly:
// returns max_c |residual_c| / max_c |capacity term scale|, for p^n -> p^{n+1}.
double stepResidual(const GasPhase &gas, const GasSettings &s, const std::vector<double> &pn,
                    std::span<const double> p1, double h, bool implicit_upwind) {
  const GasGrid &g = gas.grid();
  const int nx = g.nx, ny = g.ny;
  const double l = g.l, th = s.theta;
  auto K = [&](int c) { return (s.linearised ? s.p0 : s.p0 + pn[c]) * gas.kappa()[c] / s.viscosity; };
  auto harm = [](double a, double b) { return 2 * a * b / (a + b); };
  const bool open[4] = {s.open_bottom, s.open_left, s.open_right, s.open_top};  // S, W, E, N
  double worst = 0, scale = 0;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const int c = j * nx + i;
      const int di[4] = {0, -1, 1, 0}, dj[4] = {-1, 0, 0, 1};
      const double phic = gas.phi()[c], uxc = gas.ux()[c], uyc = gas.uy()[c];
      double flux1 = 0, flux0 = 0, div = 0;
      double ghost1[4], ghost0[4];
      for (int f = 0; f < 4; ++f) {
        const int ii = i + di[f], jj = j + dj[f];
        const bool inside = ii >= 0 && ii < nx && jj >= 0 && jj < ny;
        if (inside) {
          const int nb = jj * nx + ii;
          const double Kf = harm(K(c), K(nb));
          flux1 += Kf * (p1[nb] - p1[c]);
          flux0 += Kf * (pn[nb] - pn[c]);
          ghost1[f] = p1[nb];
          ghost0[f] = pn[nb];
          const double un = f == 0 || f == 3 ? 0.5 * (uyc + gas.uy()[nb]) : 0.5 * (uxc + gas.ux()[nb]);
          div += (f == 0 || f == 1 ? -un : un) * l;
        } else {
          // The node's distance to the wall face: l/2, at the top wall h_top - l/2 (the top row ends
          // at the wall); p = 0 on an open face, the ghost one l beyond the node on that line.
          const double d = f == 3 ? g.rowHeight(ny - 1) - 0.5 * l : 0.5 * l;
          flux1 += open[f] ? K(c) * l / d * (0 - p1[c]) : 0.0;
          flux0 += open[f] ? K(c) * l / d * (0 - pn[c]) : 0.0;
          ghost1[f] = open[f] ? (1 - l / d) * p1[c] : p1[c];
          ghost0[f] = open[f] ? (1 - l / d) * pn[c] : pn[c];
        }
      }
      double adv;
      const double area = g.cellArea(j);  // l^2, the top row's l h_top
      if (implicit_upwind) {
        const double gx = uxc > 0 ? (p1[c] - ghost1[1]) / l : (ghost1[2] - p1[c]) / l;
        const double gy = uyc > 0 ? (p1[c] - ghost1[0]) / l : (ghost1[3] - p1[c]) / l;
        adv = area * phic * (uxc * gx + uyc * gy);
      } else {
        adv = area * phic * (uxc * (ghost0[2] - ghost0[1]) + uyc * (ghost0[3] - ghost0[0])) / (2 * l);
      }
      const double cap = phic * area / h;
      const double r = cap * (p1[c] - pn[c]) - th * flux1 - (1 - th) * flux0 + adv + (s.p0 + pn[c]) * div;
      worst = std::max(worst, std::abs(r));
      scale = std::max(scale, std::abs(cap * p1[c]) + std::abs((s.p0 + pn[c]) * div));
    }
  return worst / scale;
}

TEST(GasPressure, SolutionsSatisfyTheDiscreteEquation) {
  // Moving grains over an air gap, two open walls, theta = 0.8: the symmetric solvers' p^{n+1} must
  // satisfy the row-wise equation with explicit central advection, UMFPACK's the one with implicit
  // upwind advection. Residual relative to the largest term ~1e-12 for direct solvers (round-off of
  // terms up to 1e5 Pa x l); CG at tolerance 1e-13 reaches ~1e-10 in this max-norm (after ~500
  // iterations its recursively updated residual drifts from the true one). 1e-9 separates that from
  // any wrong coefficient (a wrong sign or factor gives >1e-4).
  // 16.9 mm / 0.35 mm = 48.29: 48 rows, the top one 0.45 mm high, its node 0.275 mm below the open lid.
  const CellBox box{0.014, 0.0169};
  const Grains g = gapPacking(box, 4e-3, 41, 0.05);
  for (PressureSolverKind kind : kAllSolvers) {
    for (bool other_scheme : {false, true}) {
      GasSettings s = gasSettings(40, kind);
      s.theta = 0.8;
      s.open_left = s.open_top = true;
      s.tolerance = 1e-13;
      GasPhase gas(s, box, g);
      randomPressure(gas, 43, 100.0);
      const std::vector<double> pn(gas.pressure().begin(), gas.pressure().end());
      const double h = 2e-5;
      ASSERT_TRUE(gas.solvePressure(h).ok) << gas.lastSolveStatus().message;
      const bool upwind = kind == PressureSolverKind::Umfpack;
      const double r = stepResidual(gas, s, pn, gas.pressure(), h, upwind != other_scheme);
      if (!other_scheme) {
        std::printf("  %-9s relative residual of the discrete equation %.3e\n", pressureSolverName(kind), r);
        EXPECT_LT(r, 1e-9) << pressureSolverName(kind);
      } else {
        // The other advection scheme must NOT fit: shows that the check sees the advection terms.
        EXPECT_GT(r, 1e-7) << pressureSolverName(kind);
      }
    }
  }
}

TEST(GasPressure, LargeStepStaysFiniteAndBounded) {
  // h = 1e-3 s, 100x the usual. Diffusion only (grains at rest): backward Euler with an M-matrix
  // (positive diagonal, non-positive off-diagonals, diagonally dominant) obeys the discrete maximum
  // principle, so max |p| cannot grow. Slack 1e-9 relative for the solvers' tolerance.
  const CellBox box{0.014, 0.017};
  const Grains g = gapPacking(box, 4e-3, 17);
  for (PressureSolverKind kind : kAllSolvers) {
    GasSettings s = gasSettings(40, kind);
    s.max_iterations = 5000;  // the capacity term is 100x weaker: CG needs more iterations
    GasPhase gas(s, box, g);
    randomPressure(gas, 19, 500.0);
    double pmax = maxAbs(gas.pressure());
    for (int n = 0; n < 5; ++n) {
      const PressureSolveStatus st = gas.solvePressure(1e-3);
      EXPECT_TRUE(st.ok) << st.message;
      const double m = maxAbs(gas.pressure());
      ASSERT_TRUE(std::isfinite(m));
      EXPECT_LE(m, pmax * (1 + 1e-9)) << pressureSolverName(kind) << " step " << n;
      pmax = m;
    }
    std::printf("  %-9s h = 1e-3 s: max|p| after 5 steps %.3e Pa (initial 500)\n", pressureSolverName(kind), pmax);
  }
  // With moving grains at h = 1e-3 s the step is still finite and the solve succeeds.
  const Grains moving0 = gapPacking(box, 4e-3, 23, 0.1);
  for (PressureSolverKind kind : kAllSolvers) {
    Grains moving = moving0;
    GasSettings s = gasSettings(40, kind);
    s.max_iterations = 5000;
    GasPhase gas(s, box, moving);
    for (int n = 0; n < 3; ++n) {
      const PressureSolveStatus st = gas.solvePressure(1e-3);
      EXPECT_TRUE(st.ok) << st.message;
    }
    for (double p : gas.pressure()) ASSERT_TRUE(std::isfinite(p));
    gas.applyPressureForce(moving, 1e-3);
    for (const Vec2 &v : moving.v) ASSERT_TRUE(std::isfinite(v.x) && std::isfinite(v.y));
  }
}

TEST(GasPressure, SourceTermSignAndBalance) {
  // Grains rising uniformly away from the bottom: the bottom row expands (p falls), the top row is
  // compressed (p rises). Starting from p = 0 the -P div u source sums to zero over the cell (flux
  // form, u . n = 0 on walls) and diffusion conserves, so sum phi l^2 p stays 0 to round-off.
  ModeSetup m(20, 24);
  Grains g = m.grains;
  for (Vec2 &v : g.v) v = {0.0, 0.01};
  GasPhase gas(gasSettings(m.nx), m.box, g);
  ASSERT_TRUE(gas.solvePressure(1e-5).ok);
  EXPECT_LT(gas.pBottom(), -1.0);
  EXPECT_GT(gas.pTop(), 1.0);
  double sum = 0, sabs = 0;
  for (std::size_t c = 0; c < gas.pressure().size(); ++c) {
    sum += gas.phi()[c] * gas.pressure()[c];
    sabs += gas.phi()[c] * std::abs(gas.pressure()[c]);
  }
  EXPECT_LT(std::abs(sum) / sabs, 1e-12);
  // A grain moving with the flow feels the pressure difference pushing it back (force down).
  gas.applyPressureForce(g, 1e-5);
  EXPECT_LT(g.v[static_cast<std::size_t>(12 * m.nx + 10)].y, 0.01);
}

TEST(GasPressure, NonConvergedSolveIsReported) {
  // CG with 2 iterations on a 70x-contrast system cannot reach 1e-10: ok = false, with a message.
  const CellBox box{0.014, 0.017};
  GasSettings s = gasSettings(40, PressureSolverKind::Cg);
  s.max_iterations = 2;
  GasPhase gas(s, box, gapPacking(box, 4e-3, 29));
  randomPressure(gas, 31, 100.0);
  const PressureSolveStatus st = gas.solvePressure(1e-5);
  EXPECT_FALSE(st.ok);
  EXPECT_EQ(st.iterations, 2);
  EXPECT_NE(st.message.find("not converged"), std::string::npos) << st.message;
  for (double p : gas.pressure()) ASSERT_TRUE(std::isfinite(p));
  // A non-positive time step is refused, not divided by.
  EXPECT_FALSE(gas.solvePressure(0.0).ok);
}

TEST(GasPressure, NonPositiveAbsolutePressureIsReported) {
  // P = P0 + p <= 0 somewhere (an exploded state): reported, and the step stays finite (K clamped at 0).
  const CellBox box{0.014, 0.017};
  GasPhase gas(gasSettings(40), box, gapPacking(box, 4e-3, 37));
  gas.pressureMutable()[100] = -2 * 101325.0;
  const PressureSolveStatus st = gas.solvePressure(1e-5);
  EXPECT_FALSE(st.ok);
  EXPECT_NE(st.message.find("P^n <= 0"), std::string::npos) << st.message;
  for (double p : gas.pressure()) ASSERT_TRUE(std::isfinite(p));
}

}  // namespace
}  // namespace gg
