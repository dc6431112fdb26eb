// Range checks of every scene setting, in one place. Each error names the field (section.key, as in
// the scene file), the value and the allowed range with its unit. Checks of the grains themselves
// (overlaps, inside the cell) are validateGrains (engine/setup.cpp); the origin of a value (file and
// line, or --set) and whether "@NAME" names a built-in scene are io/scene_file.cpp's.
#include <fmt/format.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <string_view>
#include <vector>

#include "core/gas_grid.hpp"
#include "core/scene.hpp"

namespace gg {

namespace {

std::string num(double v) { return fmt::format("{}", v); }

[[noreturn]] void refuse(const std::string &field, const std::string &value, const std::string &allowed) {
  throw SceneError(field, value, allowed);
}

// NaN fails every comparison, so each check is written as !(allowed) and refuses it too; infinities
// are refused explicitly.
void finite(const std::string &f, double v, const char *unit) {
  if (!std::isfinite(v)) refuse(f, num(v), fmt::format("must be a finite number ({})", unit));
}
void positive(const std::string &f, double v, const char *unit) {
  finite(f, v, unit);
  if (!(v > 0)) refuse(f, num(v), fmt::format("must be > 0 ({})", unit));
}
void nonNegative(const std::string &f, double v, const char *unit, const char *note = "") {
  finite(f, v, unit);
  if (!(v >= 0)) refuse(f, num(v), fmt::format("must be >= 0 ({}){}", unit, note));
}
// lo <= v <= hi, with open ends where asked.
void inRange(const std::string &f, double v, double lo, double hi, bool lo_open, bool hi_open, const char *unit) {
  finite(f, v, unit);
  const bool ok = (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
  if (!ok)
    refuse(f, num(v), fmt::format("must lie in {}{}, {}{} ({})", lo_open ? "(" : "[", num(lo), num(hi), hi_open ? ")" : "]", unit));
}
void intAtLeast(const std::string &f, long long v, long long lo, const char *note = "") {
  if (v < lo) refuse(f, std::to_string(v), fmt::format("must be an integer >= {} (-){}", lo, note));
}
void intInRange(const std::string &f, long long v, long long lo, long long hi, const char *unit = "-") {
  if (v < lo || v > hi) refuse(f, std::to_string(v), fmt::format("must be an integer in [{}, {}] ({})", lo, hi, unit));
}

// Strict UTF-8 (no overlong forms, no surrogates, nothing above U+10FFFF), as TOML requires of every
// string: a text field is written to the run directory's scene.toml, which must read back. Text from
// a scene file is checked by the TOML parser already; a --set value taken as a bare string, or a file
// stem taken as the name, is not.
bool validUtf8(std::string_view s) {
  for (std::size_t i = 0; i < s.size();) {
    const auto b = static_cast<unsigned char>(s[i]);
    std::size_t n;
    uint32_t cp;
    if (b < 0x80) { ++i; continue; }
    if (b >= 0xC2 && b <= 0xDF) { n = 1; cp = b & 0x1F; }
    else if (b >= 0xE0 && b <= 0xEF) { n = 2; cp = b & 0x0F; }
    else if (b >= 0xF0 && b <= 0xF4) { n = 3; cp = b & 0x07; }
    else return false;  // a continuation byte, C0/C1 (overlong) or F5..FF
    if (s.size() - i <= n) return false;
    for (std::size_t k = 1; k <= n; ++k) {
      const auto c = static_cast<unsigned char>(s[i + k]);
      if ((c & 0xC0) != 0x80) return false;
      cp = (cp << 6) | (c & 0x3F);
    }
    if ((n == 2 && cp < 0x800) || (n == 3 && cp < 0x10000) || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF))
      return false;
    i += n + 1;
  }
  return true;
}

void utf8Text(const std::string &f, const std::string &v) {
  if (!validUtf8(v))
    refuse(f, "\"" + v + "\"", "must be valid UTF-8 text (it is written to the run directory's scene.toml)");
}

// "coloured and banded": the names of the contact solvers that have a feature.
std::string solversWith(bool ContactSolverInfo::*feature) {
  std::vector<std::string_view> names;
  for (const ContactSolverInfo &k : kContactSolvers)
    if (k.*feature) names.push_back(k.name);
  std::string out;
  for (std::size_t n = 0; n < names.size(); ++n)
    out.append(n == 0 ? "" : n + 1 == names.size() ? " and " : ", ").append(names[n]);
  return out;
}

void validateCell(const CellBox &c) {
  positive("cell.width", c.width, "m");
  positive("cell.height", c.height, "m");
}

void validateGrainSettings(const Scene &s) {
  const GrainSettings &g = s.grains;
  // Grain ids are 32-bit.
  intInRange("grains.count", static_cast<long long>(std::min<std::size_t>(g.count, INT64_MAX)), 0, UINT32_MAX);
  positive("grains.d_min", g.d_min, "m");
  finite("grains.d_max", g.d_max, "m");
  if (!(g.d_max >= g.d_min))
    refuse("grains.d_max", num(g.d_max), fmt::format("must be >= grains.d_min = {} m", num(g.d_min)));
  if (!(g.d_max < s.cell.width) || !(g.d_max < s.cell.height))
    refuse("grains.d_max", num(g.d_max),
           fmt::format("grains must fit in the cell: must be < cell.width = {} m and < cell.height = {} m",
                       num(s.cell.width), num(s.cell.height)));
  positive("grains.density", g.density, "kg/m^3");
  if (g.seed > static_cast<uint64_t>(INT64_MAX))
    refuse("grains.seed", std::to_string(g.seed), fmt::format("must be an integer in [0, {}] (-), a TOML integer", INT64_MAX));
  inRange("grains.overlap_tolerance", g.overlap_tolerance, 0, 0.5, false, false, "-, a fraction of the mean diameter");
  inRange("grains.overlap_removal", g.overlap_removal, 0, 1e-3, false, false,
          "-, a fraction of d_max; 0 = keep the initial overlaps");
  finite("grains.lattice_spacing", g.lattice_spacing, "-");
  if (!(g.lattice_spacing >= 1))
    refuse("grains.lattice_spacing", num(g.lattice_spacing), "must be >= 1 (-, a multiple of d_max; below 1 lattice grains overlap)");
  nonNegative("grains.trim_depth", g.trim_depth, "m");
  nonNegative("grains.remove_above", g.remove_above, "m", "; 0 keeps all grains");
  nonNegative("grains.band_height", g.band_height, "m", "; 0 = no band labels");
  // Far below any physical scale: 1e-3 d is the default overlap tolerance, so a perturbed packing
  // stays a valid input.
  if (g.packing_tiles < 1 || g.packing_tiles > 16)
    refuse("grains.packing_tiles", std::to_string(g.packing_tiles), "must be 1 to 16 (n x n copies of the packing)");
  inRange("grains.perturbation", g.perturbation, 0, 1e-3, false, false, "d, the grain's own diameter; 0 = off");
  if (g.perturbation_seed > static_cast<uint64_t>(INT64_MAX))
    refuse("grains.perturbation_seed", std::to_string(g.perturbation_seed),
           fmt::format("must be an integer in [0, {}] (-), a TOML integer", INT64_MAX));
  if (g.packing_seed > static_cast<uint64_t>(INT64_MAX))
    refuse("grains.packing_seed", std::to_string(g.packing_seed),
           fmt::format("must be an integer in [0, {}] (-), a TOML integer; 0 = the packing scene's own seed", INT64_MAX));
  if (g.perturbation > 0 && g.source == GrainSource::Rain)
    refuse("grains.perturbation", num(g.perturbation),
           "must be 0 with source = \"rain\": a raining run has no grains at t = 0 to perturb (vary grains.seed instead)");
  switch (g.source) {
    case GrainSource::Packing:
      if (g.packing_file.empty())
        refuse("grains.packing_file", "\"\"",
               "source = \"packing\" needs a packing file: a path, or \"@NAME\" for the packing made by built-in scene NAME");
      break;
    case GrainSource::List:
      if (g.list.empty())
        refuse("grains.list", "[]", "source = \"list\" needs at least one grain {x, y, d} (m)");
      break;
    case GrainSource::Lattice:
    case GrainSource::Rain:
    case GrainSource::Deposit: break;
  }
  for (std::size_t k = 0; k < g.list.size(); ++k) {
    const GrainInit &e = g.list[k];
    const std::string p = fmt::format("grains.list[{}]", k);
    finite(p + ".x", e.x, "m");
    finite(p + ".y", e.y, "m");
    positive(p + ".d", e.d, "m, a diameter");
    finite(p + ".vx", e.vx, "m/s");
    finite(p + ".vy", e.vy, "m/s");
  }
}

void validateRain(const Scene &s) {
  const RainSettings &r = s.rain;
  intInRange("rain.batch", static_cast<long long>(std::min<std::size_t>(r.batch, INT64_MAX)), 1, UINT32_MAX);
  positive("rain.interval", r.interval, "s");
  positive("rain.release_band", r.release_band, "m");
  nonNegative("rain.speed", r.speed, "m/s, downward");
  positive("rain.rest_speed", r.rest_speed, "m/s");
  positive("rain.max_time", r.max_time, "s");
  if (s.grains.source == GrainSource::Rain) {
    if (!(r.release_band > s.grains.d_max && r.release_band <= s.cell.height))
      refuse("rain.release_band", num(r.release_band),
             fmt::format("must be > grains.d_max = {} m (a grain must fit in the band) and <= cell.height = {} m",
                         num(s.grains.d_max), num(s.cell.height)));
  }
}

void validateContacts(const ContactSettings &c) {
  inRange("contacts.restitution", c.restitution, 0, 1, false, false, "-");
  inRange("contacts.tolerance", c.tolerance, 0, 1, true, true, "-, relative impulse change");
  positive("contacts.error_tolerance", c.error_tolerance, "m/s, a contact error");
  intAtLeast("contacts.max_sweeps", c.max_sweeps, 1);
  inRange("contacts.relaxation", c.relaxation, 0, 2, true, true, "-");
  const ContactSolverInfo &solver = contactSolverInfo(c.solver);
  if (c.stop_rule == ContactStopRule::ContactError && !solver.error_stop)
    refuse("contacts.stop_rule", "\"contact-error\"",
           fmt::format("only the {} solvers stop on the contact error: \"impulse-change\", or one of those",
                       solversWith(&ContactSolverInfo::error_stop)));
  if (c.active_set && !solver.active_set)
    refuse("contacts.active_set", "true",
           fmt::format("only the {} solvers sweep an active set: false, or one of those", solversWith(&ContactSolverInfo::active_set)));
  if (c.adaptive_relaxation && !solver.relaxation)
    refuse("contacts.adaptive_relaxation", "true",
           fmt::format("{} has no relaxation factor to adapt: false, or another solver", solver.name));
  inRange("contacts.margin", c.margin, 0, 1, false, false, "-, a fraction of d_max");
  inRange("contacts.activation_gamma", c.activation_gamma, 0, 1, false, false, "-");
  inRange("contacts.overlap_correction", c.overlap_correction, 0, 1, false, false, "-; 0 = pure Moreau-Jean");
  intAtLeast("contacts.reorder_interval", c.reorder_interval, 0, "; 0 = never");
  intInRange("contacts.max_colours", c.max_colours, 1, 64);
  intInRange("contacts.bands", c.bands, 1, 4096);
}

// Gas and rain together, and gas without walls: what a scene may not combine with gas.
void validateGasInScene(const Scene &s) {
  if (!s.gas.enabled) return;
  if (s.grains.source == GrainSource::Rain)
    refuse("gas.enabled", "true",
           "gas cannot be on with grains.source = \"rain\": grains raining into a gas-filled cell is not a "
           "model we have (the paper rains its packing with the gas off, docs/MODEL.md §8); make the packing first, "
           "then load it with source = \"packing\"");
  if (!s.walls.enabled)
    refuse("gas.enabled", "true", "the gas grid covers the closed cell: gas needs walls.enabled = true");
}

void validateTime(const TimeSettings &t) {
  positive("time.h", t.h, "s");
  positive("time.end", t.end, "s");
}

void validateOutput(const OutputSettings &o) {
  nonNegative("output.series_interval", o.series_interval, "s");
  nonNegative("output.snapshot_interval", o.snapshot_interval, "s", "; 0 = none");
  for (std::size_t k = 0; k < o.snapshot_times.size(); ++k)
    nonNegative(fmt::format("output.snapshot_times[{}]", k), o.snapshot_times[k], "s");
  nonNegative("output.frame_interval", o.frame_interval, "s", "; 0 = none");
  intInRange("output.frame_width", o.frame_width, 16, 8192, "px");
  nonNegative("output.checkpoint_interval", o.checkpoint_interval, "s", "; 0 = none");
  nonNegative("output.progress_interval", o.progress_interval, "s");
}

}  // namespace

void validateGas(const GasSettings &g, const CellBox &cell) {
  intInRange("gas.nodes_across", g.nodes_across, 4, 100000);
  positive("gas.viscosity", g.viscosity, "Pa s");
  positive("gas.p0", g.p0, "Pa");
  inRange("gas.rho2_min", g.rho2_min, 0, 1, true, true, "-, a 2-D solid fraction");
  // The upper clamp of the 3-D fraction must lie above the lower cutoff (2/3 rho2_min with basis 2d).
  const double rho_min = g.cutoff_basis == CutoffBasis::TwoD ? (2.0 / 3.0) * g.rho2_min : g.rho2_min;
  inRange("gas.rho_max", g.rho_max, 0, 1, true, true, "-, a 3-D solid fraction");
  if (!(g.rho_max > rho_min))
    refuse("gas.rho_max", num(g.rho_max),
           fmt::format("must be > the lower cutoff of the 3-D fraction, {} (-) from gas.rho2_min and gas.cutoff_basis",
                       num(rho_min)));
  inRange("gas.tolerance", g.tolerance, 0, 1, true, true, "-, relative residual");
  intAtLeast("gas.max_iterations", g.max_iterations, 1);
  intAtLeast("gas.lag", g.lag, 1, ", steps between preconditioner refreshes");
  intAtLeast("gas.refresh_iterations", g.refresh_iterations, 0, "; 0 = only every gas.lag steps");
  intInRange("gas.guess_order", g.guess_order, 0, 2);
  // theta = 1/2 (Crank-Nicolson) rings on grid-scale modes at the usual h (docs/MODEL.md §5).
  inRange("gas.theta", g.theta, 0.6, 1, false, false, "-; 1 = backward Euler, below 0.6 rings (docs/MODEL.md §5)");
  // BDF2 replaces the theta weighting of the diffusion: it is implicit at n+1 alone.
  if (g.scheme == GasScheme::Bdf2 && !(g.theta == 1.0))
    refuse("gas.theta", num(g.theta),
           "must be 1 with gas.scheme = \"bdf2\" (BDF2 has no theta weighting, its diffusion is at n+1); a theta "
           "below 1 needs gas.scheme = \"backward-euler\"");
  // The conservative form keeps phi^{n-1} beside phi^n, one level; BDF2 would need phi^{n-2} as well.
  if (g.form == GasForm::Conservative && g.scheme == GasScheme::Bdf2)
    refuse("gas.form", "\"conservative\"",
           "is written for gas.scheme = \"backward-euler\" (the theta scheme); with \"bdf2\" use gas.form = "
           "\"advective\"");
  // Its grain-motion term is an explicit flux div(phi P u) on the right-hand side; umfpack's
  // non-symmetric system puts the advection, upwinded, in the matrix instead.
  if (g.form == GasForm::Conservative && g.solver == PressureSolverKind::Umfpack)
    refuse("gas.form", "\"conservative\"",
           "needs a symmetric pressure system (gas.solver = cg-lagged, cg, cholmod or petsc), not umfpack");
  if (!g.enabled) return;
  const GasGrid grid = gasGridFor(cell, g.nodes_across);
  if (grid.ny < 4)
    refuse("gas.nodes_across", std::to_string(g.nodes_across),
           fmt::format("the grid (spacing {} m) has {} rows over cell.height = {} m; at least 4 are needed",
                       num(grid.l), grid.ny, num(cell.height)));
  // An open lid sets p = 0 on the face at the top node's distance h_top - l/2; closer than l/4 the
  // one-sided flux l / d would dwarf the rest of the row's equation.
  const double d_top = grid.topNodeToWall();
  if (g.open_top && d_top < 0.25 * grid.l)
    refuse("gas.open_top", "true",
           fmt::format("the top node sits {} m below the open top wall (cell.height / l = {}), less than l/4; "
                       "choose gas.nodes_across so that cell.height / l is an integer or its fraction is not in "
                       "[0.5, 0.75)",
                       num(d_top), num(cell.height / grid.l)));
}

void validateScene(const Scene &s) {
  if (s.name.empty()) refuse("name", "\"\"", "must be a non-empty string (names outputs and packing caches)");
  utf8Text("name", s.name);
  utf8Text("description", s.description);
  utf8Text("grains.packing_file", s.grains.packing_file);
  validateCell(s.cell);
  validateGrainSettings(s);
  validateRain(s);
  finite("gravity.g", s.gravity.g, "m/s^2");
  if (!(s.gravity.g >= 0))
    refuse("gravity.g", num(s.gravity.g), "must be >= 0 (m/s^2); gravity points along -y (flip the packing to turn it)");
  validateContacts(s.contacts);
  validateGas(s.gas, s.cell);
  validateGasInScene(s);
  validateTime(s.time);
  validateOutput(s.output);
}

}  // namespace gg
