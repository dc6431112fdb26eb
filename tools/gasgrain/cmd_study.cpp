// Temporary: this subcommand is being written.
#include <iostream>

#include "tools/gasgrain/commands.hpp"

namespace gg::cli {
void addStudyCommand(CLI::App &app) {
  auto *cmd = app.add_subcommand("study", "(not yet available)");
  cmd->callback([] { std::cerr << "gasgrain study: not yet available\n"; std::exit(2); });
}
}  // namespace gg::cli
