#pragma once
// `mpirun -np N gasgrain run SCENE --out DIR` (N > 1): the run loop of a distributed run. Every rank
// steps its share (parallel/distributed_world.hpp); rank 0 writes the same outputs as a one-process
// run (scene.toml, series.csv, snapshots with all grains in id order, frames) and the progress and
// summary lines. No checkpoints yet: a distributed run cannot be resumed.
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

// Runs to scene.time.end; `dir` prepared by rank 0. Returns the exit code of `gasgrain run` (0 done,
// 4 non-finite state), the same on every rank.
int runDistributed(const Scene &scene, Grains initial, const std::filesystem::path &dir, const RankComm &comm,
                   const DistributedRunOptions &opts);

}  // namespace gg
