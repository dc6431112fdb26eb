// gasgrain: the command line. Each subcommand lives in its own cmd_*.cpp and registers itself here.
// Exit codes: 0 success; 1 a runtime failure (I/O, solver library); 2 bad input or usage (scene,
// packing file, arguments, an output that would be overwritten); 3 a run stopped early by the
// scene's stop rules (contacts.stop_on_cap, gas.stop_on_failure); 4 a run stopped because its state
// became non-finite. A subcommand reports its code by
// throwing CLI::RuntimeError(code), which CLI11 passes through without printing.
#include <CLI/CLI.hpp>

#include <exception>
#include <iostream>

#include "tools/gasgrain/commands.hpp"

int main(int argc, char **argv) {
  CLI::App app{"gasgrain: gas-grain flows (granular Rayleigh-Taylor instability). Frictionless discs by "
               "contact dynamics in a closed cell, optionally coupled to a Darcy gas on a grid.",
               "gasgrain"};
  app.require_subcommand(1);
  app.footer("Run `gasgrain SUBCOMMAND --help` for the arguments of each. Units are SI throughout.\n"
             "Exit codes: 0 ok, 1 runtime failure, 2 bad input or usage, 3 run stopped by the scene's stop rules, 4 run stopped on a non-finite state.");
  gg::cli::addRunCommand(app);
  gg::cli::addScenesCommand(app);
  gg::cli::addPackCommand(app);
  gg::cli::addAnalyzeCommand(app);
  gg::cli::addStudyCommand(app);
  gg::cli::addStateCommand(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError &e) {
    const int rc = app.exit(e);
    // CLI11's own codes for usage errors (100+) become our "bad usage" code; help and
    // subcommand results pass through.
    return (rc == 0 || e.get_name() == "RuntimeError") ? rc : 2;
  } catch (const std::exception &e) {
    std::cerr << "gasgrain: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
