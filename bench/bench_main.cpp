// gasgrain_bench's main: Google Benchmark's, plus
//  - the machine and build recorded in the JSON context (CPU model, cores available to this process,
//    compiler, compile flags, git commit, load average at start, benchmark knobs from the environment);
//  - a default filter that leaves out the big BM_Step sizes (160k, 640k and their pack-small stand-ins
//    156k, 627k: each needs a 1000-step warm-up of minutes): a run without --benchmark_filter stays
//    quick-ish; name them to run them, e.g. --benchmark_filter='BM_Step/160k' or
//    --benchmark_filter=. for everything.
#include <benchmark/benchmark.h>
#include <fmt/format.h>
#include <sched.h>
#include <sys/stat.h>
#include <tbb/version.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>

namespace {

constexpr const char *kDefaultFilter = "-BM_Step/(160k|640k|156k|627k)/";

std::string trim(std::string s) {
  const auto b = s.find_first_not_of(" \t\r\n"), e = s.find_last_not_of(" \t\r\n");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

std::string cpuModel() {
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("model name", 0) == 0) return trim(line.substr(line.find(':') + 1));
  return "unknown";
}

int coresAvailable() {
  cpu_set_t set;
  CPU_ZERO(&set);
  return sched_getaffinity(0, sizeof set, &set) == 0 ? CPU_COUNT(&set) : 0;
}

std::string readFirstLine(const char *path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  return trim(line);
}

// The compile flags as GCC records them in the debug info (DW_AT_producer, -grecord-gcc-switches is
// on by default): "GNU C++20 12.2.0 -mtune=generic -march=x86-64 -g -O3 ...". Empty without -g.
std::string recordedFlags() {
  std::ifstream in("/proc/self/exe", std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string bin = ss.str();
  for (std::size_t at = bin.find("GNU C++"); at != std::string::npos; at = bin.find("GNU C++", at + 1)) {
    const std::size_t end = bin.find('\0', at);
    std::string producer = bin.substr(at, end == std::string::npos ? 256 : end - at);
    if (producer.find(" -O") != std::string::npos) return producer;
  }
  return {};
}

// What the preprocessor knows about the build, for builds without debug info.
std::string macroFlags() {
  std::string f;
#if defined(__OPTIMIZE__)
  f += "optimised";
#else
  f += "not optimised";
#endif
#if defined(NDEBUG)
  f += ", NDEBUG";
#endif
#if defined(__AVX2__)
  f += ", AVX2";
#endif
#if defined(__FMA__)
  f += ", FMA";
#endif
#if defined(__AVX512F__)
  f += ", AVX-512F";
#endif
  return f;
}

std::string command(const std::string &cmd) {
  std::array<char, 256> buf{};
  std::string out;
  if (FILE *p = popen(cmd.c_str(), "r")) {
    while (std::fgets(buf.data(), buf.size(), p)) out += buf.data();
    pclose(p);
  }
  return trim(out);
}

// When this binary was last written (UTC), from stat() of /proc/self/exe's target.
std::string binaryMtime() {
  struct stat st {};
  if (stat("/proc/self/exe", &st) != 0) return {};
  std::tm tm{};
  gmtime_r(&st.st_mtime, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

void addMachineContext() {
  using benchmark::AddCustomContext;
  AddCustomContext("cpu_model", cpuModel());
  AddCustomContext("nproc", std::to_string(coresAvailable()));
#if defined(__clang__)
  AddCustomContext("compiler", std::string("clang ") + __clang_version__);
#elif defined(__GNUC__)
  AddCustomContext("compiler", std::string("GCC ") + __VERSION__);
#endif
  const std::string flags = recordedFlags();
  AddCustomContext("compile_flags", flags.empty() ? macroFlags() : flags);
  AddCustomContext("build_macros", macroFlags());
  AddCustomContext("tbb", TBB_VERSION_STRING);
#ifdef GASGRAIN_SOURCE_DIR
  // The source tree's HEAD when the benchmarks ran (not necessarily what was built: the checkout may
  // have moved on since the build); binary_mtime says when the binary was linked.
  AddCustomContext("git_commit",
                   command(fmt::format("git -C '{}' describe --always --dirty --abbrev=12 2>/dev/null", GASGRAIN_SOURCE_DIR)));
#endif
  AddCustomContext("binary_mtime", binaryMtime());
  AddCustomContext("loadavg_at_start", readFirstLine("/proc/loadavg"));
  for (const char *env : {"GASGRAIN_BENCH_PACKING", "GASGRAIN_BENCH_WARMUP_STEPS", "GASGRAIN_BENCH_SETTLE_STEPS",
                          "GASGRAIN_BENCH_SET", "GASGRAIN_BENCH_MACHINE"}) {
    const char *v = std::getenv(env);
    AddCustomContext(env, v ? v : "");
  }
}

}  // namespace

int main(int argc, char **argv) {
  bool has_filter = std::getenv("BENCHMARK_FILTER") != nullptr;
  for (int k = 1; k < argc; ++k)
    if (std::strncmp(argv[k], "--benchmark_filter", 18) == 0) has_filter = true;
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  if (!has_filter) {
    benchmark::SetBenchmarkFilter(kDefaultFilter);
    std::cerr << fmt::format("gasgrain_bench: no --benchmark_filter given: using '{}' (BM_Step at 156k and more "
                             "is opt-in; --benchmark_filter=. runs everything)\n",
                             kDefaultFilter);
  }
  addMachineContext();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
