#pragma once
// Removal of a packing's residual overlaps before t = 0 [docs/MODEL.md §8]: the grains move by the
// least mass-weighted displacement that opens every overlap, their velocities untouched. Without it,
// overlap correction (§6.3) turns a stored packing's overlaps into separation speeds beta |g| / h in
// the first steps, a kick that grows as 1/h (docs/STUDIES.md, the early transient).
//
// Each pass is one contact solve on positions: rows as detection builds them at the current x with
// the pseudo time step 1 s, beta = 1 and no restitution, so that a row asks J dx + g >= 0 (dx in m);
// the Newton solver solves that LCP exactly (the least-M-norm displacement, the impulses its
// multipliers), and x += dx. One pass leaves the curvature error of linearised gaps, ~dx^2 / d;
// passes repeat until the largest overlap is below `tolerance` or `max_passes` ran. Deterministic:
// detection and the Newton solver give the same bits for any worker count.
#include <cstddef>

#include "core/grains.hpp"
#include "core/scene.hpp"

namespace gg {

struct OverlapRemovalStats {
  int passes = 0;                 // contact solves run
  std::size_t rows = 0;           // rows of the first pass
  double overlap_before = 0;      // largest overlap at the start (m)
  double overlap_after = 0;       // largest overlap at the end (m)
  double max_displacement = 0;    // largest distance a grain moved (m)
  bool converged = false;         // overlap_after <= tolerance
};

// Moves g.x (g.v unchanged). d_max: the largest diameter (m), for the detection's margin and cells.
OverlapRemovalStats removeOverlaps(Grains &g, const CellBox &box, bool walls, double d_max, double tolerance,
                                   int max_passes = 4);

}  // namespace gg
