#pragma once
// What a run records about itself beyond the World: how it ended, its incidents, its summed stage
// times and the counters of the outputs written so far. A checkpoint stores it (io/checkpoint.hpp),
// so that a resumed run continues its outputs and totals; the run driver (tools/driver) fills it.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "engine/world.hpp"
#include "io/snapshot.hpp"

namespace gg {

enum class RunEnd {
  Completed,                 // reached the end time
  StoppedOnCap,              // a contact solve hit the sweep cap and contacts.stop_on_cap is set
  StoppedOnPressureFailure,  // a pressure solve failed and gas.stop_on_failure is set
  StopRequested,             // requestStop() or RunOptions::stop_signal (SIGINT/SIGTERM in the CLI)
  StoppedOnNonFinite,        // a grain's position became NaN or infinite: the state diverged
};
const char *runEndName(RunEnd e);

// Steps where a solver did not meet its goal (sweep cap reached, pressure solve failed).
struct Incidents {
  int64_t count = 0;
  int64_t first_step = -1, last_step = -1;
  double first_t = 0, last_t = 0;  // (s)
};

struct RunSummary {
  RunEnd end = RunEnd::Completed;
  int64_t steps = 0;              // steps taken by this run, resumed segments included (-)
  int64_t final_step = 0;
  double final_t = 0;             // (s)
  double wall_seconds = 0;        // from start() to finish(), resumed segments included (s)
  std::array<double, static_cast<int>(Stage::Count)> stage_seconds{};  // summed StepProfile (s)
  Incidents sweep_cap, pressure_failure;
  std::size_t series_rows = 0, snapshots = 0, frames = 0;
  std::string stop_reason;        // when end != Completed
  // Set by finish(), not stored in checkpoints:
  uint64_t state_hash = 0;        // stateHash() of the final state
  int64_t checkpoint_step = -1;   // step of the last checkpoint written (-1: none)
};

// The driver's state beyond the World: with the World, what a checkpoint stores so that --resume
// continues bit-identically, appends to the same outputs and never rewrites one already written.
struct DriverState {
  std::vector<SnapshotRecord> snapshots;  // written so far (series.xmf lists them)
  int frames = 0;                         // frames written so far (next index)
  int64_t series_step = -1, snapshot_step = -1, frame_step = -1;  // last step written (-1 none)
  std::size_t series_rows = 0;
  double gas_mass0 = 0;                   // gas mass at t = 0 (Pa m^2): gas_mass_drift's reference
  RunSummary totals;                      // steps, stage times and incidents so far
};

}  // namespace gg
