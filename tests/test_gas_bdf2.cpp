// gas.scheme = "bdf2" [docs/MODEL.md §5]: second order in h on a decaying cosine mode (backward Euler
// first), also with the nonlinear conductivity; the first step is backward Euler bit for bit; gas
// mass is conserved with closed walls; a resume is bit-identical and needs p^(n-1); a resume that
// switches the scheme is refused; bdf2 with gas.theta != 1 is refused.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "engine/gas/gas_phase.hpp"
#include "engine/setup.hpp"
#include "engine/world.hpp"
#include "io/checkpoint.hpp"
#include "io/scene_file.hpp"
#include "tests/test_checkpoint_scenes.hpp"
#include "tests/test_gas_support.hpp"

namespace gg {
namespace {

using testing_support::amplitude;
using testing_support::gasSettings;
using testing_support::ModeSetup;
using testing_support::relDiff;

// The frozen uniform medium of GasPressure.CosineModeDecaysAtTheAnalyticRate: 64 x 4 nodes of
// l = 0.35 mm, rho2 = 0.75, and the x-mode cos(k x), k = 2 pi / W, an exact discrete eigenvector
// with the closed walls: A(t) = A(0) exp(-D lambda_d t) in time, lambda_d = (4/l^2) sin^2(k l/2).
struct Mode : ModeSetup {
  static constexpr int kNx = 64;
  double k = 2 * std::numbers::pi / (kNx * l);
  std::vector<double> shape;
  Mode() : ModeSetup(kNx, 4) {
    shape.resize(static_cast<std::size_t>(nx) * ny);
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) shape[static_cast<std::size_t>(j) * nx + i] = std::cos(k * (i + 0.5) * l);
  }
  double lambdaD() const { return 4.0 / (l * l) * std::pow(std::sin(k * l / 2), 2); }
};

struct ModeRun {
  std::vector<double> p;  // p(T) (Pa)
  double amplitude0 = 0, amplitudeT = 0;
  double D = 0;           // P0 kappa / (phi mu) of the medium (m^2/s)
};

// The mode of amplitude `amp` (Pa) run to T with n steps.
ModeRun runMode(GasScheme scheme, int n, double T, bool linearised, double amp) {
  const Mode m;
  GasSettings s = gasSettings(Mode::kNx, PressureSolverKind::Cholmod, scheme);
  s.linearised = linearised;
  GasPhase gas(s, m.box, m.grains);
  auto p = gas.pressureMutable();
  for (std::size_t c = 0; c < m.shape.size(); ++c) p[c] = amp * m.shape[c];
  ModeRun r;
  r.D = ModeSetup::diffusivity(gas, s);
  r.amplitude0 = amplitude(gas.pressure(), m.shape);
  const double h = T / n;
  for (int q = 0; q < n; ++q) {
    const PressureSolveStatus st = gas.solvePressure(h);
    EXPECT_TRUE(st.ok) << st.message;
  }
  r.amplitudeT = amplitude(gas.pressure(), m.shape);
  r.p.assign(gas.pressure().begin(), gas.pressure().end());
  return r;
}

const int kSteps[] = {40, 80, 160};  // h, h/2, h/4 over one e-folding time

// 1. The error at T against the exact decay of the mode: order 2 with bdf2, 1 with backward Euler.
TEST(GasBdf2, CosineModeDecayIsSecondOrder) {
  const Mode m;
  const double D = runMode(GasScheme::BackwardEuler, 1, 1e-12, true, 1.0).D;
  const double T = 1.0 / (D * m.k * m.k);  // ~3.4e-6 s: h = 8.6e-8 ... 2.2e-8 s, h D lambda_d = 0.025 ... 0.006
  // The exact solution of the space-discrete problem: the mode is an eigenvector of the assembled
  // operator, so this error is the time scheme's alone. (Against the continuous exp(-D k^2 T) the
  // spatial error (k l)^2 / 12 = 8e-4 would hide bdf2's temporal error, ~1e-5 at n = 160.)
  const double exact = std::exp(-D * m.lambdaD() * T), continuous = std::exp(-D * m.k * m.k * T);
  std::printf("  D = %.4g m^2/s, T = %.4g s, exp(-D lambda_d T) = %.10f, exp(-D k^2 T) = %.10f\n", D, T, exact,
              continuous);
  for (GasScheme scheme : {GasScheme::BackwardEuler, GasScheme::Bdf2}) {
    const char *name = scheme == GasScheme::Bdf2 ? "bdf2" : "backward-euler";
    std::vector<double> err;
    for (int n : kSteps) {
      const ModeRun r = runMode(scheme, n, T, true, 1.0);
      const double ratio = r.amplitudeT / r.amplitude0;
      err.push_back(std::abs(ratio - exact) / exact);
      std::printf("  %-14s n = %3d h = %.3e s: A(T)/A(0) = %.10f, error %.3e (vs exp(-D k^2 T): %.3e)\n", name, n,
                  T / n, ratio, err.back(), std::abs(ratio - continuous) / continuous);
    }
    for (std::size_t q = 1; q < err.size(); ++q) {
      const double order = std::log2(err[q - 1] / err[q]);
      std::printf("  %-14s observed order h/%d -> h/%d: %.4f\n", name, 1 << (q - 1), 1 << q, order);
      if (scheme == GasScheme::Bdf2) {
        EXPECT_GE(order, 1.9);
      } else {
        EXPECT_NEAR(order, 1.0, 0.1);
      }
    }
    if (scheme == GasScheme::Bdf2) {
      EXPECT_LT(err.back(), 1e-4);  // and far below backward Euler's ~3e-3
    }
  }
}

// 1b. The same with the nonlinear conductivity K = (P0 + p) kappa / mu and p / P0 = 0.2: second
// order needs the conductivity's P extrapolated to t_{n+1} (lagged at t_n it is an O(h) error of
// relative size ~ p / P0). Errors of the whole field against bdf2 at n = 2560.
TEST(GasBdf2, NonlinearConductivityStaysSecondOrder) {
  const Mode m;
  const double amp = 2e4;
  const double D = runMode(GasScheme::BackwardEuler, 1, 1e-12, true, 1.0).D;
  const double T = 1.0 / (D * m.k * m.k);
  const ModeRun ref = runMode(GasScheme::Bdf2, 2560, T, false, amp);
  const ModeRun lin = runMode(GasScheme::Bdf2, 2560, T, true, amp);
  const double nonlinearity = relDiff(lin.p, ref.p);
  std::printf("  p(T) linearised vs nonlinear: %.3e relative\n", nonlinearity);
  ASSERT_GT(nonlinearity, 1e-3) << "the nonlinearity must be visible for the test to mean something";
  for (GasScheme scheme : {GasScheme::BackwardEuler, GasScheme::Bdf2}) {
    const char *name = scheme == GasScheme::Bdf2 ? "bdf2" : "backward-euler";
    std::vector<double> err;
    for (int n : kSteps) {
      err.push_back(relDiff(runMode(scheme, n, T, false, amp).p, ref.p));
      std::printf("  %-14s nonlinear n = %3d: error %.3e\n", name, n, err.back());
    }
    for (std::size_t q = 1; q < err.size(); ++q) {
      const double order = std::log2(err[q - 1] / err[q]);
      std::printf("  %-14s nonlinear observed order: %.4f\n", name, order);
      if (scheme == GasScheme::Bdf2) {
        EXPECT_GE(order, 1.9);
      } else {
        EXPECT_NEAR(order, 1.0, 0.1);
      }
    }
  }
}

// The first step has no p^(n-1): it is backward Euler, bit for bit; the second is not.
TEST(GasBdf2, FirstStepIsBackwardEuler) {
  const Mode m;
  GasPhase be(gasSettings(Mode::kNx, PressureSolverKind::Cholmod, GasScheme::BackwardEuler), m.box, m.grains);
  GasPhase b2(gasSettings(Mode::kNx, PressureSolverKind::Cholmod, GasScheme::Bdf2), m.box, m.grains);
  for (GasPhase *g : {&be, &b2}) {
    auto p = g->pressureMutable();
    for (std::size_t c = 0; c < m.shape.size(); ++c) p[c] = 100.0 * m.shape[c];
  }
  ASSERT_TRUE(be.solvePressure(1e-6).ok);
  ASSERT_TRUE(b2.solvePressure(1e-6).ok);
  EXPECT_TRUE(std::equal(be.pressure().begin(), be.pressure().end(), b2.pressure().begin()));
  ASSERT_TRUE(be.solvePressure(1e-6).ok);
  ASSERT_TRUE(b2.solvePressure(1e-6).ok);
  EXPECT_GT(relDiff(b2.pressure(), be.pressure()), 1e-6);
}

// 2. Closed walls, frozen grains: sum_c phi_c l^2 (3/2 p^{n+1} - 2 p^n + 1/2 p^{n-1}) = h sum_c r_c
// (zero column sums of the diffusion), and the first (backward Euler) step keeps the mass, so every
// step keeps it, to the solver residual.
TEST(GasBdf2, GasMassConservedWithClosedWalls) {
  const CellBox box{0.014, 0.017};
  // A packing above a 4 mm air gap (~0.8 solid fraction): kappa jumps by ~70 across the interface.
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double r = 70e-6, gap = 4e-3;
  const auto count = static_cast<std::size_t>(0.8 * box.width * (box.height - gap) / (std::numbers::pi * r * r));
  Grains grains;
  for (std::size_t k = 0; k < count; ++k) {
    const double rr = r * (0.9 + 0.2 * u(rng));
    grains.add({rr + (box.width - 2 * rr) * u(rng), gap + rr + (box.height - gap - 2 * rr) * u(rng)}, rr);
  }
  for (PressureSolverKind kind : {PressureSolverKind::Cholmod, PressureSolverKind::Umfpack, PressureSolverKind::Cg,
                                  PressureSolverKind::CgLagged}) {
    GasPhase gas(gasSettings(40, kind, GasScheme::Bdf2), box, grains);
    std::mt19937_64 prng(5);
    std::uniform_real_distribution<double> pu(-1.0, 1.0);
    for (double &p : gas.pressureMutable()) p = 200.0 * pu(prng);
    const GasGrid &grid = gas.grid();  // phi p times each node's control area (the top row's l h_top)
    auto area = [&](std::size_t c) { return grid.cellArea(static_cast<int>(c / static_cast<std::size_t>(grid.nx))); };
    const auto deviation = [&] {
      double dev = 0;
      for (std::size_t c = 0; c < gas.pressure().size(); ++c) dev += gas.phi()[c] * gas.pressure()[c] * area(c);
      return dev;
    };
    double abs0 = 0;
    for (std::size_t c = 0; c < gas.pressure().size(); ++c) abs0 += gas.phi()[c] * std::abs(gas.pressure()[c]) * area(c);
    const double m0 = gas.gasMass(), dev0 = deviation();
    const std::vector<double> start(gas.pressure().begin(), gas.pressure().end());
    for (int n = 0; n < 50; ++n) ASSERT_TRUE(gas.solvePressure(1e-5).ok) << gas.lastSolveStatus().message;
    const double drift = std::abs(gas.gasMass() - m0) / m0, dev_drift = std::abs(deviation() - dev0) / abs0;
    std::printf("  bdf2 %-9s gas mass drift %.3e, deviation-part drift %.3e (of sum phi|p| dA)\n",
                pressureSolverName(kind), drift, dev_drift);
    EXPECT_GT(relDiff(gas.pressure(), start), 0.5);  // the field has relaxed: the check is not vacuous
    EXPECT_LT(drift, 1e-9);
    // Direct solvers: round-off. CG: |r| < 1e-10 |b| per step, 50 steps (as for backward Euler).
    EXPECT_LT(dev_drift, kind == PressureSolverKind::Cg || kind == PressureSolverKind::CgLagged ? 5e-9 : 1e-11);
  }
}

// 3. Resume: a run of 2N steps and one of N steps, checkpointed and resumed for N more, end in the
// same state, bit for bit: the restart state carries p^(n-1) also with gas.guess_order = 0.
Scene bdf2Scene(PressureSolverKind solver, int guess_order) {
  Scene s = testing_scenes::stirred(true);
  s.gas.scheme = GasScheme::Bdf2;
  s.gas.solver = solver;
  s.gas.guess_order = guess_order;
  s.gas.lag = 7;  // cg-lagged: the checkpoint (step 130) falls inside a lag period
  return s;
}

void steps(World &w, int n) {
  for (int k = 0; k < n; ++k) step(w);
}

TEST(GasBdf2, ResumeIsBitIdentical) {
  const int kN = 130;
  struct Case {
    PressureSolverKind solver;
    int guess_order;
  };
  for (const Case &c : {Case{PressureSolverKind::Cholmod, 0}, Case{PressureSolverKind::CgLagged, 0},
                        Case{PressureSolverKind::Umfpack, 1}, Case{PressureSolverKind::Cg, 2}}) {
    const Scene s = bdf2Scene(c.solver, c.guess_order);
    World full = makeWorld(s, generateGrains(s));
    steps(full, 2 * kN);
    World half = makeWorld(s, generateGrains(s));
    steps(half, kN);
    const Checkpoint cp = decodeCheckpoint(encodeCheckpoint(half, DriverState{}, 0), "memory");
    ASSERT_EQ(cp.gas.p_prev1.size(), half.gas->pressure().size()) << "p^(n-1) must be in the restart state";
    World resumed = restoreWorld(s, cp);
    steps(resumed, kN);
    std::printf("  %-9s guess_order %d: uninterrupted %#018llx, resumed %#018llx\n", pressureSolverName(c.solver),
                c.guess_order, static_cast<unsigned long long>(stateHash(full)),
                static_cast<unsigned long long>(stateHash(resumed)));
    EXPECT_EQ(stateHash(resumed), stateHash(full)) << pressureSolverName(c.solver);
    EXPECT_EQ(encodeCheckpoint(resumed, DriverState{}, 0), encodeCheckpoint(full, DriverState{}, 0));

    // Sharp: without p^(n-1) the resumed run's first step is backward Euler, and the state differs.
    Checkpoint no_prev = cp;
    no_prev.gas.p_prev1.clear();
    no_prev.gas.p_prev2.clear();
    World amnesiac = restoreWorld(s, no_prev);
    steps(amnesiac, kN);
    EXPECT_NE(stateHash(amnesiac), stateHash(full)) << pressureSolverName(c.solver);
  }
  // And the scheme is really used: backward Euler ends elsewhere.
  Scene be = bdf2Scene(PressureSolverKind::Cholmod, 0);
  be.gas.scheme = GasScheme::BackwardEuler;
  World a = makeWorld(be, generateGrains(be)), b = makeWorld(bdf2Scene(PressureSolverKind::Cholmod, 0), generateGrains(be));
  steps(a, 20);
  steps(b, 20);
  EXPECT_NE(stateHash(a), stateHash(b));
}

// A resume may not switch the scheme (the state would continue under another time discretisation).
TEST(GasBdf2, ResumeSwitchingTheSchemeIsRefused) {
  const Scene s = bdf2Scene(PressureSolverKind::Cholmod, 1);
  World w = makeWorld(s, generateGrains(s));
  steps(w, 5);
  const Checkpoint cp = decodeCheckpoint(encodeCheckpoint(w, DriverState{}, 0), "memory");
  Scene be = s;
  be.gas.scheme = GasScheme::BackwardEuler;
  try {
    restoreWorld(be, cp);
    FAIL() << "a resume with gas.scheme switched was accepted";
  } catch (const CheckpointError &e) {
    EXPECT_NE(std::string(e.what()).find("scheme"), std::string::npos) << e.what();
  }
}

// 4. bdf2 with gas.theta != 1 is refused, naming gas.theta and gas.scheme; with theta = 1 it loads.
TEST(GasBdf2, SceneWithThetaBelowOneIsRefused) {
  for (const std::vector<std::string> &set : {std::vector<std::string>{"gas.scheme=bdf2", "gas.theta=0.8"},
                                              std::vector<std::string>{"gas.theta=0.8", "gas.scheme=bdf2"}}) {
    try {
      loadScene("flip-small", set);
      FAIL() << "gas.scheme = bdf2 with gas.theta = 0.8 was accepted";
    } catch (const SceneError &e) {
      EXPECT_EQ(e.field, "gas.theta");
      EXPECT_EQ(e.value, "0.8");
      EXPECT_NE(std::string(e.what()).find("gas.theta"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("gas.scheme"), std::string::npos) << e.what();
    }
  }
  const Scene ok = loadScene("flip-small", {"gas.scheme=bdf2"});
  EXPECT_EQ(ok.gas.scheme, GasScheme::Bdf2);
  EXPECT_NE(sceneToToml(ok).find("scheme = \"bdf2\""), std::string::npos);
  EXPECT_EQ(loadScene("flip-small").gas.scheme, GasScheme::BackwardEuler);
  EXPECT_NO_THROW(loadScene("flip-small", {"gas.theta=0.8"}));  // the theta scheme keeps its range
  EXPECT_THROW(loadScene("flip-small", {"gas.scheme=bdf3"}), SceneError);
  // GasPhase runs the same check on its own settings.
  GasSettings g = gasSettings(Mode::kNx, PressureSolverKind::Cholmod, GasScheme::Bdf2);
  g.theta = 0.8;
  const Mode m;
  EXPECT_THROW(GasPhase(g, m.box, m.grains), SceneError);
}

}  // namespace
}  // namespace gg
