#pragma once
// The contact solver of a world: one of the solvers behind the common interface
// solve(rows, colouring, v, inv_mass, params) -> ContactSolveStats, chosen at scene load
// (ContactSolverKind), called through std::visit: no virtual call per row.
#include <variant>

#include "solvers/contact/gauss_seidel.hpp"
#include "solvers/contact/jacobi_apgd.hpp"

namespace gg {

using ContactSolver = std::variant<SequentialGS, ColouredGS, BandedGS, StripGS, JacobiSolver, ApgdSolver>;

}  // namespace gg
