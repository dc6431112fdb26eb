#include "engine/relaxation_control.hpp"

#include <algorithm>
#include <cmath>

namespace gg {

double RelaxationControl::omega(double w0, int level) { return 2.0 - (2.0 - w0) * std::pow(kRatio, level); }

int RelaxationControl::top(double w0) {
  int k = 0;
  while (omega(w0, k + 1) <= kTop && k < 64) ++k;
  return k;
}

int RelaxationControl::bottom(double w0) {
  const double lo = std::min(1.0, w0);
  int k = 0;
  while (omega(w0, k - 1) >= lo && k > -64) --k;
  return k;
}

int RelaxationControl::probeDirection(double w0, int64_t steps_done) const {
  if (prev_sweeps < 0 || probe_dir != 0 || steps_done % kProbeEvery != kProbeEvery - 1) return 0;
  const int dir = (steps_done / kProbeEvery) % 2 == 0 ? -1 : +1;
  const int k = level + dir;
  return (k < bottom(w0) || k > top(w0)) ? 0 : dir;
}

double RelaxationControl::omegaForStep(double w0, int64_t steps_done) const {
  return omega(w0, level + probeDirection(w0, steps_done));
}

void RelaxationControl::moveTo(int new_level) {
  level = new_level;
  ++moves;
  level_lo = std::min(level_lo, level);
  level_hi = std::max(level_hi, level);
  log_ratio_sum[0] = log_ratio_sum[1] = 0;  // probes against the old level say nothing about the new one
  probes[0] = probes[1] = 0;
  probe_dir = 0;
  capped_in_row = 0;
  prev_sweeps = -1;  // the last step ran at the old level: no reference for the next probe
}

void RelaxationControl::record(double w0, int64_t steps_done, int sweeps, bool converged) {
  if (const int dir = probeDirection(w0, steps_done); dir != 0) {
    probe_dir = dir;
    probe_sweeps = sweeps;
    return;
  }
  capped_in_row = converged ? 0 : capped_in_row + 1;
  if (capped_in_row >= kBackOffCaps && level > bottom(w0)) {
    moveTo(level - 1);
    return;
  }
  if (probe_dir != 0) {
    const int side = probe_dir > 0 ? 1 : 0;
    const double reference = 0.5 * (prev_sweeps + sweeps);
    log_ratio_sum[side] += std::log((probe_sweeps + 1.0) / (reference + 1.0));
    ++probes[side];
    const int dir = probe_dir;
    probe_dir = 0;
    if (probes[side] == kProbes) {
      const bool better = log_ratio_sum[side] / kProbes < std::log(1.0 - kGain);
      log_ratio_sum[side] = 0;
      probes[side] = 0;
      if (better) {
        moveTo(level + dir);
        return;
      }
    }
  }
  prev_sweeps = sweeps;
}

}  // namespace gg
