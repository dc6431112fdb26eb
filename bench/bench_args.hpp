#pragma once
// Command-line helpers of the bench programs that are not Google Benchmark runs.
#include <sstream>
#include <string>
#include <vector>

namespace gg::bench {

// "a,b,,c" -> {"a", "b", "c"}: a comma-separated list, empty items dropped.
inline std::vector<std::string> splitList(const std::string &s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  for (std::string x; std::getline(in, x, ',');)
    if (!x.empty()) out.push_back(x);
  return out;
}

}  // namespace gg::bench
