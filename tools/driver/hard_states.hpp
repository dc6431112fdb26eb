#pragma once
// Stored hard states: mid-run states of built-in scenes on which the contact solvers are compared
// (bench/bench_states.cpp, studies). Each is remade by one command, `gasgrain state make NAME`,
// from a built-in scene: its initial grains, then a fixed number of steps from t = 0. States are
// too large for git; they live in the cache, $GASGRAIN_CACHE/states (default
// ~/.cache/gasgrain/states), as NAME.ckpt (a checkpoint, io/checkpoint.hpp, with an empty
// DriverState) and NAME.json, a small sidecar that says what the state is and how it was made.
//
// A stored state is current when its sidecar's recipe hash (the resolved scene, the start, the
// steps and the checkpoint format) is the table's: a changed table or scene makes it stale. The
// packings the recipe reads are not in the hash, so that looking a state up never loads one.
#include <cstdint>
#include <filesystem>
#include <iosfwd>
#include <string>
#include <string_view>
#include <vector>

#include "core/grains.hpp"
#include "core/scene.hpp"

namespace gg {

// Where a state's initial grains come from.
enum class HardStart {
  Scene,  // the scene's own (initialGrains: its stored packing, made on first use, or generator)
  Tiled,  // `packing` tiled tiles x tiles (tilePacking), placed as the scene places a packing
  Pile,   // `layers` rows of equal discs, across the cell and across - 1 alternating, built here
};

struct HardState {
  std::string name;
  std::string description;             // one line, with units
  std::string scene;                   // built-in scene
  std::vector<std::string> overrides;  // --set items on that scene
  HardStart start = HardStart::Scene;
  std::string packing;                 // Tiled: the built-in packing scene whose packing is tiled
  int tiles = 1;                       // Tiled: copies along each side (-)
  int layers = 0;                      // Pile: rows (-)
  int64_t steps = 0;                   // steps from t = 0 at the scene's time.h (-)
  std::string cost;                    // what making it takes (wall time on 2 cores, packings it needs)
};

// The table, in the order `gasgrain state list` shows it; names are unique.
const std::vector<HardState> &hardStates();
// The state of that name; null when there is none.
const HardState *findHardState(std::string_view name);
// "flow-160k, flow-156k, ...": for error messages.
std::string hardStateNames();
// How the state is made, in one line: the scene with its overrides, the start, the steps.
std::string hardStateRecipe(const HardState &s);

// Pile: equal discs of diameter d (m) in rows across a cell of width `width` (m), width / d discs
// in even rows (wall to wall), one fewer in odd rows (in the grooves); row r at height
// y = d/2 + gap + r (sqrt(3)/2 d + gap) (m), so that every row rests `gap` (m) above the one below.
Grains pileGrains(int layers, double width, double d, double gap);
inline constexpr double kPileDiameter = 140e-6;  // (m), hard-tall-pile's discs
inline constexpr double kPileGap = 1e-9;         // (m) between rows: no overlap, closed in the first step
inline constexpr int kPileAcross = 5;            // discs in an even row of the 0.7 mm cell (-)
// Grains of pileGrains: ceil(layers / 2) rows of `across`, floor(layers / 2) of across - 1 (-).
int64_t pileGrainCount(int layers, int across = kPileAcross);

// The state's scene: the built-in scene with the state's overrides, then `extra` ones.
Scene hardStateScene(const HardState &s, const std::vector<std::string> &extra = {});

// The settings the stored flip states and BM_Step's states are made with, whatever the scenes'
// defaults: steps of 1e-5 s from the packing as stored (its settling overlaps kept), so that a state
// and the measurements made on it stay what they were; `extra` follows them.
std::vector<std::string> pinnedFlipSettings(std::vector<std::string> extra = {});
// The 156k cell: the paper's 56 mm x 68 mm with its 160-node grid (spacing 0.35 mm = 2.5 d).
std::vector<std::string> cell156kSettings();
// The state's initial grains under its scene; packings made on first use say so on `log` (may be null).
Grains hardStateGrains(const HardState &s, const Scene &scene, std::ostream *log);

// $GASGRAIN_CACHE/states: the folder beside the packing cache.
std::filesystem::path hardStatesDir();
std::filesystem::path hardStateFile(const std::filesystem::path &dir, std::string_view name);     // NAME.ckpt
std::filesystem::path hardStateSidecar(const std::filesystem::path &dir, std::string_view name);  // NAME.json

// The sidecar NAME.json.
struct HardStateRecord {
  std::string name, scene;
  std::vector<std::string> overrides;
  double t = 0;                // simulated time of the state (s)
  int64_t step = 0;            // steps done (-)
  uint64_t grains = 0;         // (-)
  uint64_t rows = 0;           // contact rows of the last step (-)
  double wall_seconds = 0;     // wall time to make it, packings included (s)
  uint64_t state_hash = 0;     // stateHash() of the stored World
  uint32_t format_version = 0; // checkpoint format (kCheckpointFormatVersion when made)
  uint64_t recipe_hash = 0;    // hardStateRecipeHash when made
};
std::string hardStateJson(const HardStateRecord &r);
// Throws std::runtime_error ("ORIGIN: ...") for text that is not such a sidecar.
HardStateRecord parseHardStateJson(std::string_view text, const std::string &origin);
// FNV-1a of what the state depends on: the resolved scene, the start, `steps` and the checkpoint format.
uint64_t hardStateRecipeHash(const HardState &s, int64_t steps);

// What the cache holds of a state.
struct StoredHardState {
  std::filesystem::path file;     // NAME.ckpt
  bool stored = false;            // NAME.ckpt and a readable NAME.json exist
  bool current = false;           // stored, and made by this recipe and checkpoint format
  std::string why;                // why not current ("not made", "stale: ..."); empty when current
  HardStateRecord record;         // the sidecar, when stored
};
// `steps` < 0: the table's steps.
StoredHardState storedHardState(const HardState &s, const std::filesystem::path &dir, int64_t steps = -1);

struct HardStateOptions {
  std::filesystem::path dir;      // empty: hardStatesDir()
  int64_t steps = -1;             // < 0: the table's (tests make short states)
  bool force = false;             // make it even when a current one is stored
  std::ostream *log = nullptr;    // progress lines and packing messages; null: none
  double progress_interval = 15;  // between progress lines (s, wall)
};
struct MadeHardState {
  std::filesystem::path file;
  HardStateRecord record;
  bool kept = false;  // a current state was stored and kept (no force)
};
// Makes the state (unless a current one is stored and !force): its scene from its initial grains
// for `steps` steps, on the calling thread's TBB arena; writes NAME.ckpt and then NAME.json, each
// atomically, the old sidecar removed first so that a half-made state never reads as current.
// Throws SceneError for a bad scene or packing, std::runtime_error when the state goes non-finite.
MadeHardState makeHardState(const HardState &s, const HardStateOptions &o = {});

}  // namespace gg
