#pragma once
// Adaptive over-relaxation of the projected Gauss-Seidel solvers (contacts.adaptive_relaxation).
//
// The w that needs the fewest sweeps depends on the regime: the flipped packing while it flows
// wants ~1.8 (w = 1.95 needs 3x the sweeps there), a dense heap hit by falling grains ~1.9-1.95
// (1.65x fewer sweeps than 1.8 on the 160k heap; docs/HARD_CASES.md). The controller follows it by
// paired probes: every kProbeEvery-th step runs one level up or down a ladder of w (up and down in
// turn), and its sweeps are compared with the mean of the steps just before and after it, which run
// at the current level, so a slow drift of the flow cancels. After kProbes probes in one direction,
// if their mean log sweep ratio says that level needs at least kGain fewer sweeps, the current
// level moves there. A solve at the current level that stops at the sweep cap kBackOffCaps times in
// a row moves it one level down at once: on a pile at rest every w >= 1.5 stalls at the cap, the
// probes around it stall too and see no difference, while w -> 1 converges (HARD_CASES Finding 8).
// Every decision uses only sweep counts and cap hits, which are the same for any number of
// workers: the run stays deterministic across thread counts, and the state is in checkpoints.
//
// Ladder: w(k) = 2 - (2 - w0) r^k, r = 0.75, so that steps shrink towards 2 where the sweep count is
// most sensitive (w0 = 1.8: ..., 1.73, 1.8, 1.85, 1.89, 1.92, 1.94, 1.95, ...); w(k) is kept within
// [min(1, w0), 1.98].
#include <cstdint>

namespace gg {

struct RelaxationControl {
  static constexpr int kProbeEvery = 8;     // a probe every this many steps (-)
  static constexpr int kProbes = 6;         // probes per direction before a decision (-)
  static constexpr double kGain = 0.05;     // a move needs this fraction fewer sweeps (-)
  static constexpr double kRatio = 0.75;    // ladder ratio r of (2 - w) per level (-)
  static constexpr double kTop = 1.98;      // highest w on the ladder (-)
  static constexpr int kBackOffCaps = 5;    // capped solves in a row that move w one level down (-)

  int level = 0;                  // current ladder level; w = omega(w0, level)
  int moves = 0;                  // level changes so far (-)
  int level_lo = 0, level_hi = 0; // range of levels the run has used (-)
  int prev_sweeps = -1;           // sweeps of the last step at the current level; -1: none since a move
  int probe_dir = 0;              // direction of a probe waiting for the step after it (0: none)
  int probe_sweeps = 0;           // that probe's sweeps (-)
  int capped_in_row = 0;          // consecutive capped solves at the current level (-)
  double log_ratio_sum[2] = {0, 0};  // sum of ln((probe + 1) / (reference + 1)): [0] down, [1] up
  int probes[2] = {0, 0};            // probes in those sums (-)

  static double omega(double w0, int level);
  // Lowest and highest ladder levels for base w0.
  static int bottom(double w0);
  static int top(double w0);

  // -1 or +1 when the step that follows `steps_done` steps is a probe, else 0.
  int probeDirection(double w0, int64_t steps_done) const;
  // The w of that step.
  double omegaForStep(double w0, int64_t steps_done) const;
  // Records the sweeps of that step (after its solve; `converged` false: it stopped at the cap) and
  // moves the level when the probes or the cap hits say so.
  void record(double w0, int64_t steps_done, int sweeps, bool converged = true);

  bool operator==(const RelaxationControl &) const = default;

 private:
  void moveTo(int new_level);
};

}  // namespace gg
