// BM_StateSolve/<state>/<solver>: every contact solver of core/solver_list.hpp (kContactSolvers: a
// solver added there appears here) on every stored hard state (tools/driver/hard_states.hpp, made
// by `gasgrain state make NAME`; the benchmarks never make one: a missing state is an error that
// names the command).
//
// The World is made of the scene stored in the state's checkpoint, then GASGRAIN_BENCH_SET (e.g.
// "contacts.tolerance=1e-6" or "contacts.stop_rule=contact-error contacts.error_tolerance=1e-7"),
// then contacts.solver = <solver>, with the settings the solver does not take switched off
// (contacts.adaptive_relaxation, contacts.active_set). restoreState does not compare scenes, so
// one stored state serves every solver: its warm start holds impulses keyed by grain pairs, which
// every solver starts from. Each repetition restores the state (the state hash checked) and times
// GASGRAIN_BENCH_STATE_STEPS (default 3) single steps from it at 2 TBB workers: the same steps
// from the same state for every solver and build.
//
// Counters, per step: step_ms, contact_solve_ms (World::profile), sweeps (iterations for jacobi,
// apgd and newton), rows; of the last step: contact_error_max (m/s) and contact_error_max_gh (in
// units of g h = gravity x time step) over its rows at v^{n+1} (docs/MODEL.md §6.4); converged
// (1: every timed step's solve stopped on its rule, 0: one hit contacts.max_sweeps); grains, t_ms
// (the state's time) and state_id (low 32 bits of the state's hash). Of the first timed step, the
// same for every solver: velocity_error_max (m/s) and velocity_error_max_gh, the largest grain
// velocity's distance from the reference's, the state's next step solved to rounding by the Newton
// solver (bench/reference_step.hpp, once per state and process, untimed: ~20 s on heap-156k, ~90 s
// on flow-160k), with GASGRAIN_BENCH_SET's physics: the error against a tight reference that solvers
// are compared at.
// GASGRAIN_BENCH_STATE_REFERENCE=0 leaves it out (repeated timings of settings already compared).
#include <benchmark/benchmark.h>
#include <fmt/format.h>

#include <cstdlib>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <vector>

#include "bench/bench_common.hpp"
#include "bench/reference_step.hpp"
#include "core/solver_list.hpp"
#include "io/checkpoint.hpp"
#include "io/scene_file.hpp"
#include "solvers/contact/contact_error.hpp"
#include "tools/driver/hard_states.hpp"

