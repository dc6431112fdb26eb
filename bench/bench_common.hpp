#pragma once
// Helpers shared by bench_contacts.cpp, bench_step.cpp and bench_states.cpp: the stored packings
// (read from the packing cache, never made here), the built-in scene each one feeds, the TBB worker
// cap and a stopwatch.
//
// The benchmarks never generate a packing: making pack-paper takes ~25 min on 2 cores, a side effect a
// benchmark must not have. A missing packing is an error that names the command that makes it.
#include <benchmark/benchmark.h>
#include <fmt/format.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/hash.hpp"
#include "io/atomic_file.hpp"
#include "io/checkpoint.hpp"
#include "io/packing_file.hpp"
#include "tools/driver/initial_grains.hpp"
#include "tools/driver/tile_packing.hpp"
#include "io/scene_file.hpp"
#include "engine/world.hpp"

namespace gg::bench {

// The median of v (0 when empty): the middle value, or the mean of the two middle ones.
inline double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : (v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]));
}

// Environment variable as a string, `fallback` when unset or empty.
inline std::string envOr(const char *name, const std::string &fallback) {
  const char *v = std::getenv(name);
  return v && *v ? std::string(v) : fallback;
}

// Scene overrides for every benchmark scene, from GASGRAIN_BENCH_SET: "k=v" items (the CLI's --set)
// separated by ';' or spaces, e.g. GASGRAIN_BENCH_SET="contacts.solver=sequential" times a
// deliberately different configuration with the same build (tools/bench-compare's self-test).
inline std::vector<std::string> benchOverrides() {
  std::vector<std::string> out;
  std::string item;
  for (char c : envOr("GASGRAIN_BENCH_SET", "") + ";") {
    if (c == ';' || c == ' ') {
      if (!item.empty()) out.push_back(item);
      item.clear();
    } else {
      item += c;
    }
  }
  return out;
}

// The packing `name` ("pack-paper", "pack-small") as stored in the cache. Loaded once per process.
// Throws std::runtime_error when the file is missing; warns on stderr when it is stale (made by an
// older version of the scene text) but uses it: timings do not depend on the last digits of a packing.
inline const Packing &storedPacking(const std::string &name) {
  static std::map<std::string, Packing> cache;
  static std::mutex m;
  std::lock_guard lock(m);
  if (auto it = cache.find(name); it != cache.end()) return it->second;
  const std::filesystem::path file = packingCacheDir() / (name + ".h5");
  if (!std::filesystem::exists(file))
    throw std::runtime_error(fmt::format("packing {} is missing: make it once with `gasgrain pack {}` "
                                         "(pack-paper: ~25 min on 2 cores)",
                                         file.string(), name));
  Packing p = loadPacking(file);
  const std::string_view text = builtinSceneText(name);
  if (!text.empty() && p.meta.scene_text_hash != fnv1a(text))
    std::cerr << fmt::format("gasgrain_bench: note: {} was made from an older text of scene '{}'; using it\n",
                             file.string(), name);
  std::cerr << fmt::format("gasgrain_bench: loaded {} ({} grains, {} contacts)\n", file.string(), p.grains.size(),
                           p.contacts.p.size());
  return cache.emplace(name, std::move(p)).first->second;
}

// tilePacking lives with the run driver, which makes the stored hard states from tilings too.
using gg::tilePacking;

// A packing named as GASGRAIN_BENCH_PACKING names it: "pack-paper", "pack-small", or a tiling
// "pack-small-4x4" (n x n copies of a stored packing, tilePacking; 4x4 of pack-small is 156 800 grains
// in the paper's 56 mm x 68 mm cell, a stand-in for pack-paper while that is not made).
struct PackingName {
  std::string base;  // the stored packing
  int tiles = 1;
};
inline PackingName parsePackingName(const std::string &name) {
  PackingName p{name, 1};
  const auto dash = name.rfind('-');
  const auto x = name.rfind('x');
  if (dash != std::string::npos && x != std::string::npos && x > dash + 1) {
    const std::string a = name.substr(dash + 1, x - dash - 1), b = name.substr(x + 1);
    if (!a.empty() && a == b && a.find_first_not_of("0123456789") == std::string::npos) {
      p.base = name.substr(0, dash);
      p.tiles = std::stoi(a);
    }
  }
  return p;
}

// The flip scene that loads a packing: pack-paper -> flip, pack-small -> flip-small.
inline std::string flipSceneOf(const std::string &packing) {
  if (packing == "pack-paper") return "flip";
  if (packing == "pack-small") return "flip-small";
  throw std::runtime_error("GASGRAIN_BENCH_PACKING must be pack-paper or pack-small, not '" + packing + "'");
}

// A state timed with another pressure solver than the one that made it: that solver starts afresh
// from the state's pressure, since the restart fields (cg-lagged's cadence and preconditioner
// values) are the other solver's.
inline void restartPressureSolverIfChanged(Checkpoint &c, PressureSolverKind timed, PressureSolverKind stored) {
  if (timed == stored) return;
  c.gas.solver_solves = 0;
  c.gas.factor_values.clear();
}

// Caps the TBB workers for the lifetime of the object (the benchmark body): 1 = the calling thread only.
struct Workers {
  explicit Workers(int n) : gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(n)) {}
  tbb::global_control gc;
};

// Sums the wall time of timed regions; each region is also reported to the benchmark as the
// iteration's manual time (benchmarks here use UseManualTime, so only these regions count).
// `cpu` sums the process CPU time (all threads) of the same regions: on a shared, loaded machine the
// wall time includes waiting for a core, the CPU time is the work (plus TBB's spinning at barriers).
struct Stopwatch {
  double total = 0;  // wall (s)
  double cpu = 0;    // process CPU (s)
  static double processCpu() {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
  }
  template <class F> double time(benchmark::State &state, F &&f) {
    const double c0 = processCpu();
    const auto t0 = std::chrono::steady_clock::now();
    f();
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    cpu += processCpu() - c0;
    state.SetIterationTime(dt);
    total += dt;
    return dt;
  }
};

}  // namespace gg::bench
