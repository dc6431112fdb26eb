#pragma once
// The inner loop of the coloured Gauss-Seidel sweep: solveRow over a range of rows of one colour,
// in which no two rows share a grain. The rows are independent, so four can be updated at once;
// the AVX2 kernel does exactly that with the scalar code's operations in the scalar code's order
// (no FMA, sums accumulated row by row), so both kernels give bit-identical impulses, velocities
// and residual sums. The kernel is picked at run time: the build targets plain x86-64.
#include <cstdint>

#include "core/contact_rows.hpp"
#include "core/vec2.hpp"

namespace gg {

enum class SweepKernel {
  Scalar,  // solveRow one row at a time
  Avx2,    // four rows per iteration (rows touching a wall fall back to solveRow)
};

// The fastest kernel this CPU runs.
SweepKernel bestSweepKernel();
const char *sweepKernelName(SweepKernel k);

// Updates rows [b, e) (one colour's rows, or a chunk of them) and the velocities of their grains;
// adds sum|dP| to sums[0] and sum P to sums[1], row by row in row order.
void sweepColourRange(SweepKernel kernel, ContactRow *rows, uint32_t b, uint32_t e, Vec2 *v,
                      const double *inv_m, double omega, double sums[2]);

}  // namespace gg
