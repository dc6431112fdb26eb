#include "tools/driver/hard_states.hpp"

#include <fmt/format.h>

#include <charconv>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <type_traits>

#include "core/hash.hpp"
#include "engine/setup.hpp"
#include "engine/world.hpp"
#include "io/atomic_file.hpp"
#include "io/checkpoint.hpp"
#include "io/json.hpp"
#include "io/scene_file.hpp"
#include "tools/driver/initial_grains.hpp"
#include "tools/driver/tile_packing.hpp"

namespace gg {

namespace {

// The pile scenes: hard-tall-pile (strip solver, e = 0.5, gas off) cut to `height` (m); its
// 1800-disc list is replaced by the grains built here, so the stored scene says lattice. The cell is
// 1e-4 wider than its 5 discs: where the wide rows fit wall to wall exactly, overlap correction can
// ask a row of overlaps to open faster than the row's gaps allow, and the contact problem of such a
// step has no solution (docs/HARD_CASES.md); the slack keeps every step's problem solvable.
std::vector<std::string> pileOverrides(int layers, const char *height) {
  return {"cell.width=0.00070007", fmt::format("cell.height={}", height), "grains.source=lattice",
          fmt::format("grains.count={}", pileGrainCount(layers)), "grains.list=[]"};
}

// Functions, not namespace-scope vectors: the table is built during other files' static
// initialisation (the benchmarks register one per state).
std::vector<std::string> cell156k() { return cell156kSettings(); }
std::vector<std::string> pinned(std::vector<std::string> a = {}) { return pinnedFlipSettings(std::move(a)); }

std::vector<std::string> plus(std::vector<std::string> a, const std::vector<std::string> &b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

}  // namespace

std::vector<std::string> pinnedFlipSettings(std::vector<std::string> extra) {
  extra.insert(extra.begin(), {"time.h=1e-5", "grains.overlap_removal=0"});
  return extra;
}

std::vector<std::string> cell156kSettings() {
  return {"cell.width=0.056", "cell.height=0.068", "gas.nodes_across=160"};
}

int64_t pileGrainCount(int layers, int across) {
  return static_cast<int64_t>((layers + 1) / 2) * across + static_cast<int64_t>(layers / 2) * (across - 1);
}

const std::vector<HardState> &hardStates() {
  static const std::vector<HardState> table = [] {
    std::vector<HardState> t;
    t.push_back({"flow-160k",
                 "the flowing column: scene flip (pack-paper, 160 000 grains, 56 mm x 68 mm, gas on) 10 ms after the "
                 "flip",
                 "flip", pinned(), HardStart::Scene, "", 1, 0, 1000,
                 "needs the pack-paper packing, made on first use (several minutes), then 1000 steps of 160 000 "
                 "grains (minutes)"});
    t.push_back({"flow-156k",
                 "BM_Step/156k's stand-in: pack-small tiled 4 x 4 (156 800 grains) flipped in the 56 mm x 68 mm cell, "
                 "gas on, 10 ms after the flip",
                 "flip-small", pinned(cell156k()), HardStart::Tiled, "pack-small", 4, 0, 1000,
                 "1000 steps of 156 800 grains (minutes)"});
    t.push_back({"heap-small",
                 "the small heap after breakthrough: flip-small-long (9 800 grains, 14 mm x 17 mm, gas on) at t = 0.22 s",
                 "flip-small-long", pinned(), HardStart::Scene, "", 1, 0, 22000,
                 "22 000 steps of 9 800 grains (~4 min on 2 cores)"});
    t.push_back({"heap-156k",
                 "a loaded heap: pack-small tiled 4 x 4 (156 800 grains, ~52 mm deep: ~430 layers) resting on the "
                 "floor of the 56 mm x 68 mm cell, gas on, 2 ms from rest",
                 "flip-small", pinned(plus(cell156k(), {"grains.transform=none"})), HardStart::Tiled, "pack-small", 4, 0, 200,
                 "200 steps of 156 800 grains (~2.5 min on 2 cores)"});
    const std::pair<int, const char *> piles[] = {{100, "0.014"}, {200, "0.026"}, {400, "0.05"}};
    for (const auto &[layers, height] : piles)
      t.push_back({fmt::format("pile-{}", layers),
                   fmt::format("{} layers of equal discs (d = 140 um, 5 and 4 across, {} grains) stacked in a 0.7 mm x "
                               "{} mm cell, gas off, 2 ms from rest: settled and loaded",
                               layers, pileGrainCount(layers), std::stod(height) * 1e3),
                   "hard-tall-pile", pileOverrides(layers, height), HardStart::Pile, "", 1, layers, 200,
                   fmt::format("200 steps of {} grains (seconds)", pileGrainCount(layers))});
    return t;
  }();
  return table;
}

const HardState *findHardState(std::string_view name) {
  for (const HardState &s : hardStates())
    if (s.name == name) return &s;
  return nullptr;
}

std::string hardStateNames() {
  std::string out;
  for (const HardState &s : hardStates()) out += (out.empty() ? "" : ", ") + s.name;
  return out;
}

std::string hardStateRecipe(const HardState &s) {
  std::string out = "scene " + s.scene;
  for (const std::string &o : s.overrides) out += " --set " + o;
  switch (s.start) {
    case HardStart::Scene: out += ", its own initial grains"; break;
    case HardStart::Tiled: out += fmt::format(", {} tiled {} x {}", s.packing, s.tiles, s.tiles); break;
    case HardStart::Pile: out += fmt::format(", {} rows of discs built in code", s.layers); break;
  }
  return out + fmt::format(", {} steps", s.steps);
}

Grains pileGrains(int layers, double width, double d, double gap) {
  const int across = static_cast<int>(std::lround(width / d));
  if (layers < 1 || across < 2)
    throw std::invalid_argument(fmt::format("pileGrains: {} layers of {} discs across", layers, across));
  Grains g;
  const double dy = 0.5 * std::sqrt(3.0) * d + gap;
  for (int r = 0; r < layers; ++r) {
    const double y = 0.5 * d + gap + r * dy;
    const bool odd = r % 2 != 0;
    for (int k = 0; k < across - (odd ? 1 : 0); ++k) g.add({(k + 0.5 + (odd ? 0.5 : 0.0)) * d, y}, 0.5 * d);
  }
  return g;
}

Scene hardStateScene(const HardState &s, const std::vector<std::string> &extra) {
  return loadScene(s.scene, plus(s.overrides, extra));
}

Grains hardStateGrains(const HardState &s, const Scene &scene, std::ostream *log) {
  switch (s.start) {
    case HardStart::Scene: return initialGrains(scene, log);
    case HardStart::Tiled: {
      Packing pk = builtinPacking(s.packing, "packing", s.packing, log);
      Grains g = s.tiles > 1 ? tilePacking(pk, s.tiles).grains : std::move(pk.grains);
      placePacking(g, scene);
      return g;
    }
    case HardStart::Pile: return pileGrains(s.layers, scene.cell.width, kPileDiameter, kPileGap);
  }
  return {};
}

std::filesystem::path hardStatesDir() { return packingCacheDir().parent_path() / "states"; }
std::filesystem::path hardStateFile(const std::filesystem::path &dir, std::string_view name) {
  return dir / (std::string(name) + ".ckpt");
}
std::filesystem::path hardStateSidecar(const std::filesystem::path &dir, std::string_view name) {
  return dir / (std::string(name) + ".json");
}

// The hashes as 16 hex digits: a JSON number (a double) would round a 64-bit hash.
std::string hardStateJson(const HardStateRecord &r) {
  Json overrides = Json::array();
  for (const std::string &o : r.overrides) overrides.push(o);
  return Json::object()
      .set("name", r.name)
      .set("scene", r.scene)
      .set("overrides", std::move(overrides))
      .set("t", r.t)
      .set("step", r.step)
      .set("grains", r.grains)
      .set("rows", r.rows)
      .set("wall_seconds", std::round(r.wall_seconds * 1e3) / 1e3)  // ms are enough
      .set("state_hash", fmt::format("{:016x}", r.state_hash))
      .set("format_version", static_cast<double>(r.format_version))
      .set("recipe_hash", fmt::format("{:016x}", r.recipe_hash))
      .dump(2);
}

// Only "name" is required: a field left out keeps its default.
HardStateRecord parseHardStateJson(std::string_view text, const std::string &origin) {
  const Json j = Json::parse(text, origin);
  if (j.type() != Json::Type::Object) throw std::runtime_error(origin + ": expected an object");
  const auto fail = [&](std::string_view key, std::string_view what) {
    throw std::runtime_error(fmt::format("{}: \"{}\" {}", origin, key, what));
  };
  const auto field = [&](std::string_view key, Json::Type type, std::string_view what) -> const Json * {
    const Json *v = j.find(key);
    if (v && v->type() != type) fail(key, what);
    return v;
  };
  const auto string = [&](std::string_view key, std::string &out) {
    if (const Json *v = field(key, Json::Type::String, "must be a string")) out = v->string();
  };
  const auto number = [&](std::string_view key, auto &out) {
    using T = std::remove_reference_t<decltype(out)>;
    const Json *v = field(key, Json::Type::Number, "must be a number");
    if (!v) return;
    const double x = v->number();
    if constexpr (std::is_integral_v<T>) {
      // T's range is [-2^digits, 2^digits) or [0, 2^digits): bounds a double holds exactly.
      const double top = std::ldexp(1.0, std::numeric_limits<T>::digits);
      if (!(x == std::floor(x) && x >= (std::is_signed_v<T> ? -top : 0.0) && x < top))
        fail(key, fmt::format("must be a whole number in range, not {}", x));
    }
    out = static_cast<T>(x);
  };
  const auto hash = [&](std::string_view key, uint64_t &out) {
    const Json *v = field(key, Json::Type::String, "must be a hexadecimal hash in a string");
    if (!v) return;
    const std::string &s = v->string();
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), out, 16);
    if (s.empty() || ec != std::errc() || end != s.data() + s.size())
      fail(key, fmt::format("must be a hexadecimal hash, not \"{}\"", s));
  };
  HardStateRecord r;
  if (!j.find("name")) fail("name", "is missing");
  string("name", r.name);
  string("scene", r.scene);
  if (const Json *o = field("overrides", Json::Type::Array, "must be an array of strings"))
    for (const Json &x : o->items()) {
      if (x.type() != Json::Type::String) fail("overrides", "must be an array of strings");
      r.overrides.push_back(x.string());
    }
  number("t", r.t);
  number("step", r.step);
  number("grains", r.grains);
  number("rows", r.rows);
  number("wall_seconds", r.wall_seconds);
  number("format_version", r.format_version);
  hash("state_hash", r.state_hash);
  hash("recipe_hash", r.recipe_hash);
  return r;
}

