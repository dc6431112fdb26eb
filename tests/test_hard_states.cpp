// The stored hard states (tools/driver/hard_states.hpp): the table, the pile generator, making a
// short state into a scratch cache, keeping a current one, and the `gasgrain state` CLI.
#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <string>

#include "engine/world.hpp"
#include "io/checkpoint.hpp"
#include "io/scene_file.hpp"
#include "tests/test_support.hpp"
#include "tools/driver/hard_states.hpp"

namespace {

using namespace gg;
using gg::testing_support::TempDir;
using gg::testing_support::slurp;

TEST(HardStates, NamesAreUniqueAndEachSceneLoads) {
  std::set<std::string> names;
  for (const HardState &s : hardStates()) {
    EXPECT_TRUE(names.insert(s.name).second) << s.name;
    EXPECT_FALSE(s.description.empty()) << s.name;
    EXPECT_GT(s.steps, 0) << s.name;
    EXPECT_NO_THROW(hardStateScene(s)) << s.name;
    if (s.start == HardStart::Tiled) {
      EXPECT_FALSE(builtinSceneText(s.packing).empty()) << s.name;
    }
    EXPECT_EQ(findHardState(s.name), &s);
  }
  EXPECT_EQ(findHardState("no-such-state"), nullptr);
  EXPECT_EQ(hardStateScene(*findHardState("heap-156k")).grains.transform, PackingTransform::None);
  EXPECT_EQ(hardStateScene(*findHardState("flow-156k")).grains.transform, PackingTransform::Flip);
  EXPECT_FALSE(hardStateScene(*findHardState("pile-100")).gas.enabled);
}

TEST(HardStates, PilesAreHexagonalStacksThatFitTheirCells) {
  EXPECT_EQ(pileGrainCount(100), 450);
  EXPECT_EQ(pileGrainCount(400), 1800);  // hard-tall-pile's count
  const double d = kPileDiameter;
  const Grains g = pileGrains(4, 0.0007, d, kPileGap);
  ASSERT_EQ(g.size(), 18u);  // 5 + 4 + 5 + 4
  EXPECT_DOUBLE_EQ(g.x[5].x, d);                                    // odd rows start in the first groove
  EXPECT_NEAR(g.x[5].y - g.x[0].y, 0.5 * std::sqrt(3.0) * d + kPileGap, 1e-15);
  for (std::size_t i = 0; i < g.size(); ++i)
    for (std::size_t j = i + 1; j < g.size(); ++j) EXPECT_GE(norm(g.x[j] - g.x[i]), d * (1 - 1e-12)) << i << " " << j;
  // Each pile passes makeWorld's input checks (inside the cell, no overlap) under its own scene.
  for (const char *name : {"pile-100", "pile-200", "pile-400"}) {
    const HardState &s = *findHardState(name);
    const Scene scene = hardStateScene(s);
    const World w = makeWorld(scene, hardStateGrains(s, scene, nullptr));
    EXPECT_EQ(static_cast<int64_t>(w.grains.size()), pileGrainCount(s.layers)) << name;
  }
}

TEST(HardStates, SidecarRoundTrips) {
  HardStateRecord r;
  r.name = "x";
  r.scene = "flip-small";
  r.overrides = {"grains.transform=none", "output.series_interval=\"a\\b\""};
  r.t = 0.0123456789012345;
  r.step = 1234;
  r.grains = 156800;
  r.rows = 400000;
  r.wall_seconds = 12.5;
  r.state_hash = 0xfedcba9876543210ull;
  r.format_version = kCheckpointFormatVersion;
  r.recipe_hash = 0x0123456789abcdefull;
  const HardStateRecord b = parseHardStateJson(hardStateJson(r), "test");
  EXPECT_EQ(b.name, r.name);
  EXPECT_EQ(b.scene, r.scene);
  EXPECT_EQ(b.overrides, r.overrides);
  EXPECT_EQ(b.t, r.t);
  EXPECT_EQ(b.step, r.step);
  EXPECT_EQ(b.grains, r.grains);
  EXPECT_EQ(b.rows, r.rows);
  EXPECT_EQ(b.state_hash, r.state_hash);
  EXPECT_EQ(b.format_version, r.format_version);
  EXPECT_EQ(b.recipe_hash, r.recipe_hash);
  EXPECT_THROW(parseHardStateJson("{\"scene\": \"x\"}", "test"), std::runtime_error);  // no name
  EXPECT_THROW(parseHardStateJson("{\"name\": \"x\",", "test"), std::runtime_error);
}

TEST(HardStates, MakesAShortPileAndKeepsItUnlessForced) {
  TempDir tmp("hard_states_make");
  const HardState &s = *findHardState("pile-100");
  HardStateOptions o;
  o.dir = tmp.path / "states";
  o.steps = 5;
  const MadeHardState m = makeHardState(s, o);
  EXPECT_FALSE(m.kept);
  EXPECT_EQ(m.file, o.dir / "pile-100.ckpt");
  const Checkpoint c = readCheckpoint(m.file);
  EXPECT_EQ(c.grains.size(), 450u);
  EXPECT_EQ(c.step, 5);
  EXPECT_NEAR(c.t, 5e-5, 1e-15);
  EXPECT_FALSE(c.has_gas);

  const HardStateRecord r = parseHardStateJson(slurp(o.dir / "pile-100.json"), "sidecar");
  EXPECT_EQ(r.name, "pile-100");
  EXPECT_EQ(r.scene, "hard-tall-pile");
  EXPECT_EQ(r.overrides, s.overrides);
  EXPECT_EQ(r.step, 5);
  EXPECT_EQ(r.grains, 450u);
  EXPECT_GT(r.rows, 0u);
  EXPECT_EQ(r.state_hash, c.state_hash);
  EXPECT_EQ(r.format_version, kCheckpointFormatVersion);

  // The stored state is current for the recipe that made it, stale for the table's 200 steps.
  EXPECT_TRUE(storedHardState(s, o.dir, 5).current);
  const StoredHardState full = storedHardState(s, o.dir);
  EXPECT_TRUE(full.stored);
  EXPECT_FALSE(full.current);
  EXPECT_NE(full.why.find("stale"), std::string::npos) << full.why;

  // Made again without force: kept, byte for byte; with force: made anew, the same state.
  const std::string bytes = slurp(m.file);
  const auto mtime = std::filesystem::last_write_time(m.file);
  const MadeHardState again = makeHardState(s, o);
  EXPECT_TRUE(again.kept);
  EXPECT_EQ(std::filesystem::last_write_time(m.file), mtime);
  EXPECT_EQ(slurp(m.file), bytes);
  o.force = true;
  const MadeHardState forced = makeHardState(s, o);
  EXPECT_FALSE(forced.kept);
  EXPECT_EQ(forced.record.state_hash, r.state_hash);  // deterministic

  // The state restores into a World of its stored scene with another contact solver.
  Scene other = parseScene(c.scene_toml, "stored", {"contacts.solver=coloured"});
  World w = makeWorld(other, Grains{});
  EXPECT_NO_THROW(restoreState(w, c));
}

#ifdef GASGRAIN_CLI
TEST(HardStates, CliListsStatesAndRefusesUnknownNames) {
  TempDir tmp("hard_states_cli");
  const auto list = gg::testing_support::gasgrain("state list", tmp);
  EXPECT_EQ(list.rc, 0) << list.err;
  for (const HardState &s : hardStates()) EXPECT_NE(list.out.find(s.name), std::string::npos) << s.name;
  EXPECT_NE(list.out.find((tmp.path / "cache" / "states" / "pile-100.ckpt").string()), std::string::npos) << list.out;

  const auto bad = gg::testing_support::gasgrain("state make pile-100 no-such-state", tmp);
  EXPECT_EQ(bad.rc, 2);
  EXPECT_NE(bad.err.find("no state named 'no-such-state'"), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("pile-400"), std::string::npos) << bad.err;
  EXPECT_FALSE(std::filesystem::exists(tmp.path / "cache" / "states" / "pile-100.ckpt"));  // nothing made

  const auto help = gg::testing_support::gasgrain("state make --help", tmp);
  EXPECT_EQ(help.rc, 0);
  EXPECT_NE(help.out.find("--force"), std::string::npos);
}
#endif

}  // namespace
