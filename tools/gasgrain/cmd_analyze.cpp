// `gasgrain analyze DIR`: the analysis of one run directory (tools/analysis/analyze_run) and, with
// --plots, the figures drawn by tools/plots/plot_run.py. docs/ANALYSIS.md describes every output.
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "tools/analysis/analyze_run.hpp"
#include "tools/gasgrain/commands.hpp"

namespace gg::cli {
namespace {

struct AnalyzeArgs {
  std::string run_dir, out_dir;
  double threshold = 0.3;
  std::vector<double> window, profile_times, strip_times, plateau;
  int modes = 20, box = 8, nodes = -1;
  double early_end = 0.02, breakthrough_depth = 2.0;
  std::string rows = "grains";
  bool plots = false, no_grains = false;
};

int runPlots(const std::filesystem::path &out_dir) {
  const auto script = analysis::plotsDir() / "plot_run.py";
  if (!std::filesystem::exists(script)) {
    std::cerr << fmt::format("gasgrain analyze: plotting script not found at {} (set GASGRAIN_PLOTS_DIR to the "
                             "folder holding plot_run.py)\n",
                             script.string());
    return 1;
  }
  const std::string py = analysis::findPlotPython();
  if (py.empty()) {
    std::cerr << "gasgrain analyze: no python3 with matplotlib and numpy found (tried $GASGRAIN_PYTHON, python3, "
                 "/usr/bin/python3).\n  Install Debian's python3-matplotlib and python3-numpy (tools/setup.sh), "
                 "or set GASGRAIN_PYTHON to an interpreter that has them.\n";
    return 1;
  }
  const std::string cmd = fmt::format("'{}' '{}' '{}'", py, script.string(), out_dir.string());
  std::cerr << "analyze: " << cmd << '\n';
  const int rc = std::system(cmd.c_str());
  if (rc != 0) {
    std::cerr << fmt::format("gasgrain analyze: plotting failed (exit status {})\n", rc);
    return 1;
  }
  return 0;
}

}  // namespace

void addAnalyzeCommand(CLI::App &app) {
  auto args = std::make_shared<AnalyzeArgs>();
  auto *cmd = app.add_subcommand("analyze", "Analyse a run directory: spectra, interface, growth rates, profiles");
  cmd->add_option("dir", args->run_dir, "Run directory (scene.toml, series.csv, snapshots/)")
      ->required()
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--out", args->out_dir, "Output directory (default DIR/analysis)");
  cmd->add_option("--threshold", args->threshold, "Interface threshold on the 2-D solid fraction rho2")
      ->capture_default_str();
  cmd->add_option("--window", args->window, "Growth-rate fit window T0 T1 (s), default 0.01 0.06")->expected(2);
  cmd->add_option("--profile-times", args->profile_times, "Profile times t1,t2,... (s)")->delimiter(',');
  cmd->add_option("--strip-times", args->strip_times, "Snapshot-picture times t1,t2,... (s)")->delimiter(',');
  cmd->add_option("--plateau", args->plateau, "<k> plateau window T0 T1 (s)")->expected(2);
  cmd->add_option("--modes", args->modes, "Lowest modes written to modes.csv")->capture_default_str();
  cmd->add_option("--box", args->box, "Wave numbers per box of the dispersion relation")->capture_default_str();
  cmd->add_option("--early-end", args->early_end, "End of the early series (s)")->capture_default_str();
  cmd->add_option("--rows", args->rows, "Rows averaged in S(k): grains (rows with grains) or all")
      ->check(CLI::IsMember({"grains", "all"}))
      ->capture_default_str();
  cmd->add_option("--nodes", args->nodes, "Grid nodes across for snapshots without /fields (default: scene)");
  cmd->add_option("--breakthrough-depth", args->breakthrough_depth,
                  "Breakthrough when the thinnest dense cap is <= this many lattice constants")
      ->capture_default_str();
  cmd->add_flag("--no-grains", args->no_grains, "Do not export grains for the snapshot pictures");
  cmd->add_flag("--plots", args->plots, "Draw the figures with tools/plots/plot_run.py (python3 + matplotlib)");
  cmd->callback([args] {
    analysis::AnalyzeOptions opt;
    opt.run_dir = args->run_dir;
    opt.out_dir = args->out_dir;
    opt.threshold = args->threshold;
    if (args->window.size() == 2) {
      opt.window_t0 = args->window[0];
      opt.window_t1 = args->window[1];
    }
    if (args->plateau.size() == 2) opt.plateau = std::pair{args->plateau[0], args->plateau[1]};
    opt.profile_times = args->profile_times;
    opt.strip_times = args->strip_times;
    opt.modes = args->modes;
    opt.box = args->box;
    opt.early_end = args->early_end;
    opt.rows = args->rows == "all" ? analysis::RowSelection::All : analysis::RowSelection::WithGrains;
    opt.dry_nodes = args->nodes;
    opt.breakthrough_depth = args->breakthrough_depth;
    opt.export_grains = !args->no_grains;
    opt.log = &std::cerr;
    analysis::AnalyzeResult res;
    try {
      res = analysis::analyzeRun(opt);
    } catch (const std::invalid_argument &e) {
      std::cerr << "gasgrain analyze: " << e.what() << '\n';
      throw CLI::RuntimeError(2);  // bad input or usage (main.cpp's exit codes)
    } catch (const std::exception &e) {
      std::cerr << "gasgrain analyze: " << e.what() << '\n';
      throw CLI::RuntimeError(1);  // runtime failure
    }
    std::cout << fmt::format("analysis of {} snapshots in {}\n", res.snapshots, res.out_dir.string());
    for (const auto &f : res.files) std::cout << "  " << f << '\n';
    for (const auto &line : res.headline) std::cout << line << '\n';
    if (args->plots) {
      if (runPlots(res.out_dir) != 0) throw CLI::RuntimeError(1);
    }
  });
}

}  // namespace gg::cli
