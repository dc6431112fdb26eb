// The TBB worker count of a run, command or study member.
#pragma once

#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/task_arena.h>

#include <optional>
#include <utility>

namespace gg {

// Runs f() on `workers` TBB threads (<= 0: all cores) inside its own task_arena. Not with a
// tbb::global_control alone: lowering max_allowed_parallelism below the core count makes every
// parallel_for with a static_partitioner leak its unexecuted proxy tasks (oneTBB issue #1403, in
// Debian 12's oneTBB: ~90 KB per step at --threads 1, 4.9 GB after 20 000 steps of flip-small-long).
// A global_control is kept only to allow more workers than cores.
template <class F>
decltype(auto) withWorkers(int workers, F &&f) {
  if (workers <= 0) return std::forward<F>(f)();
  std::optional<tbb::global_control> allow;
  if (workers > tbb::info::default_concurrency())
    allow.emplace(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(workers));
  tbb::task_arena arena(workers);
  return arena.execute(std::forward<F>(f));
}

}  // namespace gg
