// gasgrain_error_bound [--states flow-160k,heap-small,heap-156k,pile-400] [--relaxations 1,1.8]
//                      [--errors 0.3,0.1,0.01,0.001] [--max-sweeps 20000] [--check-every 5]
// How far the contact error (docs/MODEL.md §6.4) bounds the grain-velocity error, per stored hard
// state (`gasgrain state make NAME`): the next step's contact problem of the state, its warm start
// the impulses the engine would start from (the state's, matched to the step's rows by grain ids),
// its reference the engine's Newton solve to rounding. From the warm start, sequential Gauss-Seidel
// sweeps with each relaxation; the contact error is read every --check-every sweeps, and at the
// first reading below each --errors threshold (g h) the largest grain-velocity error against the
// reference is printed, in g h, with its ratio to the contact error. One thread: the sweeps are
// the sequential solver's (the coloured one reaches the same errors in other sweep counts).
// Results: docs/STUDIES.md (contact error against the relative impulse change).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "bench/bench_args.hpp"
#include "bench/reference_step.hpp"
#include "engine/world.hpp"
#include "solvers/contact/contact_error.hpp"
#include "solvers/contact/gauss_seidel.hpp"
#include "tools/driver/hard_states.hpp"

namespace {

using namespace gg;

using bench::splitList;

struct Problem {
  std::vector<ContactRow> rows;  // impulses: the warm start
  std::vector<Vec2> v_free, v_ref;
  std::vector<double> inv_m;
  double gh = 0;  // g h (m/s)
  double ref_error = 0;  // the reference's own contact error (m/s)
};

Problem makeProblem(const HardState &hs) {
  bench::ReferenceStep r = bench::referenceStep(hs);
  if (!r.converged)
    std::cerr << fmt::format("gasgrain_error_bound: {}: the reference Newton solve stopped on its cap\n", hs.name);
  Problem pb;
  pb.ref_error = contactError(r.rows, r.v_ref).max_abs;
  for (std::size_t k = 0; k < r.rows.size(); ++k) r.rows[k].p = r.warm[k];
  pb.rows = std::move(r.rows);
  pb.v_free = std::move(r.v_free);
  pb.v_ref = std::move(r.v_ref);
  pb.inv_m = std::move(r.inv_m);
  pb.gh = r.gh;
  return pb;
}

}  // namespace

int main(int argc, char **argv) {
  std::vector<std::string> states = {"flow-160k", "heap-small", "heap-156k", "pile-400"};
  std::vector<double> relaxations = {1.0, 1.8}, errors = {0.3, 0.1, 0.01, 0.001};
  int max_sweeps = 20000, every = 5;
  try {
    for (int a = 1; a < argc; ++a) {
      const std::string arg = argv[a];
      if (arg == "-h" || arg == "--help") {
        std::cout << "usage: gasgrain_error_bound [--states LIST] [--relaxations LIST] [--errors LIST (g h)] "
                     "[--max-sweeps N] [--check-every N]\n"
                     "How far the contact error bounds the grain-velocity error on stored hard states (see the "
                     "comment at the top of bench/error_bound.cpp and docs/STUDIES.md).\nStates: "
                  << hardStateNames() << "\n";
        return 0;
      }
      if (a + 1 >= argc) throw std::invalid_argument(fmt::format("{} needs a value", arg));
      const std::string value = argv[++a];
      const auto numbers = [&] {
        std::vector<double> x;
        for (const std::string &s : splitList(value)) {
          std::size_t used = 0;
          double d = 0;
          try {
            d = std::stod(s, &used);
          } catch (const std::exception &) {
          }
          if (used != s.size() || !std::isfinite(d)) throw std::invalid_argument(fmt::format("{} {}: {} is not a number", arg, value, s));
          x.push_back(d);
        }
        if (x.empty()) throw std::invalid_argument(fmt::format("{} {}: no numbers", arg, value));
        return x;
      };
      if (arg == "--states") states = splitList(value);
      else if (arg == "--relaxations") relaxations = numbers();
      else if (arg == "--errors") errors = numbers();
      else if (arg == "--max-sweeps") max_sweeps = static_cast<int>(numbers().front());
      else if (arg == "--check-every") every = static_cast<int>(numbers().front());
      else throw std::invalid_argument(fmt::format("unknown option {} (--help lists them)", arg));
    }
    if (max_sweeps < 1 || every < 1) throw std::invalid_argument("--max-sweeps and --check-every must be >= 1");
    for (double r : relaxations)
      if (!(r > 0 && r < 2)) throw std::invalid_argument(fmt::format("relaxation {} outside (0, 2)", r));
    std::sort(errors.begin(), errors.end(), std::greater<>());
  } catch (const std::exception &e) {
    std::cerr << "gasgrain_error_bound: " << e.what() << "\n";
    return 2;
  }
  int failures = 0;
  for (const std::string &name : states) {
    const HardState *hs = findHardState(name);
    if (!hs) {
      std::cerr << fmt::format("gasgrain_error_bound: no state {} (states: {})\n", name, hardStateNames());
      return 2;
    }
    Problem pb;
    try {
      pb = makeProblem(*hs);
    } catch (const std::exception &e) {
      std::cerr << "gasgrain_error_bound: " << e.what() << "\n";
      ++failures;
      continue;
    }
    const double gh = pb.gh;
    std::cout << fmt::format("{}: {} grains, {} rows; reference contact error {:.2g} g h\n", name, pb.v_ref.size(),
                             pb.rows.size(), pb.ref_error / gh);
    for (double omega : relaxations) {
      std::vector<ContactRow> rows = pb.rows;
      std::vector<Vec2> v = pb.v_free;
      for (const ContactRow &r : rows) applyImpulse(r, v.data(), pb.inv_m.data());
      std::cout << fmt::format("  w = {}: from the warm start, contact error {:.3g} g h, velocity error {:.3g} g h\n",
                               omega, contactError(rows, v).max_abs / gh, bench::maxVelocityError(v, pb.v_ref) / gh);
      std::size_t next = 0;
      int sweep = 0;
      for (sweep = 1; sweep <= max_sweeps && next < errors.size(); ++sweep) {
        for (ContactRow &r : rows) solveRow(r, v.data(), pb.inv_m.data(), omega);
        if (sweep % every) continue;
        const double e = contactError(rows, v).max_abs / gh;
        for (; next < errors.size() && e <= errors[next]; ++next) {
          const double ve = bench::maxVelocityError(v, pb.v_ref) / gh;
          std::cout << fmt::format("    contact error <= {:<6g} g h at sweep {:>5}: {:.3g} g h; velocity error {:.3g} g h, "
                                   "{:.1f}x the contact error\n",
                                   errors[next], sweep, e, ve, ve / e);
        }
      }
      if (next < errors.size())
        std::cout << fmt::format("    {:g} g h not reached in {} sweeps\n", errors[next], max_sweeps);
    }
  }
  return failures ? 1 : 0;
}
