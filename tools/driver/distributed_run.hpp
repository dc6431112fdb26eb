#pragma once
// `mpirun -np N gasgrain run SCENE --out DIR` (N > 1): the run loop of a distributed run. Every rank
// steps its share (parallel/distributed_world.hpp); rank 0 writes the same outputs as a one-process
// run (scene.toml, series.csv) and the progress and summary lines. No output gathers the grains:
// for a snapshot every rank writes its own grains as a part and rank 0 the file that maps them
// (io/snapshot.hpp); for a frame every rank draws its grains as a layer of the columns they reach
// and rank 0 lays the layers over each other (io/png_frame.hpp).
//
// Checkpoints: every rank writes its own state, DIR/checkpoints/rank-R.bin (the one-process format
// of io/checkpoint.hpp, of the rank's World with its ghosts, the previous one kept as rank-R.prev),
// every output.checkpoint_interval wall seconds and at the end; then rank 0 writes
// DIR/checkpoints/ranks.json (ranks, step, t, the grains each rank owns), which says which step the
// set is of. A resume on the same number of ranks continues bit-identically; on another number the
// ranks' grains and impulses are joined and divided anew, and the state then differs within the
// contact solver's tolerance (the sweep order changes).
#include <cstdint>
#include <filesystem>
#include <iosfwd>

#include "core/grains.hpp"
#include "core/scene.hpp"
#include "parallel/rank_comm.hpp"

namespace gg {

struct DistributedRunOptions {
  std::ostream *log = nullptr;  // rank 0's progress, warnings and summary; null = silent
  bool progress = true;
  bool summary = true;
};

struct DistributedRunResult {
  int exit_code = 0;         // of `gasgrain run`: 0 done, 4 non-finite state; the same on every rank
  uint64_t state_hash = 0;   // stateHash of the final state (rank 0; 0 elsewhere)
  int64_t checkpoint_step = -1;
};

std::filesystem::path rankCheckpointFile(const std::filesystem::path &run_dir, int rank);  // checkpoints/rank-R.bin
std::filesystem::path rankCheckpointIndex(const std::filesystem::path &run_dir);           // checkpoints/ranks.json

// Runs to scene.time.end; `dir` prepared by rank 0.
DistributedRunResult runDistributed(const Scene &scene, Grains initial, const std::filesystem::path &dir,
                                    const RankComm &comm, const DistributedRunOptions &opts);
// Continues the distributed run in `dir` from its checkpoints to scene.time.end (`scene`: the run's
// scene.toml, time.end possibly extended). Throws CheckpointError (every rank) when the checkpoint
// set is missing, incomplete or does not fit, before anything in `dir` is touched.
DistributedRunResult resumeDistributed(const Scene &scene, const std::filesystem::path &dir, const RankComm &comm,
                                       const DistributedRunOptions &opts);

}  // namespace gg
