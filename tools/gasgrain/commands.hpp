#pragma once
// Subcommands of the gasgrain CLI; each lives in its own cmd_*.cpp and registers itself on the app.
#include <CLI/CLI.hpp>

namespace gg::cli {
void addRunCommand(CLI::App &app);      // cmd_run.cpp: run SCENE --out DIR ...
void addScenesCommand(CLI::App &app);   // cmd_scenes.cpp: list built-in scenes / print one
void addPackCommand(CLI::App &app);     // cmd_pack.cpp: make and store a packing
void addAnalyzeCommand(CLI::App &app);  // cmd_analyze.cpp: analysis of a run directory
void addStudyCommand(CLI::App &app);    // cmd_study.cpp: study sets (main, density, solvers, ...)
void addStateCommand(CLI::App &app);    // cmd_state.cpp: list / make the stored hard states
}  // namespace gg::cli
