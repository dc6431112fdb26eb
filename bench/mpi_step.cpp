// gasgrain_mpi_bench CHECKPOINT [--steps N] [--threads W] [--gas-solver NAME]: the distributed step
// on a stored state (with another pressure solver where asked, started afresh from its p), under
// `mpirun -np R` (or alone: one rank). From the same state each time it times N steps of
//   - the one-process engine step with the scene's own contact solver (alone only: the baseline), and
//   - the distributed step (parallel/distributed_world.hpp) on the R ranks,
// each step between two barriers, and prints the median wall time per step (ms), sweeps per step,
// the median time in the contact solve's exchanges and the bytes sent per sweep by each rank.
// The state: BM_Step's (gasgrain_bench stores it in the packing cache as bench-state-SIZE-*.ckpt).
// Not a Google Benchmark: all ranks must run the same number of steps.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fmt/format.h>
#include <iostream>
#include <string>
#include <vector>

#include "bench/bench_common.hpp"
#include "core/workers.hpp"
#include "io/checkpoint.hpp"
#include "io/scene_file.hpp"
#include "parallel/distributed_world.hpp"

namespace {

// Peak resident memory of this process (MB), from /proc/self/status.
double peakRssMb() {
  std::FILE *f = std::fopen("/proc/self/status", "r");
  if (!f) return -1;
  char line[256];
  double kb = -1;
  while (std::fgets(line, sizeof line, f))
    if (std::sscanf(line, "VmHWM: %lf kB", &kb) == 1) break;
  std::fclose(f);
  return kb / 1024.0;
}

}  // namespace

