// Scene files: parsing, errors that name origin / field / value / allowed range, --set overrides,
// the round trip through sceneToToml, the built-in scenes and the reference page docs/SCENE.md.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <numbers>
#include <set>
#include <sstream>
#include <string>
#include <fmt/format.h>
#include <toml++/toml.h>
#include <unistd.h>

#include "io/scene_file.hpp"
#include "engine/setup.hpp"
#include "engine/world.hpp"

namespace gg {
namespace {

// The SceneError thrown by f (fails the test when none is thrown).
SceneError errorOf(const std::function<void()> &f) {
  try {
    f();
  } catch (const SceneError &e) {
    return e;
  } catch (const std::exception &e) {
    ADD_FAILURE() << "expected a SceneError, got: " << e.what();
    return SceneError("", "", "");
  }
  ADD_FAILURE() << "expected a SceneError, nothing was thrown";
  return SceneError("", "", "");
}

SceneError parseError(const std::string &text, const std::vector<std::string> &overrides = {}) {
  return errorOf([&] { parseScene(text, "test.toml", overrides); });
}

std::string valueString(const toml::node &n) {
  std::ostringstream os;
  os << toml::node_view<const toml::node>(&n);
  return os.str();
}

bool contains(const std::string &s, const std::string &part) { return s.find(part) != std::string::npos; }

#define EXPECT_CONTAINS(s, part) EXPECT_TRUE(contains((s), (part))) << "in: " << (s)

// A 14 mm x 17 mm scene with an explicit list of grains (d = 140 um).
std::string listScene(const std::string &grains) {
  return "name = \"list\"\n[grains]\nsource = \"list\"\nlist = [\n" + grains + "]\n";
}

// ---- syntax, keys, types ----------------------------------------------------------------------

TEST(SceneFile, SyntaxErrorNamesFileLineAndColumn) {
  const SceneError e = parseError("name = \"x\"\n[contacts]\nrestitution = = 0.5\n");
  EXPECT_EQ(e.origin, "test.toml");
  EXPECT_EQ(e.line, 3);
  EXPECT_GT(e.column, 0);
  EXPECT_CONTAINS(std::string(e.what()), "test.toml:3:");
  EXPECT_CONTAINS(std::string(e.what()), "TOML syntax error");
  // An unterminated table header on line 2.
  const SceneError e2 = parseError("name = \"x\"\n[contacts\n");
  EXPECT_EQ(e2.line, 2);
}

TEST(SceneFile, UnknownKeySuggestsTheNearestKnownKey) {
  const SceneError e = parseError("[contacts]\nrestitutoin = 0.5\n");
  EXPECT_EQ(e.field, "contacts.restitutoin");
  EXPECT_EQ(e.line, 2);
  EXPECT_CONTAINS(std::string(e.what()), "did you mean `contacts.restitution`?");
  // The right key in the wrong section.
  EXPECT_CONTAINS(std::string(parseError("[grains]\nrestitution = 0.5\n").what()), "did you mean `contacts.restitution`?");
  // A misspelt section.
  EXPECT_CONTAINS(std::string(parseError("[contact]\nrestitution = 0.5\n").what()), "did you mean `[contacts]`?");
  // Nothing near: the keys of the section are listed.
  const SceneError far = parseError("[time]\nzzzzzzzzzzzz = 1\n");
  EXPECT_CONTAINS(std::string(far.what()), "[time] has h, end");
  // Unknown keys inside a list grain.
  const SceneError g = parseError(listScene("{x = 0.001, y = 0.001, d = 1.4e-4, dd = 1}"));
  EXPECT_EQ(g.field, "grains.list[0].dd");
}

TEST(SceneFile, WrongTypeNamesTheExpectedType) {
  SceneError e = parseError("[contacts]\nrestitution = \"high\"\n");
  EXPECT_EQ(e.field, "contacts.restitution");
  EXPECT_EQ(e.value, "\"high\"");
  EXPECT_CONTAINS(e.allowed, "expected a number");
  EXPECT_CONTAINS(e.allowed, "a string");
  e = parseError("[contacts]\nmax_sweeps = 2.5\n");
  EXPECT_CONTAINS(e.allowed, "expected an integer");
  e = parseError("[gas]\nenabled = 1\n");
  EXPECT_CONTAINS(e.allowed, "expected true or false");
  e = parseError("[gas]\nsolver = \"umfpak\"\n");
  EXPECT_EQ(e.field, "gas.solver");
  EXPECT_CONTAINS(e.allowed, "\"cholmod\", \"umfpack\", \"cg\", \"cg-lagged\"");
  EXPECT_CONTAINS(e.allowed, "did you mean \"umfpack\"?");
  e = parseError("contacts = 3\n");
  EXPECT_CONTAINS(e.allowed, "expected a table [contacts]");
  e = parseError("[grains]\ncount = -5\n");
  EXPECT_EQ(e.field, "grains.count");
  EXPECT_CONTAINS(e.allowed, "[0, ");
}

TEST(SceneFile, IntegersAreAcceptedWhereNumbersAreExpected) {
  const Scene s = parseScene("[cell]\nwidth = 1\nheight = 2\n[gravity]\ng = 10\n", "test.toml");
  EXPECT_EQ(s.cell.width, 1.0);
  EXPECT_EQ(s.cell.height, 2.0);
  EXPECT_EQ(s.gravity.g, 10.0);
}

TEST(SceneFile, NaNIsRefusedNamingTheField) {
  SceneError e = parseError("[contacts]\nrestitution = nan\n");
  EXPECT_EQ(e.field, "contacts.restitution");
  EXPECT_EQ(e.value, "nan");
  EXPECT_EQ(e.line, 2);
  e = parseError("[time]\nh = nan\n");
  EXPECT_EQ(e.field, "time.h");
  EXPECT_CONTAINS(e.allowed, "(s)");
  e = parseError(listScene("{x = 0.001, y = 0.001, d = 1.4e-4},\n{x = nan, y = 0.001, d = 1.4e-4},\n"));
  EXPECT_EQ(e.field, "grains.list[1].x");
  EXPECT_EQ(e.line, 6);
  e = parseError("[output]\nsnapshot_times = [0.1, nan]\n");
  EXPECT_EQ(e.field, "output.snapshot_times[1]");
  e = parseError("[cell]\nwidth = inf\n");
  EXPECT_EQ(e.field, "cell.width");
  EXPECT_CONTAINS(e.allowed, "finite");
}

// ---- grains given in a list ---------------------------------------------------------------------

TEST(SceneFile, NegativeDiameterInAListNamesTheGrain) {
  const std::string grains =
      "{x = 0.001, y = 0.001, d = 1.4e-4},\n{x = 0.002, y = 0.001, d = 1.4e-4},\n"
      "{x = 0.003, y = 0.001, d = 1.4e-4},\n{x = 0.004, y = 0.001, d = -1e-4},\n";
  const SceneError e = parseError(listScene(grains));
  EXPECT_EQ(e.field, "grains.list[3].d");
  EXPECT_EQ(e.value, "-0.0001");
  EXPECT_EQ(e.origin, "test.toml");
  EXPECT_EQ(e.line, 8);
  EXPECT_CONTAINS(e.allowed, "> 0 (m");
  // The same scene built in code reaches makeWorld, which refuses it naming the same grain.
  Scene s;
  s.grains.source = GrainSource::List;
  for (int k = 0; k < 4; ++k) s.grains.list.push_back({0.001 * (k + 1), 0.001, k == 3 ? -1e-4 : 1.4e-4});
  const SceneError w = errorOf([&] { makeWorld(s, generateGrains(s)); });
  EXPECT_EQ(w.field, "grains.list[3].d");
  EXPECT_EQ(w.value, "-0.0001");
  // And validateGrains, the grains' own check, names it too.
  s.grains.list[3].d = 1.4e-4;
  Grains g = generateGrains(s);
  g.radius[3] = -5e-5;
  const SceneError v = errorOf([&] { validateGrains(g, s, "grains.list"); });
  EXPECT_EQ(v.field, "grains.list[3].d");
  EXPECT_EQ(v.value, "-0.0001");
}

TEST(SceneFile, GrainOutsideTheCellIsNamed) {
  const Scene s = parseScene(listScene("{x = 0.001, y = 0.001, d = 1.4e-4},\n{x = 0.01399, y = 0.005, d = 1.4e-4},\n"),
                             "test.toml");
  const SceneError e = errorOf([&] { makeWorld(s, generateGrains(s)); });
  EXPECT_CONTAINS(e.field, "grains.list[1]");
  EXPECT_CONTAINS(e.value, "0.01399");
  EXPECT_CONTAINS(e.allowed, "inside the cell");
  // The same grain inside the cell is accepted.
  const Scene ok = parseScene(listScene("{x = 0.001, y = 0.001, d = 1.4e-4},\n{x = 0.0138, y = 0.005, d = 1.4e-4},\n"),
                              "test.toml");
  EXPECT_NO_THROW(makeWorld(ok, generateGrains(ok)));
}

TEST(SceneFile, OverlappingInputGrainsAreBothNamed) {
  // Centres 130 um apart, d = 140 um: 10 um overlap, tolerance 1e-3 x 140 um = 0.14 um.
  const std::string grains =
      "{x = 0.001, y = 0.001, d = 1.4e-4},\n{x = 0.005, y = 0.005, d = 1.4e-4},\n{x = 0.00513, y = 0.005, d = 1.4e-4},\n";
  const Scene s = parseScene(listScene(grains), "test.toml");
  const SceneError e = errorOf([&] { makeWorld(s, generateGrains(s)); });
  EXPECT_CONTAINS(e.field, "grains.list[1]");
  EXPECT_CONTAINS(e.field, "grains.list[2]");
  EXPECT_CONTAINS(e.value, "overlap");
  EXPECT_CONTAINS(e.allowed, "overlap_tolerance");
  // Touching grains (overlap below the tolerance) are accepted.
  const Scene ok = parseScene(listScene("{x = 0.005, y = 0.005, d = 1.4e-4},\n{x = 0.00514, y = 0.005, d = 1.4e-4},\n"),
                              "test.toml");
  EXPECT_NO_THROW(makeWorld(ok, generateGrains(ok)));
}

TEST(SceneFile, ListGrainsReadWithOptionalFields) {
  const Scene s = parseScene(listScene("{x = 0.001, y = 0.002, d = 1.4e-4, vx = 0.5, vy = -1, label = 3},\n"
                                       "{x = 0.003, y = 0.004, d = 1.5e-4},\n"),
                             "test.toml");
  ASSERT_EQ(s.grains.list.size(), 2u);
  EXPECT_EQ(s.grains.list[0].vx, 0.5);
  EXPECT_EQ(s.grains.list[0].vy, -1.0);
  EXPECT_EQ(s.grains.list[0].label, 3);
  EXPECT_EQ(s.grains.list[1].vx, 0.0);
  EXPECT_EQ(s.grains.list[1].label, -1);
  const SceneError e = parseError(listScene("{x = 0.001, y = 0.002}\n"));
  EXPECT_EQ(e.field, "grains.list[0]");
  EXPECT_CONTAINS(e.allowed, "no `d`");
}

// ---- range checks (validateScene) ---------------------------------------------------------------

TEST(SceneValidate, EveryRangeErrorNamesFieldValueAndAllowedRange) {
  struct Case {
    std::vector<std::string> set;
    std::string field, allowed_part;
  };
  const std::vector<Case> cases = {
      {{"time.h=0"}, "time.h", "> 0 (s)"},
      {{"time.end=-1"}, "time.end", "> 0 (s)"},
      {{"cell.width=-0.01"}, "cell.width", "> 0 (m)"},
      {{"contacts.restitution=1.5"}, "contacts.restitution", "[0, 1]"},
      {{"contacts.tolerance=1"}, "contacts.tolerance", "(0, 1)"},
      {{"contacts.max_sweeps=0"}, "contacts.max_sweeps", ">= 1"},
      {{"contacts.relaxation=2"}, "contacts.relaxation", "(0, 2)"},
      {{"contacts.adaptive_relaxation=true", "contacts.solver=apgd"}, "contacts.adaptive_relaxation", "apgd"},
      {{"contacts.active_set=true", "contacts.solver=sequential"}, "contacts.active_set", "coloured and banded"},
      {{"contacts.active_set=true", "contacts.solver=jacobi"}, "contacts.active_set", "coloured and banded"},
      {{"contacts.max_colours=65"}, "contacts.max_colours", "[1, 64]"},
      {{"contacts.margin=-0.1"}, "contacts.margin", "[0, 1]"},
      {{"contacts.overlap_correction=1.5"}, "contacts.overlap_correction", "[0, 1]"},
      {{"contacts.reorder_interval=-1"}, "contacts.reorder_interval", ">= 0"},
      {{"gas.nodes_across=3"}, "gas.nodes_across", "[4, "},
      {{"gas.theta=0.5"}, "gas.theta", "[0.6, 1]"},
      {{"gas.rho2_min=0"}, "gas.rho2_min", "(0, 1)"},
      {{"gas.rho_max=1"}, "gas.rho_max", "(0, 1)"},
      {{"gas.rho_max=0.1"}, "gas.rho_max", "lower cutoff"},
      {{"gas.viscosity=0"}, "gas.viscosity", "(Pa s)"},
      {{"gas.p0=-1"}, "gas.p0", "(Pa)"},
      {{"gas.tolerance=0"}, "gas.tolerance", "(0, 1)"},
      {{"gas.lag=0"}, "gas.lag", ">= 1"},
      {{"grains.d_min=2e-4"}, "grains.d_max", ">= grains.d_min"},
      {{"grains.density=-1"}, "grains.density", "(kg/m^3)"},
      {{"cell.width=1e-4"}, "grains.d_max", "must fit"},
      {{"grains.lattice_spacing=0.9"}, "grains.lattice_spacing", ">= 1"},
      {{"grains.overlap_tolerance=-0.1"}, "grains.overlap_tolerance", "[0, 0.5]"},
      {{"grains.overlap_removal=0.01"}, "grains.overlap_removal", "[0, 0.001]"},
      {{"grains.trim_depth=-1e-3"}, "grains.trim_depth", ">= 0 (m)"},
      {{"grains.perturbation=2e-3"}, "grains.perturbation", "[0, 0.001] (d, the grain's own diameter"},
      {{"grains.perturbation=-1e-9"}, "grains.perturbation", "[0, 0.001]"},
      {{"grains.source=rain", "grains.perturbation=1e-9"}, "grains.perturbation", "no grains at t = 0"},
      {{"rain.batch=0"}, "rain.batch", "[1, "},
      {{"rain.interval=0"}, "rain.interval", "> 0 (s)"},
      {{"grains.source=rain", "rain.release_band=1e-4"}, "rain.release_band", "> grains.d_max"},
      {{"output.frame_width=8"}, "output.frame_width", "[16, 8192] (px)"},
      {{"output.series_interval=-1"}, "output.series_interval", ">= 0 (s)"},
      {{"output.snapshot_times=[0.1, -0.2]"}, "output.snapshot_times[1]", ">= 0 (s)"},
      {{"gravity.g=-9.81"}, "gravity.g", ">= 0"},
      {{"grains.source=rain", "gas.enabled=true"}, "gas.enabled", "rain"},
      {{"gas.enabled=true", "walls.enabled=false"}, "gas.enabled", "walls.enabled"},
      {{"grains.source=packing"}, "grains.packing_file", "packing file"},
      {{"grains.source=packing", "grains.packing_file=@nope"}, "grains.packing_file", "built-in"},
      {{"grains.source=list"}, "grains.list", "at least one grain"},
      {{"name="}, "name", "non-empty"},
  };
  for (const Case &c : cases) {
    const SceneError e = errorOf([&] { loadScene("pile", c.set); });
    EXPECT_EQ(e.field, c.field) << c.set[0];
    EXPECT_CONTAINS(e.allowed, c.allowed_part);
    EXPECT_FALSE(e.value.empty()) << c.set[0];
    // The origin is the --set that gave the value, or the scene when the field named is another one
    // of a relation (grains.d_max >= grains.d_min after --set grains.d_min=...).
    if (e.field == c.set.back().substr(0, c.set.back().find('='))) {
      EXPECT_EQ(e.origin, "--set " + c.set.back());
    } else {
      EXPECT_FALSE(e.origin.empty());
    }
  }
  // flip-small's 17 mm over l = 0.35 mm: the top row is 0.2 mm high, its node 25 um below the lid,
  // too close for an open top wall; 16.9 mm (48 rows, the node 0.275 mm below) is accepted.
  const SceneError top = errorOf([&] { loadScene("flip-small", {"gas.open_top=true"}); });
  EXPECT_EQ(top.field, "gas.open_top");
  EXPECT_CONTAINS(top.allowed, "less than l/4");
  EXPECT_NO_THROW(loadScene("flip-small", {"gas.open_top=true", "cell.height=0.0169"}));
  // A range error in a file points at its line.
  const SceneError f = parseError("name = \"x\"\n\n[gas]\ntheta = 0.5\n");
  EXPECT_EQ(f.field, "gas.theta");
  EXPECT_EQ(f.value, "0.5");
  EXPECT_EQ(f.line, 4);
  EXPECT_CONTAINS(std::string(f.what()), "test.toml:4:");
  // The defaults are valid.
  EXPECT_NO_THROW(validateScene(Scene{}));
}

// ---- --set overrides ------------------------------------------------------------------------------

TEST(SceneFile, SetOverridesApplyAndBadOnesAreRefused) {
  const Scene s = loadScene("pile", {"contacts.restitution=0.8", "gas.solver=umfpack", "contacts.solver = sequential",
                                     "output.snapshot_times=[0.1, 0.2]", "grains.count=1500", "gravity.enabled=false",
                                     "name=\"my pile\"", "grains.packing_file=some/file.h5"});
  EXPECT_EQ(s.contacts.restitution, 0.8);
  EXPECT_EQ(s.gas.solver, PressureSolverKind::Umfpack);
  EXPECT_EQ(s.contacts.solver, ContactSolverKind::Sequential);
  EXPECT_EQ(s.output.snapshot_times, (std::vector<double>{0.1, 0.2}));
  EXPECT_EQ(s.grains.count, 1500u);
  EXPECT_FALSE(s.gravity.enabled);
  EXPECT_EQ(s.name, "my pile");
  EXPECT_EQ(s.grains.packing_file, "some/file.h5");
  // A string field takes the text whatever it would parse as.
  EXPECT_EQ(loadScene("pile", {"name=inf"}).name, "inf");
  EXPECT_EQ(loadScene("pile", {"gas.cutoff_basis=3d"}).gas.cutoff_basis, CutoffBasis::ThreeD);
  EXPECT_EQ(loadScene("pile", {"description=two words, and = signs"}).description, "two words, and = signs");
  // Without the override the file's value holds.
  EXPECT_EQ(loadScene("pile").contacts.restitution, 0.5);
  // Later overrides win.
  EXPECT_EQ(loadScene("pile", {"contacts.restitution=0.8", "contacts.restitution=0.2"}).contacts.restitution, 0.2);

  SceneError e = errorOf([] { loadScene("pile", {"contacts.restitution=1.5"}); });
  EXPECT_EQ(e.field, "contacts.restitution");
  EXPECT_EQ(e.value, "1.5");
  EXPECT_EQ(e.origin, "--set contacts.restitution=1.5");
  e = errorOf([] { loadScene("pile", {"contacts.restitutio=0.5"}); });
  EXPECT_CONTAINS(e.allowed, "did you mean `contacts.restitution`?");
  e = errorOf([] { loadScene("pile", {"restitution=0.5"}); });
  EXPECT_CONTAINS(e.allowed, "did you mean `contacts.restitution`?");
  e = errorOf([] { loadScene("pile", {"contacts.max_sweeps=lots"}); });
  EXPECT_EQ(e.value, "\"lots\"");
  EXPECT_CONTAINS(e.allowed, "expected an integer");
  e = errorOf([] { loadScene("pile", {"gas.solver=umfpak"}); });
  EXPECT_CONTAINS(e.allowed, "did you mean \"umfpack\"?");
  e = errorOf([] { loadScene("pile", {"contacts.restitution"}); });
  EXPECT_CONTAINS(e.allowed, "section.key=value");
  e = errorOf([] { loadScene("pile", {"contacts=1"}); });
  EXPECT_CONTAINS(e.allowed, "is a section");
}

TEST(SceneFile, LoadsFilesAndNamesUnknownScenes) {
  const auto dir = std::filesystem::temp_directory_path() / fmt::format("gasgrain_scene_test_{}", ::getpid());
  std::filesystem::create_directories(dir);
  const auto path = dir / "my-scene.toml";
  std::ofstream(path) << "[contacts]\nrestitution = 0.25\n";
  const Scene s = loadScene(path.string(), {"time.end=0.01"});
  EXPECT_EQ(s.name, "my-scene");  // a file without a name takes its stem
  EXPECT_EQ(s.contacts.restitution, 0.25);
  EXPECT_EQ(s.time.end, 0.01);
  std::ofstream(path) << "[contacts]\nrestitution = 2\n";
  const SceneError bad = errorOf([&] { loadScene(path.string()); });
  EXPECT_EQ(bad.origin, path.string());
  EXPECT_EQ(bad.line, 2);
  std::filesystem::remove_all(dir);

  SceneError e = errorOf([] { loadScene("pil"); });
  EXPECT_CONTAINS(e.allowed, "did you mean `pile`?");
  e = errorOf([] { loadScene("/nonexistent/dir/x.toml"); });
  EXPECT_CONTAINS(e.allowed, "no such file");
  // Errors in a built-in scene name it.
  e = errorOf([] { loadScene("flip-small", {"gas.theta=0.1"}); });
  EXPECT_EQ(e.origin, "--set gas.theta=0.1");
}

// ---- the round trip --------------------------------------------------------------------------------

// Every field away from its default.
Scene everyFieldChanged() {
  Scene s;
  s.name = "all \"fields\"\\ changed";
  s.description = "tab\tnewline\n unicode µm ±";
  s.cell = {0.0123456789012345, 0.0234567890123456};
  GrainSettings &g = s.grains;
  g.source = GrainSource::List;
  g.count = 12345;
  g.d_min = 1.0 / 7000;
  g.d_max = 1.0 / 6000;
  g.density = 2500.5;
  g.seed = 9007199254740993ull;  // 2^53 + 1: not a double
  g.overlap_tolerance = 0.1 + 0.2;
  g.overlap_removal = 3e-7;
  g.packing_seed = 7;
  g.lattice_spacing = 1.25;
  g.packing_file = "@pack-small";
  g.transform = PackingTransform::FlipTrim;
  g.trim_depth = 5e-4;
  g.remove_above = 0.01;
  g.band_height = 2e-3;
  g.perturbation = 1e-9;
  g.perturbation_seed = 9007199254740995ull;  // not a double either
  g.packing_tiles = 3;
  g.list = {{0.001, 0.002, 1.4e-4, 0.1, -0.2, 7}, {std::numbers::pi * 1e-3, 0.003, 1.5e-4, 0, 0, -1}};
  s.rain = {17, 0.02, 3e-3, 0.05, 2e-4, 3.5};
  s.gravity = {false, 9.80665};
  s.walls.enabled = false;
  ContactSettings &c = s.contacts;
  c.enabled = false;
  c.restitution = 0.95;
  c.tolerance = 1e-6;
  c.max_sweeps = 777;
  c.solver = ContactSolverKind::Banded;  // not the default, and one that takes active_set
  c.relaxation = 1.3;
  c.adaptive_relaxation = true;
  c.active_set = true;
  c.margin = 0.1;
  c.predictive = !c.predictive;
  c.activation_gamma = 0.25;
  c.overlap_correction = 0.5;
  c.reorder_interval = 0;
  c.max_colours = 64;
  c.bands = 3;
  c.stop_on_cap = true;
  c.stop_rule = ContactStopRule::ContactError;
  c.error_tolerance = 3e-7;
  GasSettings &a = s.gas;
  a.enabled = true;
  a.nodes_across = 161;
  a.viscosity = 1.81e-5;
  a.p0 = 100000.25;
  a.rho2_min = 0.2;
  a.cutoff_basis = CutoffBasis::ThreeD;
  a.rho_max = 0.9;
  a.cutoff_in_capacity = true;
  a.diameter_basis = DiameterBasis::Sauter;
  a.velocity_average = VelocityAverage::Flux;
  a.solver = PressureSolverKind::Umfpack;  // not the default (cg-lagged since 9969d40)
  a.supernodal = true;
  a.parallel_solve = false;
  a.tolerance = 1e-12;
  a.max_iterations = 500;
  a.lag = 7;
  a.refresh_iterations = 9;
  a.guess_order = 2;
  a.theta = 0.75;
  a.linearised = true;
  a.open_left = a.open_right = a.open_bottom = a.open_top = true;
  a.stop_on_failure = true;
  s.time = {2.5e-6, 0.123};
  OutputSettings &o = s.output;
  o.series_interval = 2e-3;
  o.snapshot_interval = 0.0;
  o.snapshot_times = {0.0, 0.09, 1.0 / 3};
  o.frame_interval = 0.0;
  o.frame_width = 1024;
  o.colour_by = ColourBy::Velocity;
  o.checkpoint_interval = 0.0;
  o.progress_interval = 10.0;
  return s;
}

TEST(SceneFile, RoundTripReproducesEveryField) {
  const Scene s = everyFieldChanged();
  const std::string text = sceneToToml(s);
  // The changed scene is not valid as a whole (gas without walls), so read it without validation:
  // through toml++ and the reader, by checking the text is a fixed point and spot-checking values.
  Scene r;
  try {
    r = parseScene(text, "round trip");
    FAIL() << "expected the gas-without-walls scene to be refused";
  } catch (const SceneError &e) {
    EXPECT_EQ(e.field, "gas.enabled");
  }
  // With walls on, it is valid; the round trip must then be exact.
  Scene v = s;
  v.walls.enabled = true;
  const std::string vt = sceneToToml(v);
  r = parseScene(vt, "round trip");
  EXPECT_EQ(sceneToToml(r), vt);
  EXPECT_EQ(r.name, v.name);
  EXPECT_EQ(r.description, v.description);
  EXPECT_EQ(r.cell.width, v.cell.width);
  EXPECT_EQ(r.grains.seed, v.grains.seed);
  EXPECT_EQ(r.grains.overlap_tolerance, v.grains.overlap_tolerance);
  EXPECT_EQ(r.grains.overlap_removal, v.grains.overlap_removal);
  EXPECT_EQ(r.grains.packing_seed, v.grains.packing_seed);
  EXPECT_EQ(r.grains.perturbation, 1e-9);
  EXPECT_EQ(r.grains.perturbation_seed, 9007199254740995ull);
  EXPECT_EQ(r.grains.transform, PackingTransform::FlipTrim);
  EXPECT_EQ(r.grains.packing_tiles, 3);
  ASSERT_EQ(r.grains.list.size(), 2u);
  EXPECT_EQ(r.grains.list[1].x, std::numbers::pi * 1e-3);
  EXPECT_EQ(r.grains.list[0].label, 7);
  EXPECT_EQ(r.grains.list[0].vy, -0.2);
  EXPECT_EQ(r.rain.batch, 17u);
  EXPECT_EQ(r.gravity.g, 9.80665);
  EXPECT_EQ(r.contacts.max_sweeps, 777);
  EXPECT_EQ(r.gas.solver, PressureSolverKind::Umfpack);
  EXPECT_EQ(r.gas.cutoff_basis, CutoffBasis::ThreeD);
  EXPECT_TRUE(r.gas.open_top);
  EXPECT_EQ(r.time.h, 2.5e-6);
  EXPECT_EQ(r.output.snapshot_times, v.output.snapshot_times);
  EXPECT_EQ(r.output.colour_by, ColourBy::Velocity);
  Scene b = v;  // the one field everyFieldChanged() cannot change with gas.theta = 0.75
  b.gas.scheme = GasScheme::Bdf2;
  b.gas.theta = 1.0;
  const std::string bt = sceneToToml(b);
  EXPECT_NE(bt, vt);
  EXPECT_EQ(sceneToToml(parseScene(bt, "round trip")), bt);
  EXPECT_EQ(parseScene(bt, "round trip").gas.scheme, GasScheme::Bdf2);
  Scene f = v;  // gas.form = "conservative" refuses everyFieldChanged()'s umfpack
  f.gas.form = GasForm::Conservative;
  f.gas.solver = PressureSolverKind::Cg;
  const std::string ft = sceneToToml(f);
  EXPECT_NE(ft, vt);
  EXPECT_EQ(sceneToToml(parseScene(ft, "round trip")), ft);
  EXPECT_EQ(parseScene(ft, "round trip").gas.form, GasForm::Conservative);
  // Every key written differs from the default scene's text: nothing is left out of the writer.
  const toml::table changed = toml::parse(vt), defaults = toml::parse(sceneToToml(Scene{}));
  std::size_t keys = 0;
  for (auto &&[sec, node] : defaults) {
    if (!node.is_table()) {
      ++keys;
      EXPECT_NE(valueString(node), valueString(*changed.get(sec.str()))) << sec.str();
      continue;
    }
    for (auto &&[k, n] : *node.as_table()) {
      ++keys;
      const toml::node *c2 = changed[sec.str()][k.str()].node();
      ASSERT_NE(c2, nullptr) << sec.str() << "." << k.str();
      if (sec.str() == "walls") continue;  // walls.enabled = true was restored above
      if (sec.str() == "gas" && k.str() == "scheme") continue;  // bdf2 needs theta = 1: checked below
      if (sec.str() == "gas" && k.str() == "form") continue;  // conservative needs no umfpack: checked below
      EXPECT_NE(valueString(n), valueString(*c2)) << sec.str() << "." << k.str() << " not changed or not written";
    }
  }
  EXPECT_GE(keys, 73u);
}

TEST(SceneBuiltin, EveryBuiltinSceneRoundTripsExactly) {
  for (const auto &[name, description] : builtinScenes()) {
    const Scene s = loadScene(name);
    const std::string text = sceneToToml(s);
    const Scene r = parseScene(text, "round trip of " + name);
    EXPECT_EQ(sceneToToml(r), text) << name;
    EXPECT_EQ(r.grains.packing_file, s.grains.packing_file);
    EXPECT_EQ(r.output.snapshot_times, s.output.snapshot_times);
    EXPECT_EQ(r.gas.nodes_across, s.gas.nodes_across);
    EXPECT_EQ(r.time.h, s.time.h);
  }
}

// ---- the built-in scenes ---------------------------------------------------------------------------

TEST(SceneBuiltin, EveryBuiltinSceneParsesAndValidates) {
  const auto list = builtinScenes();
  std::set<std::string> names;
  for (const auto &[name, description] : list) {
    names.insert(name);
    Scene s;
    ASSERT_NO_THROW(s = loadScene(name)) << name;
    EXPECT_EQ(s.name, name) << "the TOML name of a built-in scene must be its file name";
    EXPECT_EQ(s.description, description);
    EXPECT_FALSE(description.empty()) << name;
    EXPECT_EQ(description.find('\n'), std::string::npos) << name << ": description must be one line";
    EXPECT_NO_THROW(validateScene(s)) << name;
  }
  for (const char *required : {"dry-small", "pile", "pack-paper", "pack-small", "rain-small", "flip", "flip-small",
                               "flip-small-long", "flip-glass", "flip-small-glass", "flip-a", "flip-small-a", "flip-b", "flip-small-b",
                               "bands", "bands-small", "pack-bands", "pack-bands-small"})
    EXPECT_TRUE(names.count(required)) << required;
  EXPECT_TRUE(builtinSceneText("no-such-scene").empty());
}

TEST(SceneBuiltin, SmallDryScenesBuildTheirGrains) {
  for (const char *name : {"dry-small", "pile", "rain-small"}) {
    const Scene s = loadScene(name);
    World w;
    ASSERT_NO_THROW(w = makeWorld(s, generateGrains(s))) << name;
    EXPECT_FALSE(w.gas) << name << " is dry";
    if (s.grains.source == GrainSource::Lattice) {
      EXPECT_EQ(w.grains.size(), s.grains.count) << name;
    }
  }
  EXPECT_GE(loadScene("pile").grains.count, 2000u);
}

// Packing scenes referenced as "@NAME" exist, make packings (deposit or rain), and fit their users.
TEST(SceneBuiltin, PackingReferencesPointAtMatchingPackingScenes) {
  int refs = 0;
  for (const auto &[name, description] : builtinScenes()) {
    const Scene s = loadScene(name);
    if (s.grains.source != GrainSource::Packing || s.grains.packing_file.front() != '@') continue;
    ++refs;
    const Scene p = loadScene(s.grains.packing_file.substr(1));
    EXPECT_TRUE(p.grains.source == GrainSource::Deposit || p.grains.source == GrainSource::Rain) << name;
    EXPECT_FALSE(p.gas.enabled) << p.name << ": packings are made with the gas off";
    // A tiled packing (grains.packing_tiles = n) fills a cell n times the packing scene's.
    const int n = s.grains.packing_tiles;
    EXPECT_EQ(n * p.cell.width, s.cell.width) << name;
    EXPECT_EQ(n * p.cell.height, s.cell.height) << name;
    EXPECT_EQ(p.grains.d_min, s.grains.d_min) << name;
    EXPECT_EQ(p.grains.d_max, s.grains.d_max) << name;
    // Same grid spacing l = 0.35 mm in every flipped run (160 across 56 mm).
    EXPECT_NEAR(s.cell.width / s.gas.nodes_across, 0.35e-3, 1e-12) << name;
  }
  EXPECT_GE(refs, 10);
}

// Column height of a packing scene at the packing fraction 0.83: count * pi/4 <d^2> / (0.83 W).
double expectedColumn(const Scene &p) {
  const double a = p.grains.d_min, b = p.grains.d_max;
  const double mean_d2 = (b * b * b - a * a * a) / (3 * (b - a));
  return static_cast<double>(p.grains.count) * std::numbers::pi / 4 * mean_d2 / (0.83 * p.cell.width);
}

TEST(SceneBuiltin, PackingScenesMatchThePaper) {
  const Scene paper = loadScene("pack-paper");
  EXPECT_EQ(paper.grains.count, 160000u);
  EXPECT_EQ(paper.cell.width, 0.056);
  EXPECT_EQ(paper.cell.height, 0.068);
  EXPECT_EQ(paper.grains.d_min, 126e-6);
  EXPECT_EQ(paper.grains.d_max, 154e-6);
  EXPECT_EQ(paper.grains.density, 1050.0);
  EXPECT_EQ(paper.grains.source, GrainSource::Deposit);
  EXPECT_NEAR(expectedColumn(paper), 53e-3, 1e-3);  // docs/MODEL.md §8: 52-54 mm
  for (const char *small : {"pack-small", "pack-bands-small"}) EXPECT_NEAR(expectedColumn(loadScene(small)), 13e-3, 0.5e-3) << small;
  EXPECT_NEAR(expectedColumn(loadScene("pack-bands")), 53e-3, 1e-3);
  const Scene bands = loadScene("pack-bands");
  EXPECT_NEAR(0.5 * (bands.grains.d_min + bands.grains.d_max), 210e-6, 1e-12);
  EXPECT_EQ(bands.grains.density, 2500.0);
  const Scene rain = loadScene("rain-small");
  EXPECT_EQ(rain.grains.source, GrainSource::Rain);
  EXPECT_EQ(rain.cell.width, 0.007);
}

TEST(SceneBuiltin, FlipScenesMatchThePaper) {
  const Scene f = loadScene("flip");
  EXPECT_EQ(f.grains.packing_file, "@pack-paper");
  EXPECT_EQ(f.grains.transform, PackingTransform::Flip);
  EXPECT_TRUE(f.gas.enabled);
  EXPECT_EQ(f.gas.viscosity, 1.8e-5);
  EXPECT_EQ(f.gas.p0, 101325.0);
  EXPECT_EQ(f.gas.nodes_across, 160);
  EXPECT_EQ(f.time.h, 1e-5);
  EXPECT_EQ(f.time.end, 0.7);
  EXPECT_EQ(f.output.snapshot_interval, 0.01);
  for (double t : {0.0, 0.09, 0.19, 0.28, 0.38, 0.47, 0.56, 0.66, 0.02, 0.04, 0.06})
    EXPECT_NE(std::find(f.output.snapshot_times.begin(), f.output.snapshot_times.end(), t), f.output.snapshot_times.end()) << t;
  const Scene s = loadScene("flip-small");
  EXPECT_EQ(s.grains.packing_file, "@pack-small");
  EXPECT_EQ(s.gas.nodes_across, 40);
  EXPECT_GT(s.time.end, 0.0);
  EXPECT_EQ(s.output.snapshot_interval, 0.005);
  // The small main study runs past the restitution series' 0.25 s, at the largest step measured to
  // keep its statistics within the ensemble spread; the early scene at the paper's.
  EXPECT_GE(loadScene("flip-small-long").time.end, 0.25);
  EXPECT_EQ(loadScene("flip-small-long").time.h, 4e-5);
  EXPECT_EQ(s.time.h, 1e-5);
}

// A variant differs from its base scene only in the fields that make it a variant.
TEST(SceneBuiltin, VariantsDifferFromTheirBaseOnlyWhereIntended) {
  struct Variant {
    const char *base, *name;
    std::function<void(Scene &)> undo;  // sets the variant's own fields back to the base's
  };
  const std::vector<Variant> variants = {
      {"flip", "flip-glass", [](Scene &s) { s.grains.density = 1050; }},
      {"flip-small-long", "flip-small-glass", [](Scene &s) { s.grains.density = 1050; }},
      {"flip", "flip-a", [](Scene &s) { s.grains.transform = PackingTransform::Flip; }},
      {"flip-small-long", "flip-small-a", [](Scene &s) { s.grains.transform = PackingTransform::Flip; }},
      {"flip", "flip-b", [](Scene &s) { s.grains.transform = PackingTransform::Flip; s.grains.trim_depth = 0; }},
      {"flip-small-long", "flip-small-b", [](Scene &s) { s.grains.transform = PackingTransform::Flip; s.grains.trim_depth = 0; }},
      {"flip", "bands", [](Scene &s) {
         s.grains.packing_file = "@pack-paper"; s.grains.density = 1050; s.grains.d_min = 126e-6;
         s.grains.d_max = 154e-6; s.grains.band_height = 0; s.output.colour_by = ColourBy::None; }},
      {"flip-small-long", "bands-small", [](Scene &s) {
         s.grains.packing_file = "@pack-small"; s.grains.density = 1050; s.grains.d_min = 126e-6;
         s.grains.d_max = 154e-6; s.grains.band_height = 0; s.output.colour_by = ColourBy::None; }},
      // flip-small's early series keeps h = 1e-5 s (its error there 0.65 %); the statistics to 0.3 s
      // hold within the spread at 4e-5 s (docs/STUDIES.md)
      {"flip-small-long", "flip-small", [](Scene &s) { s.time.end = 0.3; s.time.h = 4e-5; s.output.snapshot_times = {0.0, 0.02, 0.04, 0.06, 0.09, 0.125, 0.19, 0.25, 0.28}; }},
      {"pack-paper", "pack-small", [](Scene &s) { s.cell = {0.056, 0.068}; s.grains.count = 160000; }},
  };
  for (const Variant &v : variants) {
    const Scene base = loadScene(v.base);
    Scene s = loadScene(v.name);
    v.undo(s);
    s.name = base.name;
    s.description = base.description;
    EXPECT_EQ(sceneToToml(s), sceneToToml(base)) << v.name << " vs " << v.base;
  }
  // flip-small is flip scaled down by 4 at the same grid spacing.
  Scene s = loadScene("flip-small");
  const Scene f = loadScene("flip");
  EXPECT_DOUBLE_EQ(4 * s.cell.width, f.cell.width);
  EXPECT_DOUBLE_EQ(4 * s.cell.height, f.cell.height);
  EXPECT_EQ(4 * s.gas.nodes_across, f.gas.nodes_across);
}

// ---- every field of scene.hpp is in the field table -------------------------------------------------

// Number of members of an aggregate: the longest brace initialiser T{any, any, ...} that compiles.
struct AnyValue {
  template <class T>
  operator T() const;
};
template <class T, class... A>
concept BraceInitialisable = requires { T{std::declval<A>()...}; };
template <class T, class... A>
constexpr std::size_t memberCount() {
  if constexpr (BraceInitialisable<T, A..., AnyValue>) return memberCount<T, A..., AnyValue>();
  else return sizeof...(A);
}

TEST(SceneFile, EveryFieldOfSceneIsReadAndWritten) {
  // Keys written per section by sceneToToml (the field table).
  std::map<std::string, std::size_t> keys;
  const toml::table t = toml::parse(sceneToToml(Scene{}));
  for (auto &&[sec, node] : t) keys[node.is_table() ? std::string(sec.str()) : ""] += node.is_table() ? node.as_table()->size() : 1;
  // When one of these fails, a field was added to (or removed from) engine/scene.hpp: add it to the
  // field table of engine/io/scene_file.cpp, to validateScene (engine/scene_validate.cpp), to
  // docs/SCENE.md, and to everyFieldChanged() above.
  EXPECT_EQ(keys[""], 2u) << "Scene: name, description";
  EXPECT_EQ(memberCount<Scene>(), 2u + 9u) << "a section was added to Scene";
  EXPECT_EQ(keys["cell"], memberCount<CellBox>());
  EXPECT_EQ(keys["grains"], memberCount<GrainSettings>());
  EXPECT_EQ(keys["rain"], memberCount<RainSettings>());
  EXPECT_EQ(keys["gravity"], memberCount<GravitySettings>());
  EXPECT_EQ(keys["walls"], memberCount<WallSettings>());
  EXPECT_EQ(keys["contacts"], memberCount<ContactSettings>());
  EXPECT_EQ(keys["gas"], memberCount<GasSettings>());
  EXPECT_EQ(keys["time"], memberCount<TimeSettings>());
  EXPECT_EQ(keys["output"], memberCount<OutputSettings>());
  EXPECT_EQ(memberCount<GrainInit>(), 6u) << "grains.list entries are {x, y, d, vx, vy, label}";
}

// ---- the reference page --------------------------------------------------------------------------

// "`text`", appended (GCC 12 -O3 warns falsely, -Wrestrict, on a literal + std::string temporary).
std::string backticked(std::string_view text) {
  std::string s = "`";
  return s.append(text).append("`");
}

TEST(SceneDocs, EveryKeyIsDocumented) {
  std::ifstream in(std::string(GASGRAIN_SOURCE_DIR) + "/docs/SCENE.md");
  ASSERT_TRUE(in) << "docs/SCENE.md missing";
  std::stringstream doc;
  doc << in.rdbuf();
  const std::string page = doc.str();
  Scene s;
  s.grains.list = {{0.001, 0.001, 1.4e-4}};
  const toml::table t = toml::parse(sceneToToml(s));
  std::size_t keys = 0;
  for (auto &&[sec, node] : t) {
    if (!node.is_table()) {
      ++keys;
      EXPECT_CONTAINS(page, backticked(sec.str()));
      continue;
    }
    for (auto &&[k, n] : *node.as_table()) {
      ++keys;
      EXPECT_CONTAINS(page, backticked(std::string(sec.str()).append(".").append(k.str())));
    }
  }
  EXPECT_GE(keys, 73u);
  for (const auto &[name, description] : builtinScenes()) EXPECT_CONTAINS(page, backticked(name));
}

}  // namespace
}  // namespace gg

