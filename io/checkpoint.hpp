#pragma once
// Checkpoints: everything a run needs to continue bit-identically, in one binary file.
//
// A checkpoint holds the scene text, t, step, rained, the diameters the cell list uses, every grain
// array in the current (spatially reordered) order, the contact warm start, the gas pressure with the
// rest of the gas phase's state that carries across steps (GasRestartState: the diameter in kappa,
// the matrix values of the symbolic analysis, cg-lagged's counter and preconditioner values, the
// previous pressures p^(n-1), p^(n-2) of the extrapolated guess, from version 5 the capacity
// phi^(n-1) of the conservative gas form), the adaptive relaxation
// controller's state (from format version 3; a version-2 file reads as its initial state), the
// run's DriverState (io/run_record.hpp) (output counters, last output steps, snapshot records, summed stage
// times and incidents), the byte length of series.csv when it was written and the state hash.
//
// File layout (docs/OUTPUTS.md lists the run directory; all numbers little-endian as written by
// this machine, the endian tag says so):
//   bytes 0-7    magic "GGCKPT\r\n"
//   bytes 8-11   format version (uint32, kCheckpointFormatVersion)
//   bytes 12-15  endian tag 0x01020304 (uint32)
//   bytes 16-23  payload length P (uint64)
//   bytes 24..   payload: the fields above in a fixed order, arrays as (uint64 count, raw values)
//   last 8       FNV-1a 64 of everything before it
// readCheckpoint() checks all of it before it returns anything: a truncated, corrupted or foreign
// file is refused with a CheckpointError that says which check failed; nothing is half-loaded.
//
// Files: DIR/checkpoints/checkpoint.bin, the previous one kept as DIR/checkpoints/checkpoint.prev
// (a hard link to the old file, made before the new one replaces it atomically), so a crash at any
// point leaves at least one complete checkpoint. The checkpoints/ folder is one of the outputs that
// `gasgrain run --force` removes (io/run_dir.hpp).
#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "engine/world.hpp"
#include "io/run_record.hpp"

namespace gg {

inline constexpr uint32_t kCheckpointFormatVersion = 5;  // 2: the previous pressures of the guess; 3: the relaxation controller; 4: its count of capped solves; 5: phi^(n-1) of the conservative gas form
inline constexpr uint32_t kOldestCheckpointFormatVersion = 2;  // read too: its controller state is the initial one

// A checkpoint that cannot be used: unreadable, truncated, corrupt, of another format version, of
// another scene, or one the run directory's outputs no longer match. what() names the file.
struct CheckpointError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

std::filesystem::path checkpointFile(const std::filesystem::path &run_dir);      // checkpoints/checkpoint.bin
std::filesystem::path checkpointPrevFile(const std::filesystem::path &run_dir);  // checkpoints/checkpoint.prev

// A checkpoint read back.
struct Checkpoint {
  std::string scene_toml;         // sceneToToml of the scene that ran
  double t = 0;                   // (s)
  int64_t step = 0;
  uint64_t rained = 0;
  double d_max = 0, d_mean = 0;   // World::d_max, d_mean (m)
  Grains grains;                  // in the stored (reordered) order
  WarmStart warm;
  RelaxationControl relax;        // adaptive w's state (the initial state in a version-2 file)
  bool has_gas = false;
  int gas_nx = 0, gas_ny = 0;     // grid of the pressure field
  std::vector<double> pressure;   // p (Pa), row-major
  GasRestartState gas;
  DriverState driver;
  uint64_t series_bytes = 0;      // length of series.csv when the checkpoint was written (bytes)
  uint64_t state_hash = 0;        // stateHash() of the World at the checkpoint
};

// The checkpoint of `w` and `driver` as bytes; `series_bytes` is series.csv's current length.
std::string encodeCheckpoint(const World &w, const DriverState &driver, uint64_t series_bytes);
// Throws CheckpointError (prefixed with `origin`) unless `bytes` is a complete, intact checkpoint.
Checkpoint decodeCheckpoint(std::string_view bytes, const std::string &origin);

// Writes the checkpoint atomically to `file` (temp file, fsync, rename), first keeping the one
// there as `prev` (hard link, or a copy where links are not supported). Creates the folder.
void writeCheckpoint(const std::filesystem::path &file, const std::filesystem::path &prev, const World &w,
                     const DriverState &driver, uint64_t series_bytes);
Checkpoint readCheckpoint(const std::filesystem::path &file);

// Throws CheckpointError naming the first field where `scene` differs from the checkpoint's scene.
// time.end, output.checkpoint_interval and output.progress_interval may differ (a resume may run
// further; the wall-clock settings change nothing in the state), and so may the solver knobs that
// change the path to a solution but not the solution: gas.lag and gas.refresh_iterations (when
// cg-lagged refreshes its preconditioner), gas.parallel_solve (the order of the triangular solves'
// sums), contacts.relaxation and contacts.adaptive_relaxation (the
// frictionless step's velocities are unique, any factor in (0, 2) converges to them). A long run whose solve slowed
// down can continue with other settings; its state then differs from the uninterrupted run's within
// the solvers' tolerances, so the trajectory is no longer bit-identical.
void checkSceneMatches(const Scene &scene, const Checkpoint &c);
// The tolerated changes that do alter the trajectory, e.g. "gas.lag 50 -> 20"; empty when none.
std::string resumeChanges(const Scene &scene, const Checkpoint &c);
// The sentence a resume prints about them ("resuming with ...: the state differs ..."); empty when none.
std::string resumeNote(const Scene &scene, const Checkpoint &c);
// The World of the checkpoint under `scene` (checked with checkSceneMatches): grains, warm start,
// gas state and counters restored, then the state hash checked against the stored one. The grains
// are taken as stored, without the input checks of fresh grains (a mid-run state may overlap).
World restoreWorld(const Scene &scene, const Checkpoint &c);
// The state of `c` into `w`, a World already made (restoreWorld's second half, without the scene
// check, so that benchmarks can time one stored state under other solver settings): grains, t, step,
// counters, warm start, relaxation controller, pressure and gas restart state; then the state hash
// checked. Throws CheckpointError when the gas grid or gas on/off differ, or the hash does not match.
void restoreState(World &w, const Checkpoint &c);
// Why the state of `c` does not fit `w` (gas on in one and off in the other, another pressure
// grid), as restoreState would say it; empty when it fits.
std::string stateMismatch(const World &w, const Checkpoint &c);
// Throws CheckpointError unless the run directory's series.csv still holds the checkpoint's rows:
// at least series_bytes long, with a complete row ending at series_bytes.
void checkRunOutputs(const std::filesystem::path &run_dir, const Checkpoint &c);

}  // namespace gg
