#pragma once
// The scene: every setting of a run, one struct per concern, each field with its default and unit;
// docs/SCENE.md is the reference page of the same fields. validateScene checks them all in one place
// (core/scene_validate.cpp); io/scene_file reads them from TOML and points an error at its line.
// The engine never reads a file: it gets a Scene. OutputSettings, contacts.stop_on_cap and
// gas.stop_on_failure are read only by the run driver (tools/driver), never by the engine.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/errors.hpp"
#include "core/grains.hpp"
#include "core/solver_list.hpp"

namespace gg {

// Where the initial grains come from.
enum class GrainSource {
  Lattice,  // a loose lattice filling the bottom of the cell (fast, for tests)
  Rain,     // physical raining in batches at random x, then settling [docs/MODEL.md §8]
  Deposit,  // geometric deposition (drop and roll to rest on two supports), then CD relaxation
  Packing,  // a stored packing file (gasgrain pack), optionally transformed
  List,     // an explicit list in the scene file
};

// How a stored packing is placed into the cell [docs/MODEL.md §8].
enum class PackingTransform {
  None,       // as stored
  Flip,       // rotate 180 deg about the cell centre: (x, y) -> (W - x, H - y)  (interface C)
  Translate,  // move up without rotation so that the top of the packing touches the lid (interface A)
  FlipTrim,   // remove grains above (top - trim_depth), then flip (interface B)
};

struct GrainInit {
  double x = 0, y = 0;    // centre (m)
  double d = 0;           // diameter (m)
  double vx = 0, vy = 0;  // velocity (m/s)
  int32_t label = -1;
};

struct GrainSettings {
  GrainSource source = GrainSource::Lattice;
  std::size_t count = 400;        // number of grains (lattice, rain, deposit) (-)
  double d_min = 126e-6;          // smallest diameter, uniform distribution (m)
  double d_max = 154e-6;          // largest diameter (m)
  double density = 1050.0;        // material density rho_g (kg/m^3); polystyrene 1050, glass 2500
  uint64_t seed = 1;              // RNG seed for diameters and raining positions (-)
  double overlap_tolerance = 1e-3;  // largest input overlap allowed, as a fraction of the mean d (-)
  // Before t = 0, move the grains by the least displacement that leaves no overlap larger than this
  // fraction of d_max (engine/overlap_removal.hpp); 0 = keep the initial grains' overlaps (-, × d_max).
  double overlap_removal = 0.0;
  // Lattice: square-ish lattice with this spacing as a multiple of d_max, filled bottom-up (-).
  double lattice_spacing = 1.05;
  // Packing file (source = packing) and its placement.
  std::string packing_file;
  PackingTransform transform = PackingTransform::None;
  // n x n copies of the packing side by side and stacked (tools/driver/tile_packing.hpp), before
  // the transform: a large packing from a stored one without settling anew (-); 1 = the packing.
  int packing_tiles = 1;
  double trim_depth = 0.0;        // FlipTrim: depth below the free surface removed before flipping (m)
  double remove_above = 0.0;      // crop: drop grains whose centre lies above this height (m); 0 = keep all
  // Labels: horizontal bands of initial position, alternating 0/1, this thick (m); 0 = no labels.
  double band_height = 0.0;
  // Ensembles of equivalent runs: each initial grain's centre moves by perturbation * d_i * (a, b),
  // a, b uniform in [-1, 1) from perturbation_seed, far below any physical scale; 0 = off (-, units
  // of the grain's own diameter d_i).
  double perturbation = 0.0;
  uint64_t perturbation_seed = 1;  // seed of the perturbation's draws (-)
  // Ensembles over packings: with packing_file = "@NAME", > 0 makes the packing from scene NAME with
  // grains.seed = packing_seed (another packing drawn from the same distribution, cached apart);
  // 0 = NAME's own packing (-).
  uint64_t packing_seed = 0;
  std::vector<GrainInit> list;    // source = list
};

struct RainSettings {
  std::size_t batch = 200;        // grains released per batch (-)
  double interval = 0.01;         // simulated time between batches (s)
  double release_band = 2e-3;     // thickness of the band at the top where a batch appears (m)
  double speed = 0.0;             // initial downward speed of released grains (m/s)
  double rest_speed = 1e-4;       // rest criterion: rms grain speed below this (m/s)
  double max_time = 20.0;         // give up settling after this much simulated time (s)
};

struct GravitySettings {
  bool enabled = true;
  double g = 9.81;                // acceleration along -y (m/s^2)
};

struct WallSettings {
  bool enabled = true;            // the four walls of the closed cell
};

// When a contact solve stops (docs/MODEL.md §6.4).
enum class ContactStopRule {
  ImpulseChange,  // the relative impulse change sum|dP| / sum|P| of a sweep below contacts.tolerance
  ContactError,   // the contact error max_k |min(u_k + b_k, W_kk p_k)| below contacts.error_tolerance
};

struct ContactSettings {
  bool enabled = true;
  double restitution = 0.5;       // Newton normal restitution e (-), 0 <= e <= 1
  double tolerance = 1e-4;        // relative impulse change sum|dP| / sum|P| to stop (-)
  ContactStopRule stop_rule = ContactStopRule::ImpulseChange;
  // contact-error: stop when the contact error is below this (m/s); g h = 9.8e-5 m/s at h = 1e-5 s.
  double error_tolerance = 1e-6;
  // Sweep cap (-); reaching it is reported, never silent. It only catches a solve that does not
  // converge: the cold first steps after a flip, with no warm start, need a few thousand sweeps.
  int max_sweeps = 10000;
  ContactSolverKind solver = ContactSolverKind::Coloured;
  // Over-relaxation factor of the projected GS update (-), 0 < w < 2; the fixed point does not
  // depend on it (measured cost against w: docs/STUDIES.md). jacobi: the factor on the mass-split
  // step (converges for 0 < w < 2); apgd: not used.
  double relaxation = 1.8;
  // true: w follows the regime, starting from `relaxation`, by probes of neighbouring values on a
  // ladder within [min(1, relaxation), 1.98] (engine/relaxation_control.hpp); GS solvers and jacobi.
  bool adaptive_relaxation = false;
  // coloured and banded: between full sweeps, sweep only the rows with P != 0 after the last full
  // one; the solve ends only on a full sweep below `tolerance` (solvers/contact/gauss_seidel.cpp).
  bool active_set = false;
  double margin = 0.05;           // candidate gap margin delta, as a fraction of d_max (-)
  // Activation [docs/MODEL.md §6, §11]: with `predictive` every candidate pair within the margin is a
  // row (open ones as u+ >= -g/h, or as an impact u+ >= -e u^n when e > 0 and the pair would close
  // within the step at u^n), so no contact that closes within the step is missed, even one closed by
  // other impulses of the same step. Otherwise a pair is active when g + gamma h u^n <= 0.
  bool predictive = true;
  double activation_gamma = 0.5;  // (-) used when predictive = false; 0.5 = Siconos, 0 = touching only
  double overlap_correction = 0.2;  // beta: an overlap g < 0 separates at >= beta |g| / h (-); 0 = pure Moreau-Jean
  int reorder_interval = 50;      // spatially reorder grains every this many steps (-); 0 = never
  int max_colours = 32;           // parallel colour budget before the serial overflow colour (-), <= 64
  int bands = 16;                 // banded and strip solvers: horizontal bands, half of them run at once (-), >= 1
  bool stop_on_cap = false;       // true: a solve that hits the sweep cap stops the run cleanly
};

enum class CutoffBasis { TwoD, ThreeD };
enum class VelocityAverage { Mass, Flux };
enum class DiameterBasis { Mean, Sauter };  // mean d, or <d^3>/<d^2>
// Time scheme of the pressure step [docs/MODEL.md §5]: the theta scheme (theta = 1: backward Euler),
// or BDF2, second order and L-stable in the gas alone (gas.theta must then be 1).
enum class GasScheme { BackwardEuler, Bdf2 };
// Form of the pressure step's capacity and grain-motion terms [docs/MODEL.md §5]: the advective form
// of equation (1), phi dP/dt with the source -P div u (the paper's), or the conservative form
// (phi^n P^{n+1} - phi^{n-1} P^n)/h + div(phi P u), whose discrete gas mass is constant to the
// solver tolerance with closed walls.
enum class GasForm { Advective, Conservative };

struct GasSettings {
  bool enabled = false;
  int nodes_across = 40;          // grid nodes across the width (-); 160 in the paper
  double viscosity = 1.8e-5;      // gas viscosity mu (Pa s); air
  double p0 = 101325.0;           // reference / initial absolute pressure P0 (Pa)
  double rho2_min = 0.25;         // lower cutoff on the solid fraction (-) [docs/MODEL.md §3]
  CutoffBasis cutoff_basis = CutoffBasis::TwoD;
  // Upper clamp on the 3-D solid fraction rho used in kappa and phi (-); a safety bound for overlapping
  // or grid-sized grains (CIC can then give rho2 > 1.5, phi <= 0). Inactive in packings (rho ~ 0.56).
  double rho_max = 0.95;
  bool cutoff_in_capacity = false;
  DiameterBasis diameter_basis = DiameterBasis::Mean;
  VelocityAverage velocity_average = VelocityAverage::Mass;
  // cg-lagged: CG to `tolerance` on a CHOLMOD factor refreshed every `lag` steps (its cost against
  // refactorising every step: bench/README.md).
  PressureSolverKind solver = PressureSolverKind::CgLagged;
  bool supernodal = false;        // cholmod: supernodal instead of simplicial factorisation
  // cholmod, cg-lagged with the simplicial factor: the triangular solves on two workers, the two
  // halves of the nested-dissection tree at once (solvers/pressure/subtree_solve.hpp). The same bits
  // for any worker count; differs from the serial solve by round-off (the top separator's sums).
  bool parallel_solve = true;
  double tolerance = 1e-10;       // cg, cg-lagged: relative residual (-)
  int max_iterations = 1000;      // cg, cg-lagged (-)
  int lag = 50;                   // cg-lagged: refactorise the preconditioner every this many steps (-)
  // cg-lagged: also refactorise before the next solve when a solve needed more than this many CG
  // iterations; 0 = only every `lag` steps (-). The factor ages faster once the grains move fast.
  int refresh_iterations = 0;
  // cg, cg-lagged: initial guess extrapolated in time from the last pressures, 0 = p^n, 1 = linear
  // (2p^n - p^(n-1)), 2 = quadratic (3p^n - 3p^(n-1) + p^(n-2)) (-). Only the iteration count
  // depends on it; the quadratic guess wins only on smooth motion (docs/STUDIES.md).
  int guess_order = 1;
  double theta = 1.0;             // time scheme: 1 = backward Euler; 0.6 <= theta <= 1 allowed (-)
  // "backward-euler" (the theta scheme above) or "bdf2": (3/2 p^{n+1} - 2 p^n + 1/2 p^{n-1}) / h for the
  // capacity term, backward Euler on the first step (no p^{n-1}); requires theta = 1.
  GasScheme scheme = GasScheme::BackwardEuler;
  GasForm form = GasForm::Advective;
  bool linearised = false;        // conductivity with P0 instead of P (-)
  // Dirichlet p = 0 (open to P0) per wall instead of the closed-wall Neumann condition.
  bool open_left = false, open_right = false, open_bottom = false, open_top = false;
  bool stop_on_failure = false;   // true: a failed / non-converged pressure solve stops the run
};

struct TimeSettings {
  double h = 1e-5;                // time step (s)
  double end = 0.05;              // end time (s)
};

enum class ColourBy { None, Label, Velocity };

struct OutputSettings {
  double series_interval = 1e-3;  // series.csv row every (s)
  double snapshot_interval = 0.01;  // HDF5 grain (and field) snapshot every (s); 0 = none
  std::vector<double> snapshot_times;  // extra snapshot times (s)
  double frame_interval = 0.01;   // PNG frame every (s); 0 = none
  int frame_width = 600;          // PNG width (px); height follows the cell's aspect
  ColourBy colour_by = ColourBy::None;
  double checkpoint_interval = 60.0;  // wall-clock time between checkpoints (s); 0 = none
  double progress_interval = 2.0;     // wall-clock time between progress lines (s)
};

struct Scene {
  std::string name = "unnamed";
  std::string description;
  CellBox cell;
  GrainSettings grains;
  RainSettings rain;
  GravitySettings gravity;
  WallSettings walls;
  ContactSettings contacts;
  GasSettings gas;
  TimeSettings time;
  OutputSettings output;
};

// g h, the velocity one step of gravity adds (m/s), 0 without gravity: the scale the contact error is
// read against (docs/MODEL.md §6.4).
inline double gravityStepVelocity(const Scene &s) { return s.gravity.enabled ? s.gravity.g * s.time.h : 0.0; }

// Range checks of every field, each error naming the field, its value and the allowed range with its
// unit (SceneError). The checks of the gas settings alone are validateGas, which GasPhase also runs.
void validateScene(const Scene &s);
void validateGas(const GasSettings &g, const CellBox &cell);

}  // namespace gg
