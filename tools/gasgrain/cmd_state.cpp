// gasgrain state list | make NAME...: the stored hard states (tools/driver/hard_states.hpp) that the
// contact-solver benchmarks (BM_StateSolve) and studies read, each remade by one command.
#include <fmt/format.h>

#include <algorithm>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "core/workers.hpp"
#include "io/scene_file.hpp"
#include "tools/driver/hard_states.hpp"
#include "tools/gasgrain/commands.hpp"

namespace gg::cli {

namespace {

struct StateArgs {
  std::vector<std::string> names;
  int threads = 0;
  bool force = false;
};

int stateList() {
  const std::filesystem::path dir = hardStatesDir();
  std::size_t width = 0;
  for (const HardState &s : hardStates()) width = std::max(width, s.name.size());
  std::cout << fmt::format("{:<{}}  {:<9}  {:>9}  {:>7}  {}\n", "NAME", width, "STORED", "t (s)", "GRAINS", "FILE");
  for (const HardState &s : hardStates()) {
    const StoredHardState st = storedHardState(s, dir);
    const std::string stored = st.current ? "yes" : st.stored ? "stale" : "no";
    const double t = st.stored ? st.record.t : static_cast<double>(s.steps) * hardStateScene(s).time.h;
    const std::string grains = st.stored ? std::to_string(st.record.grains) : "-";
    std::cout << fmt::format("{:<{}}  {:<9}  {:>9.5f}  {:>7}  {}\n", s.name, width, stored, t, grains,
                             st.file.string());
    std::cout << fmt::format("{:<{}}  {}\n", "", width, s.description);
    std::cout << fmt::format("{:<{}}  made by: {}\n", "", width, hardStateRecipe(s));
    if (st.stored)
      std::cout << fmt::format("{:<{}}  stored: step {}, {} rows, made in {:.0f} s wall{}\n", "", width, st.record.step,
                               st.record.rows, st.record.wall_seconds, st.current ? "" : "; " + st.why);
    else
      std::cout << fmt::format("{:<{}}  making it: {}\n", "", width, s.cost);
  }
  return 0;
}

int stateMake(const StateArgs &a) {
  std::vector<const HardState *> todo;
  for (const std::string &n : a.names) {
    if (n == "all") {
      for (const HardState &s : hardStates()) todo.push_back(&s);
    } else if (const HardState *s = findHardState(n)) {
      todo.push_back(s);
    } else {
      std::cerr << fmt::format("gasgrain state make: error: no state named '{}'; the states: {} (or all)\n", n,
                               hardStateNames());
      return 2;
    }
  }
  const std::filesystem::path dir = hardStatesDir();
  return withWorkers(a.threads, [&] {
    for (const HardState *s : todo) {
      try {
        const StoredHardState st = storedHardState(*s, dir);
        if (st.current && !a.force) {
          std::cout << fmt::format("{}: kept {} (current: t = {:.5f} s, {} grains, made in {:.0f} s; --force makes it "
                                   "anew)\n",
                                   s->name, st.file.string(), st.record.t, st.record.grains, st.record.wall_seconds)
                    << std::flush;
          continue;
        }
        std::cerr << fmt::format("gasgrain state: making {} ({}): {}; {}\n", s->name,
                                 st.why, hardStateRecipe(*s), s->cost)
                  << std::flush;
        HardStateOptions o;
        o.dir = dir;
        o.force = true;
        o.log = &std::cerr;
        const MadeHardState m = makeHardState(*s, o);
        const HardStateRecord &r = m.record;
        std::cout << fmt::format("{}: made in {:.1f} s: {} (t = {:.5f} s, step {}, {} grains, {} rows, state hash "
                                 "{:016x})\n",
                                 s->name, r.wall_seconds, m.file.string(), r.t, r.step, r.grains, r.rows, r.state_hash)
                  << std::flush;
      } catch (const SceneError &e) {
        std::cerr << fmt::format("gasgrain state make: error: {}: {}\n", s->name, e.what());
        return 2;
      } catch (const std::exception &e) {
        std::cerr << fmt::format("gasgrain state make: error: {}: {}\n", s->name, e.what());
        return 1;
      }
    }
    return 0;
  });
}

std::string stateTable() {
  std::string out;
  for (const HardState &s : hardStates())
    out += fmt::format("  {}: {}\n      {}; {}\n", s.name, s.description, hardStateRecipe(s), s.cost);
  return out;
}

}  // namespace

void addStateCommand(CLI::App &app) {
  auto args = std::make_shared<StateArgs>();
  CLI::App *cmd =
      app.add_subcommand("state", "List or make the stored hard states that contact-solver benchmarks read");
  cmd->require_subcommand(1);
  cmd->footer(fmt::format(
      "A stored state is a checkpoint of a built-in scene a fixed number of steps after t = 0, kept in the cache "
      "($GASGRAIN_CACHE/states, default ~/.cache/gasgrain/states) as NAME.ckpt with a sidecar NAME.json (scene, "
      "overrides, t (s), step, grains, rows, wall seconds to make, state hash, checkpoint format). gasgrain_bench's "
      "BM_StateSolve/<state>/<solver> times each contact solver on them.\nStates:\n{}",
      stateTable()));

  CLI::App *list =
      cmd->add_subcommand("list", "Each state: name, whether stored (yes, stale, no), t (s), grains, file");
  list->footer("t is the state's simulated time (s): as stored, or the one it will have when made (steps x time.h). "
               "`stale`: made by an older recipe or checkpoint format; `gasgrain state make NAME` remakes it.");
  list->callback([] {
    const int rc = stateList();
    if (rc != 0) throw CLI::RuntimeError(rc);
  });

  CLI::App *make = cmd->add_subcommand("make", "Make the named states (or all) and store them in the cache");
  make->add_option("names", args->names, fmt::format("States to make: {}, or all", hardStateNames()))
      ->required()
      ->type_name("NAME...");
  make->add_option("--threads,-j", args->threads, "TBB worker threads [default: all cores]")
      ->type_name("N")
      ->check(CLI::Range(1, 4096));
  make->add_flag("--force", args->force, "Make a state anew even when a current one is stored");
  make->footer(
      "Runs each state's scene from its initial grains for its steps (h = time.h, 1e-5 s in every state) and stores "
      "the checkpoint atomically; a progress line every 15 s on stderr (t (s), steps/s, sweeps of the last step, ETA "
      "(s)). A current stored state is kept unless --force; a stale one is made anew. Packings the states start from "
      "are made on first use (pack-small: seconds; pack-paper: several minutes).\n"
      "Examples:\n"
      "  gasgrain state make pile-100 pile-200 pile-400 --threads 2\n"
      "  gasgrain state make all");
  make->callback([args] {
    const int rc = stateMake(*args);
    if (rc != 0) throw CLI::RuntimeError(rc);
  });
}

}  // namespace gg::cli
