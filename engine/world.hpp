#pragma once
// The World owns the simulation state and the composed step; nothing else. I/O, analysis and the
// CLI live outside it and see it through const accessors and observe().
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/contact_rows.hpp"
#include "core/errors.hpp"
#include "core/grains.hpp"
#include "core/scene.hpp"
#include "core/solve_status.hpp"
#include "engine/contacts.hpp"
#include "engine/gas/gas_phase.hpp"
#include "engine/overlap_removal.hpp"
#include "engine/relaxation_control.hpp"
#include "solvers/contact/contact_solver.hpp"

namespace gg {

// The stages of docs/MODEL.md §7, in execution order. Each stage is timed into StepProfile::seconds[stage].
enum class Stage : int {
  Rain,           // release a batch of grains (raining scenes only)
  Reorder,        // spatial reordering of grains every N steps
  Smooth,         // grains -> grid fields                       (gas)
  Pressure,       // implicit pressure solve p^n -> p^{n+1}       (gas)
  Detect,         // cell list, candidates, activation at x^n, v^n; warm start
  Colour,         // the rows laid out for the solver: colours, bands, or bands of colours
  PressureForce,  // v += h F_P / m                               (gas)
  Gravity,        // v += h g
  SolveContacts,  // projected Gauss-Seidel to tolerance -> v^{n+1}, impulses
  Integrate,      // x^{n+1} = x^n + h v^{n+1}
  Count
};
const char *stageName(Stage s);

struct StepProfile {
  std::array<double, static_cast<int>(Stage::Count)> seconds{};  // wall time per stage (s)
  int sweeps = 0;               // Gauss-Seidel sweeps this step (-)
  uint64_t row_updates = 0;     // contact rows visited by those sweeps (-)
  double residual = 0.0;        // last relative impulse change (-)
  double max_displacement = 0.0;  // largest |v^n| h among the grains at the start of the step (m)
  bool contacts_converged = true;
  int pressure_iterations = 0;  // (-)
  bool pressure_ok = true;
  std::string pressure_message;
  // Lowest index of a grain whose position is not finite after the step (-1: none). A state that
  // diverged must stop a run before the next step bins NaN positions into cells.
  int64_t first_non_finite = -1;
  double total() const;
};

// Built at the start of each step from the scene: nothing here is cached across steps.
struct StepContext {
  double h;                     // time step (s)
  Vec2 gravity;                 // (m/s^2)
  DetectParams detect;
  ContactSolveParams solve;
  double max_displacement;      // largest |v^n| h (m)
};

struct World;
using StageFn = void (*)(World &, const StepContext &, StepProfile &);
struct StageEntry {
  Stage id;
  StageFn run;
};

struct ContactState {
  CellList cells;
  std::vector<ContactRow> rows, scratch;
  RowLayout layout;                  // the rows as the solver takes them (its Layout); set by the colour stage
  std::vector<uint32_t> strip_begin; // first row of each detection strip
  DetectScratch detect_scratch;      // detection's per-strip buffers, reused every step
  WarmStart warm;
  ContactSolver solver;
  RelaxationControl relax;           // adaptive w (contacts.adaptive_relaxation); idle otherwise
};

struct World {
  Scene scene;                      // resolved scene
  Grains grains;
  double t = 0.0;                   // simulated time (s)
  int64_t step = 0;                 // steps done (-)
  std::size_t rained = 0;           // grains released so far (raining scenes)
  ContactState contacts;
  std::unique_ptr<GasPhase> gas;    // null when the scene has no gas: no grid, no solver
  std::vector<StageEntry> pipeline; // composed at load from the enabled effects
  StepProfile profile;              // of the last step
  double d_max = 0.0, d_mean = 0.0; // largest and mean diameter of the scene (m)
  OverlapRemovalStats overlap_removal;  // what grains.overlap_removal did at load (passes = 0: off)
};

// Composes the pipeline from the scene's enabled effects and validates the grains.
// Throws SceneError on bad input. `grains` are the initial grains (see engine/setup.hpp).
World makeWorld(const Scene &scene, Grains grains);
// Advances one step of scene.time.h.
void step(World &w);
// The context of the next step when the fastest grain moves at `max_speed` (m/s): step() takes it
// over its own grains, a distributed step over all ranks' (parallel/).
StepContext makeStepContext(const World &w, double max_speed);
// The stages composed for a scene, in order (for --help, logs and tests).
std::vector<Stage> composedStages(const World &w);

// Observables of the current state, SI units (the series.csv columns).
struct Observables {
  double t = 0;                 // (s)
  int64_t step = 0;
  std::size_t n_grains = 0, n_contacts = 0;
  int sweeps = 0;
  double residual = 0;
  double kinetic_energy = 0;    // sum m v^2 / 2 (J)
  double mean_vy = 0;           // grain-averaged vertical velocity (m/s)
  double max_overlap = 0;       // largest overlap over the rows, >= 0 (m)
  ContactError contact_error;   // of the last step's rows at v^{n+1} (m/s): docs/MODEL.md §6.4
  double max_speed = 0;         // (m/s)
  double p_bottom = 0, p_top = 0;  // (Pa), gas only
  double gas_mass = 0;          // integral phi P dA (Pa m^2), gas only
  int pressure_iters = 0;
};
Observables observe(const World &w);
// Sum of the wall impulses of the last step divided by h: the wall reaction force (N per m depth
// of a disc layer, i.e. N for our 3-D-sphere masses), components along x and y.
Vec2 wallReaction(const World &w);
// FNV-1a hash of the state (t, step, positions, velocities ordered by grain id, pressure): equal
// hashes mean bit-identical states.
uint64_t stateHash(const World &w);
// What went non-finite in the last step (w.profile.first_non_finite >= 0): the grain's id, index,
// position and velocity, the step and the time.
std::string nonFiniteReport(const World &w);

}  // namespace gg
