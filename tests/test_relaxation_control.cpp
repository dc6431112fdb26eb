// The adaptive over-relaxation controller (engine/relaxation_control.hpp) against synthetic sweep
// counts with a known best w: it climbs to the best level and stays near it, stays put where the
// start is best, keeps within its ladder, and changes w only on probe steps between moves. The
// coupled runs (determinism across workers, resume) are in test_determinism.cpp and
// test_checkpoint.cpp.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>

#include "engine/relaxation_control.hpp"

namespace gg {
namespace {

// Sweeps of a solve at w: a parabola in w with its minimum `best` at 100 sweeps (3x at 0.14 from it), times a
// deterministic multiplicative noise of +-amplitude (a hash of the step), as in a flow whose sweep
// counts swing from step to step.
int syntheticSweeps(double w, double best, int64_t step, double amplitude) {
  uint64_t x = static_cast<uint64_t>(step) * 0x9E3779B97F4A7C15ull;
  x ^= x >> 31;
  x *= 0xBF58476D1CE4E5B9ull;
  x ^= x >> 29;
  const double u = static_cast<double>(x >> 11) * 0x1.0p-53;  // [0, 1)
  const double noise = 1.0 + amplitude * (2.0 * u - 1.0);
  return static_cast<int>(std::lround(100.0 * (1.0 + 100.0 * (w - best) * (w - best)) * noise));
}

struct Outcome {
  RelaxationControl c;
  double mean_sweeps_last_half = 0;
};

Outcome drive(double w0, double best, int steps, double amplitude) {
  Outcome o;
  double sum = 0;
  for (int64_t s = 0; s < steps; ++s) {
    const double w = o.c.omegaForStep(w0, s);
    EXPECT_GE(w, std::min(1.0, w0));
    EXPECT_LE(w, RelaxationControl::kTop);
    const int sweeps = syntheticSweeps(w, best, s, amplitude);
    if (s >= steps / 2) sum += sweeps;
    o.c.record(w0, s, sweeps);
  }
  o.mean_sweeps_last_half = sum / (steps - steps / 2);
  return o;
}

// The ladder level whose w is closest to `w`.
int nearestLevel(double w0, double w) {
  int best = 0;
  for (int k = RelaxationControl::bottom(w0); k <= RelaxationControl::top(w0); ++k)
    if (std::abs(RelaxationControl::omega(w0, k) - w) < std::abs(RelaxationControl::omega(w0, best) - w)) best = k;
  return best;
}

TEST(RelaxationControl, LadderStartsAtTheSceneValueAndStaysInBounds) {
  EXPECT_DOUBLE_EQ(RelaxationControl::omega(1.8, 0), 1.8);
  EXPECT_NEAR(RelaxationControl::omega(1.8, 1), 1.85, 1e-12);
  EXPECT_NEAR(RelaxationControl::omega(1.8, -1), 2.0 - 0.2 / 0.75, 1e-12);
  EXPECT_LE(RelaxationControl::omega(1.8, RelaxationControl::top(1.8)), RelaxationControl::kTop);
  EXPECT_GT(RelaxationControl::omega(1.8, RelaxationControl::top(1.8) + 1), RelaxationControl::kTop);
  EXPECT_GE(RelaxationControl::omega(1.8, RelaxationControl::bottom(1.8)), 1.0);
  EXPECT_LT(RelaxationControl::omega(1.8, RelaxationControl::bottom(1.8) - 1), 1.0);
  EXPECT_EQ(RelaxationControl::top(1.99), 0);  // above the ladder's top: w0 is kept
}

TEST(RelaxationControl, ClimbsToTheBestLevelAndStaysNearIt) {
  for (double amplitude : {0.0, 0.3}) {
    const Outcome o = drive(1.8, 1.94, 4000, amplitude);
    const double w = RelaxationControl::omega(1.8, o.c.level);
    std::printf("[ relax    ] best 1.94, noise +-%.0f %%: level %d (w %.4f), %d moves, levels %d..%d, "
                "mean sweeps of the last 2000 steps %.1f (%.1f at the best w)\n",
                100 * amplitude, o.c.level, w, o.c.moves, o.c.level_lo, o.c.level_hi, o.mean_sweeps_last_half,
                100.0);
    EXPECT_LE(std::abs(o.c.level - nearestLevel(1.8, 1.94)), 1);
    // Fixed w0 = 1.8 would need 100 (1 + 100 0.14^2) = 296 sweeps (3x, as w = 1.8 against 1.95 on the
    // 160k flow, the other way round): the controller is within 25 % of the best.
    EXPECT_LT(o.mean_sweeps_last_half, 125.0);
  }
}

TEST(RelaxationControl, StaysWhereTheStartIsBest) {
  for (double amplitude : {0.0, 0.3}) {
    const Outcome o = drive(1.8, 1.8, 4000, amplitude);
    std::printf("[ relax    ] best 1.8, noise +-%.0f %%: level %d, %d moves, mean sweeps of the last 2000 %.1f\n",
                100 * amplitude, o.c.level, o.c.moves, o.mean_sweeps_last_half);
    EXPECT_LE(std::abs(o.c.level), 1);
    // The probes (1 step in 8 at a neighbouring level, 25-44 % more sweeps there) cost ~5 %.
    EXPECT_LT(o.mean_sweeps_last_half, 106.0);
  }
}

TEST(RelaxationControl, FollowsTheBestDownToo) {
  const Outcome o = drive(1.8, 1.6, 6000, 0.1);
  EXPECT_LE(std::abs(o.c.level - nearestLevel(1.8, 1.6)), 1);
  EXPECT_LT(o.c.level, 0);
}

TEST(RelaxationControl, OnlyProbeStepsLeaveTheCurrentLevel) {
  RelaxationControl c;
  int probes = 0;
  for (int64_t s = 0; s < 800; ++s) {
    const int before = c.moves, level = c.level;
    const double w = c.omegaForStep(1.8, s);
    if (w != RelaxationControl::omega(1.8, level)) {
      ++probes;
      EXPECT_EQ(s % RelaxationControl::kProbeEvery, RelaxationControl::kProbeEvery - 1) << "step " << s;
      EXPECT_EQ(std::abs(nearestLevel(1.8, w) - level), 1);
    }
    c.record(1.8, s, syntheticSweeps(w, 1.95, s, 0.2));
    EXPECT_LE(std::abs(c.level - level), 1);
    if (c.moves == before) {
      EXPECT_EQ(c.level, level);
    }
  }
  EXPECT_GE(probes, 800 / RelaxationControl::kProbeEvery - 12);  // every 8th step, bar those right after a move
  EXPECT_GT(c.moves, 0);
}

}  // namespace
}  // namespace gg
