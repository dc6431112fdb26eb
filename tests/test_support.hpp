// Helpers shared by the test files: a scratch directory, whole-file reads and running the CLI.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace gg::testing_support {

// A fresh directory under the system temp dir, removed with everything in it at scope exit. The
// pid keeps concurrent test processes (ctest -j) apart.
struct TempDir {
  std::filesystem::path path;
  explicit TempDir(const std::string &name) {
    path = std::filesystem::temp_directory_path() / ("gasgrain_test_" + std::to_string(::getpid()) + "_" + name);
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ~TempDir() { std::filesystem::remove_all(path); }
  TempDir(const TempDir &) = delete;
  TempDir &operator=(const TempDir &) = delete;
};

// The whole file as bytes; empty when it cannot be read.
inline std::string slurp(const std::filesystem::path &p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// A path quoted for the shell. Appended, not "'" + ... : GCC 12 -O3 warns (-Wrestrict, falsely) on
// a literal + std::string temporary.
inline std::string q(const std::filesystem::path &p) {
  std::string s = "'";
  return s.append(p.string()).append("'");
}

struct CliResult {
  int rc = -1;
  std::string out, err;
};

#ifdef GASGRAIN_CLI
// Runs `gasgrain ARGS` through the shell with the packing cache in `tmp`, capturing stdout and stderr.
inline CliResult gasgrain(const std::string &args, const TempDir &tmp) {
  const std::filesystem::path out = tmp.path / "stdout.txt", err = tmp.path / "stderr.txt";
  const std::string cmd = "GASGRAIN_CACHE='" + (tmp.path / "cache").string() + "' '" GASGRAIN_CLI "' " + args + " >'" +
                          out.string() + "' 2>'" + err.string() + "'";
  const int status = std::system(cmd.c_str());
  CliResult r;
  r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}
#endif

}  // namespace gg::testing_support