uint64_t hardStateRecipeHash(const HardState &s, int64_t steps) {
  const Scene scene = hardStateScene(s);
  return fnv1a(fmt::format("{}|{}|{}|{}|{}|{}|{}", sceneToToml(scene), static_cast<int>(s.start), s.packing, s.tiles,
                           s.layers, steps, kCheckpointFormatVersion));
}

StoredHardState storedHardState(const HardState &s, const std::filesystem::path &dir, int64_t steps) {
  StoredHardState out;
  out.file = hardStateFile(dir, s.name);
  const std::filesystem::path json = hardStateSidecar(dir, s.name);
  std::error_code ec;
  if (!std::filesystem::exists(out.file, ec) || !std::filesystem::exists(json, ec)) {
    out.why = "not made";
    return out;
  }
  try {
    std::ifstream in(json, std::ios::binary);
    std::ostringstream text;
    text << in.rdbuf();
    out.record = parseHardStateJson(text.str(), json.string());
  } catch (const std::exception &e) {
    out.why = std::string("unreadable sidecar (") + e.what() + ")";
    return out;
  }
  out.stored = true;
  if (out.record.format_version != kCheckpointFormatVersion)
    out.why = fmt::format("stale: checkpoint format {}, this build writes {}", out.record.format_version,
                          kCheckpointFormatVersion);
  else if (out.record.recipe_hash != hardStateRecipeHash(s, steps < 0 ? s.steps : steps))
    out.why = "stale: made by another recipe (the scene, start or steps changed since)";
  out.current = out.why.empty();
  return out;
}

