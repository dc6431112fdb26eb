#pragma once
// `gasgrain analyze`: the whole analysis of one run directory, written as CSV files (units in a header
// comment), grain exports for the snapshot pictures and summary.json. Every file, column and definition
// is described in docs/ANALYSIS.md.
#include <filesystem>
#include <iosfwd>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "tools/analysis/spectra.hpp"

namespace gg::analysis {

struct AnalyzeOptions {
  std::filesystem::path run_dir;
  std::filesystem::path out_dir;        // empty: run_dir / "analysis"
  double threshold = 0.3;               // interface threshold on the 2-D solid fraction rho2 (-)
  double window_t0 = 0.01;              // growth-rate fit window (s)
  double window_t1 = 0.06;
  std::vector<double> profile_times;    // (s); empty: the paper's Fig. 8-9 times within the run
  std::vector<double> strip_times;      // (s); empty: the paper's Fig. 5, 6, 20 times within the run
  int modes = 20;                       // lowest modes written to modes.csv (-)
  int box = 8;                          // wave numbers per box of the dispersion relation (-)
  double early_end = 0.02;              // end of the early series (s)
  RowSelection rows = RowSelection::WithGrains;
  int dry_nodes = -1;                   // grid nodes across for snapshots without /fields; -1: from the
                                        // scene (gas.nodes_across), else W / (2.5 mean d)
  double breakthrough_depth = 2.0;      // breakthrough cap depth, in lattice constants (-)
  std::optional<std::pair<double, double>> plateau;  // <k> plateau window (s); default: see ANALYSIS.md
  bool export_grains = true;            // grains/*.f32 for the snapshot pictures
  std::ostream *log = nullptr;          // progress lines; nullptr: quiet
};

struct AnalyzeResult {
  std::filesystem::path out_dir;
  std::vector<std::string> files;  // written, relative to out_dir
  int snapshots = 0;
  double breakthrough_t = 0;       // (s), NaN when not reached
  double mean_k_plateau = 0;       // (cm^-1)
  std::vector<std::string> headline;  // the summary's main numbers, one line each, with units
};

// Throws std::invalid_argument for bad options or a directory without snapshots, std::runtime_error for
// unreadable or malformed files; each message names the option or file and what is wrong.
AnalyzeResult analyzeRun(const AnalyzeOptions &opt);

// Where tools/plots lives: $GASGRAIN_PLOTS_DIR, else the source tree this library was built from.
std::filesystem::path plotsDir();
// A python3 that imports matplotlib and numpy: $GASGRAIN_PYTHON, else python3 on PATH, else
// /usr/bin/python3. Empty when none does.
std::string findPlotPython();

}  // namespace gg::analysis
