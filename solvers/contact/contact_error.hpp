#pragma once
// The contact error of a set of rows and velocities (ContactError, core/solve_status.hpp).
#include <span>

#include "core/contact_rows.hpp"
#include "core/solve_status.hpp"
#include "core/vec2.hpp"

namespace gg {

// Over rows in any order, with the velocities v they act on. Parallel over fixed chunks of rows,
// sums merged in chunk order: the same bits for any number of workers.
ContactError contactError(std::span<const ContactRow> rows, std::span<const Vec2> v);

}  // namespace gg
