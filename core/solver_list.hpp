#pragma once
// Every solver of the project, described once. The enums, the scene-file names, the row layout a
// contact solver's colour stage prepares, the checks of the settings that only some solvers take,
// and the checkpoint rule "a resume may switch between Gauss-Seidel solvers" all derive from these
// lists; solvers/contact/contact_solver.hpp builds the solver variant from the same list.
#include <optional>
#include <string_view>

namespace gg {

// How the rows of a step are laid out for a contact solver (core/contact_rows.hpp has the types).
enum class RowLayoutKind {
  Detection,    // as detection wrote them: DetectionOrder
  Colours,      // greedy colours, then the serial overflow colour: ColourLayout
  Bands,        // horizontal bands in detection order: BandLayout
  BandColours,  // bands, each coloured on its own: BandColourLayout
};

// Contact solvers. Columns: enum value, scene-file name, class (solvers/contact), row layout,
// Gauss-Seidel (a resume may switch among these: the same fixed point, swept in another order),
// takes contacts.active_set, uses contacts.relaxation, stops on the contact error
// (contacts.stop_rule = "contact-error"), one-line summary.
#define GG_CONTACT_SOLVERS(X)                                                                                        \
  X(Sequential, "sequential", SequentialGS, Detection, true, false, true, true,                                     \
    "projected Gauss-Seidel in detection order on one thread (the reference)")                                     \
  X(Coloured, "coloured", ColouredGS, Colours, true, true, true, true,                                              \
    "projected Gauss-Seidel colour by colour, each colour's rows in parallel")                                      \
  X(Banded, "banded", BandedGS, BandColours, true, true, true, true,                                                \
    "projected Gauss-Seidel over horizontal bands, each band colour by colour, alternate bands in parallel")        \
  X(Strip, "strip", StripGS, Bands, true, false, true, true,                                                        \
    "projected Gauss-Seidel over horizontal bands, each band top-down, alternate bands in parallel")                \
  X(Jacobi, "jacobi", JacobiSolver, Detection, false, false, true, false,                                           \
    "relaxed projected Jacobi with a mass-split step")                                                              \
  X(Apgd, "apgd", ApgdSolver, Detection, false, false, false, false, "Nesterov-accelerated projected gradient (APGD)") \
  X(Newton, "newton", NewtonSolver, Detection, false, false, false, true,                                           \
    "primal-dual active-set Newton with an interior-point fall-back, a sparse LDL^T per iteration, exact to rounding")

#define GG_ENUM_VALUE(kind, ...) kind,
enum class ContactSolverKind { GG_CONTACT_SOLVERS(GG_ENUM_VALUE) };

struct ContactSolverInfo {
  ContactSolverKind kind;
  std::string_view name;     // in scene files
  RowLayoutKind layout;
  bool gauss_seidel;
  bool active_set;           // sweeps an active set (contacts.active_set)
  bool relaxation;           // has a relaxation factor (contacts.relaxation, adaptive_relaxation)
  bool error_stop;           // stops on the contact error (contacts.stop_rule = "contact-error")
  std::string_view summary;
};

#define GG_CONTACT_SOLVER_INFO(kind, name, cls, layout, gs, active, relax, error_stop, summary) \
  ContactSolverInfo{ContactSolverKind::kind, name, RowLayoutKind::layout, gs, active, relax, error_stop, summary},
inline constexpr ContactSolverInfo kContactSolvers[] = {GG_CONTACT_SOLVERS(GG_CONTACT_SOLVER_INFO)};
#undef GG_CONTACT_SOLVER_INFO

constexpr const ContactSolverInfo &contactSolverInfo(ContactSolverKind k) { return kContactSolvers[static_cast<int>(k)]; }
constexpr std::string_view contactSolverName(ContactSolverKind k) { return contactSolverInfo(k).name; }

// Pressure solvers (solvers/pressure/pressure_solver.hpp). Columns: enum value, scene-file name.
#define GG_PRESSURE_SOLVERS(X) \
  X(Cholmod, "cholmod")        \
  X(Umfpack, "umfpack")        \
  X(Cg, "cg")                  \
  X(CgLagged, "cg-lagged")     \
  X(Petsc, "petsc")

enum class PressureSolverKind { GG_PRESSURE_SOLVERS(GG_ENUM_VALUE) };
#undef GG_ENUM_VALUE

struct PressureSolverInfo {
  PressureSolverKind kind;
  const char *name;
};
#define GG_PRESSURE_SOLVER_INFO(kind, name) PressureSolverInfo{PressureSolverKind::kind, name},
inline constexpr PressureSolverInfo kPressureSolvers[] = {GG_PRESSURE_SOLVERS(GG_PRESSURE_SOLVER_INFO)};
#undef GG_PRESSURE_SOLVER_INFO

constexpr const char *pressureSolverName(PressureSolverKind k) { return kPressureSolvers[static_cast<int>(k)].name; }

}  // namespace gg