MadeHardState makeHardState(const HardState &s, const HardStateOptions &o) {
  const std::filesystem::path dir = o.dir.empty() ? hardStatesDir() : o.dir;
  const int64_t steps = o.steps < 0 ? s.steps : o.steps;
  MadeHardState out;
  out.file = hardStateFile(dir, s.name);
  if (!o.force) {
    StoredHardState st = storedHardState(s, dir, steps);
    if (st.current) {
      out.record = std::move(st.record);
      out.kept = true;
      return out;
    }
  }
  const Scene scene = hardStateScene(s);
  const auto t0 = std::chrono::steady_clock::now();
  World w = makeWorld(scene, hardStateGrains(s, scene, o.log));
  if (o.log)
    *o.log << fmt::format("gasgrain state: {}: {} grains in {} mm x {} mm, gas {}; {} steps of {} s\n", s.name,
                          w.grains.size(), 1e3 * scene.cell.width, 1e3 * scene.cell.height,
                          scene.gas.enabled ? "on" : "off", steps, scene.time.h)
           << std::flush;
  const auto s0 = std::chrono::steady_clock::now();
  auto last = s0;
  for (int64_t k = 0; k < steps; ++k) {
    step(w);
    if (w.profile.first_non_finite >= 0)
      throw std::runtime_error(fmt::format("state {}: {}", s.name, nonFiniteReport(w)));
    const auto now = std::chrono::steady_clock::now();
    if (o.log && std::chrono::duration<double>(now - last).count() >= o.progress_interval) {
      last = now;
      const double el = std::chrono::duration<double>(now - s0).count();
      const double rate = static_cast<double>(k + 1) / el;
      *o.log << fmt::format("gasgrain state: {}: t = {:.5f} s, step {}/{}, {:.1f} steps/s, {} sweeps, ETA {:.0f} s\n",
                            s.name, w.t, k + 1, steps, rate, w.profile.sweeps,
                            static_cast<double>(steps - k - 1) / rate)
             << std::flush;
    }
  }
  const std::string bytes = encodeCheckpoint(w, DriverState{}, 0);
  HardStateRecord &r = out.record;
  r.name = s.name;
  r.scene = s.scene;
  r.overrides = s.overrides;
  r.t = w.t;
  r.step = w.step;
  r.grains = w.grains.size();
  r.rows = w.contacts.rows.size();
  r.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.state_hash = stateHash(w);
  r.format_version = kCheckpointFormatVersion;
  r.recipe_hash = hardStateRecipeHash(s, steps);
  std::filesystem::create_directories(dir);
  std::filesystem::remove(hardStateSidecar(dir, s.name));
  writeTextAtomically(out.file, bytes);
  writeTextAtomically(hardStateSidecar(dir, s.name), hardStateJson(r));
  return out;
}

}  // namespace gg
