#pragma once
// Breakthrough: when the dilute region (the air gap or a bubble) reaches the top of the column.
//
// Definition (docs/ANALYSIS.md): for each grid column the interface scan (findInterface) gives y_enter,
// the top of the dense material, and h, the first dilute node below it. The dense cap above the dilute
// region in that column is c = y_enter - h (c = 0 for a column with no dense node). Breakthrough is the
// first snapshot time at which the thinnest cap, min over columns of c, is at most `depth` (default two
// lattice constants: at most one dense node is left between the bubble and the top of the column).
#include <span>
#include <vector>

#include "tools/analysis/spectra.hpp"

namespace gg::analysis {

struct CapThickness {
  double min_cap = 0;  // thinnest dense cap above the dilute region (m)
  int column = -1;     // column where it is thinnest
};
CapThickness thinnestCap(const InterfaceProfile &ip);

// First t[s] with min_cap[s] <= depth; NaN when none. `index` receives the snapshot index (-1 if none).
double breakthroughTime(std::span<const double> t, std::span<const double> min_cap, double depth,
                        int *index = nullptr);

}  // namespace gg::analysis
