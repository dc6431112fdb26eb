#include "solvers/contact/contact_solver.hpp"

#include <array>
#include <utility>

namespace gg {

namespace {
template <std::size_t... K>
ContactSolver solverAt(std::size_t k, std::index_sequence<K...>) {
  static constexpr std::array<ContactSolver (*)(), sizeof...(K)> make = {
      [] { return ContactSolver{std::in_place_index<K>}; }...};
  return make[k]();
}
}  // namespace

ContactSolver makeContactSolver(ContactSolverKind kind) {
  static_assert(std::variant_size_v<ContactSolver> == std::size(kContactSolvers));
  return solverAt(static_cast<std::size_t>(kind), std::make_index_sequence<std::variant_size_v<ContactSolver>>{});
}

}  // namespace gg
