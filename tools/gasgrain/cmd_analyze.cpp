// Temporary: this subcommand is being written.
#include <iostream>

#include "tools/gasgrain/commands.hpp"

namespace gg::cli {
void addAnalyzeCommand(CLI::App &app) {
  auto *cmd = app.add_subcommand("analyze", "(not yet available)");
  cmd->callback([] { std::cerr << "gasgrain analyze: not yet available\n"; std::exit(2); });
}
}  // namespace gg::cli