namespace {

using namespace gg;
using gg::bench::Stopwatch;
using gg::bench::Workers;

constexpr int kWorkers = 2;

int timedSteps() {
  const int n = std::atoi(bench::envOr("GASGRAIN_BENCH_STATE_STEPS", "3").c_str());
  return n > 0 ? n : 3;
}

// The stored state, read once per process (the failure too, so that each solver reports it at once).
const Checkpoint &storedState(const HardState &s) {
  static std::map<std::string, std::unique_ptr<Checkpoint>> states;
  static std::map<std::string, std::string> failures;
  static std::mutex m;
  std::lock_guard lock(m);
  if (auto it = states.find(s.name); it != states.end()) return *it->second;
  if (auto it = failures.find(s.name); it != failures.end()) throw std::runtime_error(it->second);
  try {
    const StoredHardState st = storedHardState(s, hardStatesDir());
    if (!st.stored)
      throw std::runtime_error(fmt::format("state {} is not stored ({}: {}): make it with `gasgrain state make {}` "
                                           "({})",
                                           s.name, st.file.string(), st.why, s.name, s.cost));
    if (!st.current)
      std::cerr << fmt::format("gasgrain_bench: note: state {} is {}; timing it anyway (`gasgrain state make {} "
                               "--force` remakes it)\n",
                               s.name, st.why, s.name);
    auto c = std::make_unique<Checkpoint>(readCheckpoint(st.file));
    std::cerr << fmt::format("gasgrain_bench: state {}: t = {:.5f} s, step {}, {} grains, from {}\n", s.name, c->t,
                             c->step, c->grains.size(), st.file.string());
    return *(states[s.name] = std::move(c));
  } catch (const CheckpointError &e) {
    failures[s.name] = fmt::format("state {}: {}: make it anew with `gasgrain state make {} --force`", s.name, e.what(),
                                   s.name);
  } catch (const std::exception &e) {
    failures[s.name] = e.what();
  }
  throw std::runtime_error(failures[s.name]);
}

// The reference velocities of the state's next step by grain id, made once per process.
const std::unordered_map<uint32_t, Vec2> &referenceVelocities(const HardState &s) {
  static std::map<std::string, std::unordered_map<uint32_t, Vec2>> refs;
  static std::mutex m;
  std::lock_guard lock(m);
  if (auto it = refs.find(s.name); it != refs.end()) return it->second;
  const bench::ReferenceStep r = bench::referenceStep(s, bench::benchOverrides());
  if (!r.converged) std::cerr << fmt::format("gasgrain_bench: state {}: the reference Newton solve stopped on its cap\n", s.name);
  std::unordered_map<uint32_t, Vec2> v;
  for (std::size_t k = 0; k < r.id.size(); ++k) v.emplace(r.id[k], r.v_ref[k]);
  return refs[s.name] = std::move(v);
}

// The largest |v_i - v_ref(id_i)| over the grains (m/s): the reference put in the world's grain
// order (a step may reorder the grains, so the two worlds' orders can differ).
double velocityError(const World &w, const std::unordered_map<uint32_t, Vec2> &ref) {
  std::vector<Vec2> aligned(w.grains.size());
  for (std::size_t i = 0; i < aligned.size(); ++i) aligned[i] = ref.at(w.grains.id[i]);
  return bench::maxVelocityError(w.grains.v, aligned);
}

// The state's own scene, then GASGRAIN_BENCH_SET, then the solver; the overrides are validated
// together, after the last one, so the solver may differ in what it takes from the stored one.
Scene solverScene(const HardState &s, const Checkpoint &c, const ContactSolverInfo &solver) {
  std::vector<std::string> overrides = bench::benchOverrides();
  overrides.push_back(fmt::format("contacts.solver={}", solver.name));
  if (!solver.relaxation) overrides.emplace_back("contacts.adaptive_relaxation=false");
  if (!solver.active_set) overrides.emplace_back("contacts.active_set=false");
  return parseScene(c.scene_toml, "stored state " + s.name, overrides);
}

void BM_StateSolve(benchmark::State &state, const HardState *hs, const ContactSolverInfo *solver) {
  const Checkpoint *stored = nullptr;
  const std::unordered_map<uint32_t, Vec2> *v_ref = nullptr;
  World w;
  try {
    stored = &storedState(*hs);
    if (bench::envOr("GASGRAIN_BENCH_STATE_REFERENCE", "1") != "0") v_ref = &referenceVelocities(*hs);
    const Scene scene = solverScene(*hs, *stored, *solver);
    w = makeWorld(scene, Grains{});
    if (const std::string why = stateMismatch(w, *stored); !why.empty())
      throw std::runtime_error(fmt::format("GASGRAIN_BENCH_SET does not fit the state ({})", why));
    Checkpoint c = *stored;
    bench::restartPressureSolverIfChanged(c, scene.gas.solver,
                                          parseScene(c.scene_toml, "stored state " + hs->name).gas.solver);
    restoreState(w, c);  // throws unless the state hash comes out as stored
  } catch (const std::exception &e) {
    state.SkipWithError(fmt::format("BM_StateSolve/{}/{}: {}", hs->name, solver->name, e.what()).c_str());
    return;
  }
  Workers workers(kWorkers);
  double solve = 0, sweeps = 0, rows = 0;
  bool converged = true;
  double v_error = -1;
  Stopwatch sw;
  for (auto _ : state) {
    sw.time(state, [&] { step(w); });
    if (v_ref && v_error < 0) v_error = velocityError(w, *v_ref);
    const StepProfile &p = w.profile;
    solve += p.seconds[static_cast<int>(Stage::SolveContacts)];
    sweeps += p.sweeps;
    rows += static_cast<double>(w.contacts.rows.size());
    converged = converged && p.contacts_converged;
  }
  const double n = static_cast<double>(state.iterations());
  const ContactError e = contactError(w.contacts.rows, w.grains.v);
  const double gh = gravityStepVelocity(w.scene);
  state.counters["step_ms"] = 1e3 * sw.total / n;
  state.counters["contact_solve_ms"] = 1e3 * solve / n;
  state.counters["sweeps"] = sweeps / n;
  state.counters["rows"] = rows / n;
  state.counters["contact_error_max"] = e.max_abs;
  if (gh > 0) state.counters["contact_error_max_gh"] = e.max_abs / gh;
  if (v_ref) {
    state.counters["velocity_error_max"] = v_error;
    if (gh > 0) state.counters["velocity_error_max_gh"] = v_error / gh;
  }
  state.counters["converged"] = converged ? 1 : 0;
  state.counters["grains"] = static_cast<double>(w.grains.size());
  state.counters["t_ms"] = 1e3 * stored->t;
  state.counters["state_id"] = static_cast<double>(stored->state_hash & 0xffffffffu);
}

const bool registered = [] {
  const int steps = timedSteps();
  for (const HardState &s : hardStates())
    for (const ContactSolverInfo &solver : kContactSolvers)
      benchmark::RegisterBenchmark(fmt::format("BM_StateSolve/{}/{}", s.name, solver.name).c_str(), BM_StateSolve, &s,
                                   &solver)
          ->UseManualTime()
          ->MeasureProcessCPUTime()
          ->Iterations(steps)
          ->Unit(benchmark::kMillisecond);
  return true;
}();

}  // namespace