namespace gg {
// ---- found by fuzzing (tests/fuzz/fuzz_scene.cpp, docs/HARD_CASES.md) ---------------------------

// Arrays and tables in error messages are written by scene_file.cpp itself: streaming them through
// toml++ 3.3's formatter was undefined behaviour for any float below 1 (log10 < 0 cast to size_t),
// inf, nan or INT64_MIN (negated), e.g. the misspelt section below. UBSan in the clang fuzz build saw it;
// the GCC builds here use the prebuilt toml++ and cannot, so this checks the text we now write.
TEST(SceneFile, ArraysAndTablesInMessagesAreWrittenInline) {
  SceneError e = parseError("[contact]\nrestitution = 0.5\n");
  EXPECT_EQ(e.field, "contact");
  EXPECT_EQ(e.value, "{ restitution = 0.5 }");
  e = parseError("[cell]\nwidth = [0.02, -9223372036854775808, inf, -nan, { a = 1e-300 }]\n");
  EXPECT_EQ(e.field, "cell.width");
  EXPECT_EQ(e.value, "[ 0.02, -9223372036854775808, inf, nan, { a = 1e-300 } ]");
  EXPECT_CONTAINS(e.allowed, "got an array");
  // Long values are cut at 80 characters.
  std::string many = "[output]\nframe_width = [";
  for (int k = 0; k < 1000; ++k) many += "0.5, ";
  e = parseError(many + "0.5]\n");
  EXPECT_EQ(e.value.size(), 80u);
  EXPECT_EQ(e.value.substr(77), "...");
}

// A --set value that is not TOML is taken as a bare string, unchecked by the TOML parser; invalid
// UTF-8 there was accepted and then written into the run directory's scene.toml, which no longer read
// back (`gasgrain run --resume` refused it). The same for a file stem taken as the name.
TEST(SceneFile, TextFieldsMustBeValidUtf8) {
  for (const std::string bad : {"\xff", "a\xc3", "\xc0\xaf", "\xed\xa0\x80", "\xf4\x90\x80\x80", "\x80"}) {
    SceneError e = errorOf([&] { loadScene("pile", {"description=" + bad}); });
    EXPECT_EQ(e.field, "description");
    EXPECT_CONTAINS(e.allowed, "valid UTF-8");
    EXPECT_EQ(e.origin, "--set description=" + bad);
    e = errorOf([&] { loadScene("pile", {"name=x" + bad}); });
    EXPECT_EQ(e.field, "name");
    e = errorOf([&] { loadScene("pile", {"grains.packing_file=" + bad}); });
    EXPECT_EQ(e.field, "grains.packing_file");
  }
  // Valid UTF-8 (2-, 3- and 4-byte forms) is taken and round-trips.
  const Scene s = loadScene("pile", {"description=\xc2\xb5m \xe2\x80\xaf \xf0\x9f\x98\x80 \x7f end"});
  EXPECT_EQ(s.description, "\xc2\xb5m \xe2\x80\xaf \xf0\x9f\x98\x80 \x7f end");
  const std::string text = sceneToToml(s);
  EXPECT_EQ(sceneToToml(parseScene(text, "round trip")), text);

  const auto dir = std::filesystem::temp_directory_path() / fmt::format("gasgrain_utf8_test_{}", ::getpid());
  std::filesystem::create_directories(dir);
  const auto path = dir / "bad\xff.toml";
  std::ofstream(path) << "[contacts]\nrestitution = 0.25\n";
  const SceneError e = errorOf([&] { loadScene(path.string()); });
  EXPECT_EQ(e.field, "name");
  EXPECT_EQ(e.origin, path.string());
  std::ofstream(path) << "name = \"named\"\n";
  EXPECT_EQ(loadScene(path.string()).name, "named");  // a name in the file replaces the stem
  std::filesystem::remove_all(dir);
}

namespace {
// Prints the message of each kind of bad input (docs/HARD_CASES.md's table of bad inputs reads from this output) and
// checks each starts with its origin and names its field.
TEST(SceneFile, ErrorMessagesNameOriginFieldValueAndAllowed) {
  struct Bad {
    std::string text;
    std::vector<std::string> set;
    std::string field;
  };
  const std::vector<Bad> bad = {
      {"[contacts]\nrestitution = = 0.5\n", {}, ""},
      {"[contacts]\nrestitutoin = 0.5\n", {}, "contacts.restitutoin"},
      {"[contacts]\nrestitution = 1.5\n", {}, "contacts.restitution"},
      {"[contacts]\nrestitution = \"high\"\n", {}, "contacts.restitution"},
      {"[time]\nh = nan\n", {}, "time.h"},
      {"[grains]\nsource = \"list\"\nlist = [{x = 0.001, y = 0.001, d = -1e-4}]\n", {}, "grains.list[0].d"},
      {"[grains]\nsource = \"lattic\"\n", {}, "grains.source"},
      {"[grains]\nsource = \"rain\"\n[gas]\nenabled = true\n", {}, "gas.enabled"},
      {"", {"gas.solver=umfpak"}, "gas.solver"},
      {"", {"gas.theta=0.5"}, "gas.theta"},
  };
  for (const Bad &b : bad) {
    const SceneError e = errorOf([&] { parseScene(b.text, "bad.toml", b.set); });
    std::printf("    %s\n", e.what());
    EXPECT_EQ(e.field, b.field);
    EXPECT_EQ(std::string(e.what()).rfind(b.set.empty() ? "bad.toml:" : "--set ", 0), 0u) << e.what();
  }
}
}  // namespace
}  // namespace gg
