#pragma once
// The contact solver of a world: one of the solvers of the list GG_CONTACT_SOLVERS
// (core/solver_list.hpp), behind the common interface
// solve(rows, layout, v, inv_mass, params) -> ContactSolveStats with the layout the solver names
// (S::Layout), chosen at scene load and called through std::visit: no virtual call per row.
// The variant's alternative k is the solver of ContactSolverKind k.
#include <variant>

#include "core/solver_list.hpp"
#include "solvers/contact/gauss_seidel.hpp"
#include "solvers/contact/jacobi_apgd.hpp"
#include "solvers/contact/newton.hpp"

namespace gg {

#define GG_SOLVER_CLASS(kind, name, cls, ...) , cls
namespace detail {
template <class, class... S> using SolverVariant = std::variant<S...>;
}
using ContactSolver = detail::SolverVariant<void GG_CONTACT_SOLVERS(GG_SOLVER_CLASS)>;
#undef GG_SOLVER_CLASS

// The solver of `kind`, default-constructed.
ContactSolver makeContactSolver(ContactSolverKind kind);

}  // namespace gg
