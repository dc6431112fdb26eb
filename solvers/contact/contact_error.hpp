#pragma once
// The contact error of a set of rows and velocities (ContactError, core/solve_status.hpp).
#include <span>

#include "core/contact_rows.hpp"
#include "core/solve_status.hpp"
#include "core/vec2.hpp"

namespace gg {

// Over rows in any order, with the velocities v they act on. Parallel over fixed chunks of rows,
// sums merged in chunk order: the same bits for any number of workers.
// rel_l2 stays -1.
ContactError contactError(std::span<const ContactRow> rows, std::span<const Vec2> v);

// The same and rel_l2, with the grains' inverse masses (1/kg) to take the rows' impulses back out of
// v. The free velocities are rebuilt in one serial pass over the rows, in their order.
ContactError contactError(std::span<const ContactRow> rows, std::span<const Vec2> v, std::span<const double> inv_mass);

}  // namespace gg
