// Checks the ThreadSanitizer build's view of TBB (cmake/TsanTbb.cmake), with the same parallel_for,
// parallel_reduce and parallel_invoke patterns the engine uses:
//   tsan_canary clean  data written by the main thread before each loop, read and written by the
//                      tasks (disjoint elements), read again by the main thread after the loop, many
//                      times over: must give no report (TBB's synchronisation is visible to TSan)
//   tsan_canary race   the same plus one unsynchronised counter bumped by every task: must be reported
//                      (the annotations hide nothing inside a task)
//   tsan_canary race-invoke  the counter bumped only by the two functions of a parallel_invoke
// Run with 2 or more TBB workers (the argument after the mode; default 2).
#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/parallel_reduce.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

int main(int argc, char **argv) {
  const std::string mode = argc > 1 ? argv[1] : "";
  if (mode != "clean" && mode != "race" && mode != "race-invoke") {
    std::fprintf(stderr, "usage: tsan_canary clean|race|race-invoke [workers]\n");
    return 2;
  }
  const int workers = argc > 2 ? std::atoi(argv[2]) : 2;
  tbb::global_control allow(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(workers));
  const std::size_t n = 20000;
  std::vector<double> a(n), b(n);
  long unsynchronised = 0;
  double total = 0;
  for (int round = 0; round < 50; ++round) {
    for (std::size_t i = 0; i < n; ++i) a[i] = static_cast<double>(i + round);  // main thread, before
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 64), [&](const tbb::blocked_range<std::size_t> &r) {
      for (std::size_t i = r.begin(); i != r.end(); ++i) b[i] = 2 * a[i];
      if (mode == "race") ++unsynchronised;  // the deliberate race
    });
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n), [&](const tbb::blocked_range<std::size_t> &r) {
      for (std::size_t i = r.begin(); i != r.end(); ++i) a[i] += b[i];
    }, tbb::static_partitioner());
    total += tbb::parallel_reduce(tbb::blocked_range<std::size_t>(0, n, 64), 0.0,
                                  [&](const tbb::blocked_range<std::size_t> &r, double s) {
                                    for (std::size_t i = r.begin(); i != r.end(); ++i) s += a[i];
                                    return s;
                                  }, [](double x, double y) { return x + y; });
    // Two halves at once (the pressure factor's subtree solves), then the main thread reads both.
    // TSan reports a race only between two threads: on a loaded machine the main thread may run both
    // halves before the worker wakes, so each half waits (at most 0.2 s) for the other to start.
    // The wait orders neither increment before the other: the race stays.
    std::atomic<int> started{0};
    auto half = [&](std::size_t lo, std::size_t hi) {
      for (std::size_t i = lo; i < hi; ++i) b[i] = a[i] - b[i];
      if (mode != "race-invoke") return;
      started.fetch_add(1);
      const auto t0 = std::chrono::steady_clock::now();
      while (started.load() < 2 && std::chrono::steady_clock::now() - t0 < std::chrono::milliseconds(200))
        std::this_thread::yield();
      ++unsynchronised;
    };
    tbb::parallel_invoke([&] { half(0, n / 2); }, [&] { half(n / 2, n); });
    for (std::size_t i = 0; i < n; i += 997) total += a[i] + b[i];  // main thread, after
  }
  std::printf("tsan_canary %s: %d workers, total %.17g, counter %ld\n", mode.c_str(), workers, total, unsynchronised);
  return 0;
}
