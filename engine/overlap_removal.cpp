// Removal of residual overlaps before t = 0: the method is described in overlap_removal.hpp.
#include "engine/overlap_removal.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "engine/contacts.hpp"
#include "solvers/contact/newton.hpp"

namespace gg {

namespace {
constexpr double kPseudoStep = 1.0;  // s: velocities are displacements per second
constexpr double kMargin = 0.05;     // of d_max: pairs this close become rows, so no pass closes a gap blindly
}  // namespace

OverlapRemovalStats removeOverlaps(Grains &g, const CellBox &box, bool walls, double d_max, double tolerance,
                                   int max_passes) {
  OverlapRemovalStats st;
  if (g.size() == 0 || !(d_max > 0)) {
    st.converged = true;
    return st;
  }
  const double margin = kMargin * d_max;
  const DetectParams prm{kPseudoStep, margin, 0.0, true, 0.0, 1.0, walls, box};
  const std::vector<Vec2> v_kept = g.v;
  const std::vector<Vec2> x0 = g.x;
  CellList cells;
  WarmStart warm;
  std::vector<ContactRow> rows;
  NewtonSolver newton;
  // The solve's own stopping threshold: 1e-3 of the overlap asked for, in m per pseudo second.
  ContactSolveParams sp;
  sp.tolerance = 1e-12;
  sp.max_sweeps = 200;
  sp.error_tolerance = 1e-3 * tolerance / kPseudoStep;
  auto largestOverlap = [&] {
    double worst = 0;
    for (const ContactRow &r : rows) worst = std::max(worst, -static_cast<double>(r.bias) * kPseudoStep);
    return worst;
  };
  for (;;) {
    std::fill(g.v.begin(), g.v.end(), Vec2{0.0, 0.0});
    binGrains(g, box, d_max + margin, cells);
    detectContacts(g, cells, prm, warm, rows);
    // With v = 0, beta = 1 and h = 1 s a row's bias is its gap (m / 1 s).
    const double overlap = largestOverlap();
    if (st.passes == 0) st.overlap_before = overlap, st.rows = rows.size();
    st.overlap_after = overlap;
    st.converged = overlap <= tolerance;
    if (st.converged || st.passes >= max_passes) break;
    for (ContactRow &r : rows) r.p = 0.0;
    newton.solve(rows, DetectionOrder{}, g.v, g.inv_mass, sp);
    for (std::size_t i = 0; i < g.size(); ++i) g.x[i] += kPseudoStep * g.v[i];
    ++st.passes;
  }
  g.v = v_kept;
  for (std::size_t i = 0; i < g.size(); ++i) st.max_displacement = std::max(st.max_displacement, norm(g.x[i] - x0[i]));
  return st;
}

}  // namespace gg
