#pragma once
// Helpers shared by bench_contacts.cpp and bench_step.cpp: the stored packings (read from the packing
// cache, never made here), the built-in scene each one feeds, the TBB worker cap and a stopwatch.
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
#include "io/packing_file.hpp"
#include "tools/driver/initial_grains.hpp"
#include "io/scene_file.hpp"
#include "engine/world.hpp"

namespace gg::bench {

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

// n x n copies of a packing made in a cell of width W (meta.cell_width): copy (a, b) is shifted by
// (a W, b top), top = the highest grain top of the packing. Copies side by side meet where the
// packing met its side walls, and each row of copies rests on the free surface of the one below: no
// overlaps by construction (gaps where the free surface is rough). Contacts are copied with the
// grains (for warm starts; a copy's wall contacts that are no longer at a wall find no row).
inline Packing tilePacking(const Packing &pk, int n) {
  const Grains &g = pk.grains;
  double top = 0;
  for (std::size_t i = 0; i < g.size(); ++i) top = std::max(top, g.x[i].y + g.radius[i]);
  Packing out;
  out.meta = pk.meta;
  out.meta.cell_width = n * pk.meta.cell_width;
  out.meta.cell_height = n * pk.meta.cell_height;
  out.grains.density = g.density;
  const auto count = static_cast<int32_t>(g.size());
  for (int b = 0; b < n; ++b)
    for (int a = 0; a < n; ++a) {
      const int32_t offset = (b * n + a) * count;
      for (std::size_t i = 0; i < g.size(); ++i)
        out.grains.add({g.x[i].x + a * pk.meta.cell_width, g.x[i].y + b * top}, g.radius[i]);
      for (std::size_t k = 0; k < pk.contacts.p.size(); ++k) {
        out.contacts.i.push_back(pk.contacts.i[k] + offset);
        out.contacts.j.push_back(pk.contacts.j[k] >= 0 ? pk.contacts.j[k] + offset : pk.contacts.j[k]);
        out.contacts.p.push_back(pk.contacts.p[k]);
      }
    }
  out.meta.count = out.grains.size();
  return out;
}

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