int main(int argc, char **argv) {
  using namespace gg;
  using Clock = std::chrono::steady_clock;
  MpiSession session;
  const RankComm comm;
  const char *usage =
      "usage: [mpirun -np R] gasgrain_mpi_bench CHECKPOINT [--steps N] [--threads W] [--gas-solver NAME]\n"
      "  CHECKPOINT        a stored state: BM_Step's (gasgrain_bench stores it as\n"
      "                    ~/.cache/gasgrain/packings/bench-state-SIZE-*.ckpt) or a run's checkpoint.bin\n"
      "  --steps N         steps timed from the same state per configuration [10]\n"
      "  --threads W       TBB workers per rank [1]\n"
      "  --gas-solver NAME another pressure solver (gas.solver), started afresh from the state's p\n"
      "Prints the median wall time per step (ms), sweeps per step, the exchanges' time and bytes per\n"
      "sweep per rank, peak memory per rank (MB); alone (one rank) also the one-process step.\n";
  auto refuse = [&](const std::string &why) {
    if (comm.rank() == 0) std::cerr << "gasgrain_mpi_bench: error: " << why << "\n" << usage;
    return 2;
  };
  if (argc >= 2 && (std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h")) {
    if (comm.rank() == 0) std::cout << usage;
    return 0;
  }
  if (argc < 2) return refuse("no CHECKPOINT given");
  int steps = 10, threads = 1;
  std::string gas_solver;
  for (int k = 2; k < argc; k += 2) {
    const std::string a = argv[k];
    if (k + 1 >= argc) return refuse(a + " needs a value");
    const std::string v = argv[k + 1];
    try {
      if (a == "--steps") steps = std::stoi(v);
      else if (a == "--threads") threads = std::stoi(v);
      else if (a == "--gas-solver") gas_solver = v;
      else return refuse("unknown option " + a);
    } catch (const std::exception &) {
      return refuse(a + " " + v + ": not an integer");
    }
    if ((a == "--steps" || a == "--threads") && (steps < 1 || threads < 1)) return refuse(a + " " + v + ": must be >= 1");
  }
  Checkpoint c;
  try {
    c = readCheckpoint(argv[1]);
  } catch (const std::exception &e) {
    return refuse(e.what());
  }
  const Scene stored = parseScene(c.scene_toml, argv[1]);
  const Scene scene = gas_solver.empty() ? stored : parseScene(c.scene_toml, argv[1], {"gas.solver=" + gas_solver});
  bench::restartPressureSolverIfChanged(c, scene.gas.solver, stored.gas.solver);
  // The stored state under the timed scene (restoreState: no scene check, the hash is).
  auto restored = [&] {
    World w = makeWorld(scene, Grains{});
    restoreState(w, c);
    return w;
  };
  return withWorkers(threads, [&] {
    const bool root = comm.rank() == 0;
    if (root)
      std::cout << fmt::format("state {}: t = {:.3f} ms, {} ranks of {} workers, {} steps each, gas.solver = {}\n", argv[1],
                               1e3 * c.t, comm.size(), threads, steps, pressureSolverName(scene.gas.solver));
    if (comm.size() == 1) {
      World w = restored();
      std::vector<double> ms;
      int sweeps = 0;
      for (int s = 0; s < steps; ++s) {
        const auto t0 = Clock::now();
        step(w);
        ms.push_back(1e3 * std::chrono::duration<double>(Clock::now() - t0).count());
        sweeps += w.profile.sweeps;
      }
      std::cout << fmt::format("one process, {} solver: median {:.2f} ms per step, {:.1f} sweeps per step\n",
                               contactSolverInfo(scene.contacts.solver).name, gg::bench::median(ms), double(sweeps) / steps);
    }
    DistributedWorld dw = distributeWorld(restored(), comm);
    std::vector<double> ms, wait;
    std::vector<std::vector<double>> stage_ms(static_cast<int>(Stage::Count));
    int sweeps = 0;
    const uint64_t bytes0 = dw.comm.bytesSent(), msgs0 = dw.comm.messagesSent();
    for (int s = 0; s < steps; ++s) {
      comm.barrier();
      const auto t0 = Clock::now();
      stepDistributed(dw);
      comm.barrier();
      ms.push_back(1e3 * std::chrono::duration<double>(Clock::now() - t0).count());
      wait.push_back(1e3 * dw.stats.exchange_seconds);
      for (int k = 0; k < static_cast<int>(Stage::Count); ++k) stage_ms[k].push_back(1e3 * dw.w.profile.seconds[k]);
      sweeps += dw.w.profile.sweeps;
    }
    struct Line {
      double owned, ghosts, border, interior, wait_ms, bytes_per_sweep, msgs_per_step, rss_mb;
    };
    const Line mine{double(dw.n_owned), double(dw.stats.ghosts), double(dw.stats.border_rows), double(dw.stats.interior_rows),
                    gg::bench::median(wait), double(dw.comm.bytesSent() - bytes0) / std::max(1, sweeps),
                    double(dw.comm.messagesSent() - msgs0) / steps, peakRssMb()};
    const auto lines = comm.gather<Line>(std::span<const Line>(&mine, 1));
    if (root) {
      std::cout << fmt::format("distributed, {} ranks: median {:.2f} ms per step, {:.1f} sweeps per step\n", comm.size(),
                               gg::bench::median(ms), double(sweeps) / steps);
      std::string stages;
      for (int k = 0; k < static_cast<int>(Stage::Count); ++k)
        if (const double m = gg::bench::median(stage_ms[k]); m > 0)
          stages += fmt::format(" {} {:.2f}", stageName(static_cast<Stage>(k)), m);
      std::cout << "  rank 0's stages (median ms):" << stages << "\n";
      for (std::size_t r = 0; r < lines.size(); ++r)
        std::cout << fmt::format("  rank {}: {:.0f} grains, {:.0f} ghosts, {:.0f} border + {:.0f} interior rows; median "
                                 "{:.2f} ms per step in exchanges; {:.0f} bytes per sweep, {:.0f} messages per step; peak RSS {:.0f} MB\n",
                                 r, lines[r].owned, lines[r].ghosts, lines[r].border, lines[r].interior, lines[r].wait_ms,
                                 lines[r].bytes_per_sweep, lines[r].msgs_per_step, lines[r].rss_mb);
    }
    return 0;
  });
}
