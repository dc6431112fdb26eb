#pragma once
// Errors every layer may raise about its input.
#include <stdexcept>
#include <string>

namespace gg {

// A bad scene or bad input: names the field, the value and what is allowed, and where it came
// from when known (origin: a file path, "built-in scene X" or "--set k=v"; line and column in it,
// 0 = unknown). what() reads "origin:line:column: field = value: allowed"; with an empty field
// (a TOML syntax error) it reads "origin:line:column: allowed".
struct SceneError : std::runtime_error {
  std::string field, value, allowed;
  std::string origin;
  int line = 0, column = 0;
  SceneError(std::string f, std::string v, std::string a, std::string o = {}, int l = 0, int c = 0);
  static std::string message(const std::string &f, const std::string &v, const std::string &a, const std::string &o,
                             int l, int c);
};

}  // namespace gg
