// Checkpoints through the CLI as a user meets them (GASGRAIN_CLI, a child process):
//  - kill test: a coupled run killed with SIGKILL mid-way and resumed with --resume ends in the state
//    hash of an uninterrupted run, with a byte-identical series.csv and the same snapshots and frames;
//  - SIGINT / SIGTERM stop a run cleanly after the current step with a checkpoint, exit 130 / 143, and
//    say how to resume; the resumed run again ends in the uninterrupted run's hash;
//  - a corrupt, truncated or missing checkpoint, a changed scene.toml and a shortened series.csv are
//    refused with exit code 2 and one error line, and nothing in the run directory changes.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <thread>

#include "io/checkpoint.hpp"
#include "io/scene_file.hpp"
#include "tests/test_checkpoint_scenes.hpp"
#include "tests/test_support.hpp"

namespace gg {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

using gg::testing_support::TempDir;
using gg::testing_support::slurp;

// `gasgrain ARGS` as a child process with stdout and stderr in files; exec'd directly (no shell), so
// a signal sent to the pid reaches gasgrain itself.
struct Child {
  pid_t pid = -1;
  fs::path out, err;
};

Child spawn(const std::vector<std::string> &args, const fs::path &log_stem) {
  Child c;
  c.out = log_stem.string() + ".out";
  c.err = log_stem.string() + ".err";
  std::vector<std::string> all = {GASGRAIN_CLI};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char *> argv;
  for (std::string &a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  const std::string out = c.out.string(), err = c.err.string();
  c.pid = ::fork();
  if (c.pid == 0) {  // only async-signal-safe calls between fork and exec
    const int fo = ::open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int fe = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fo < 0 || fe < 0) ::_exit(126);
    ::dup2(fo, 1);
    ::dup2(fe, 2);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return c;
}

// The exit code, or 1000 + the signal when the child was killed by one; -1 on a timeout.
int waitFor(const Child &c, double timeout_s = 120) {
  const auto t0 = Clock::now();
  while (true) {
    int status = 0;
    const pid_t r = ::waitpid(c.pid, &status, WNOHANG);
    if (r == c.pid) return WIFEXITED(status) ? WEXITSTATUS(status) : 1000 + WTERMSIG(status);
    if (std::chrono::duration<double>(Clock::now() - t0).count() > timeout_s) {
      ::kill(c.pid, SIGKILL);
      ::waitpid(c.pid, &status, 0);
      return -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

struct Result {
  int rc = -1;
  std::string err;
};

Result gasgrain(const std::vector<std::string> &args, const fs::path &log_stem) {
  const Child c = spawn(args, log_stem);
  Result r;
  r.rc = waitFor(c);
  r.err = slurp(c.err);
  return r;
}

// "state hash 0x..." of the summary; 0 when absent.
uint64_t stateHashOf(const std::string &err) {
  const std::string key = "state hash 0x";
  const std::size_t at = err.rfind(key);
  return at == std::string::npos ? 0 : std::stoull(err.substr(at + key.size(), 16), nullptr, 16);
}

int64_t checkpointStep(const fs::path &run) { return readCheckpoint(checkpointFile(run)).step; }

// The kill-test scene: 300 stirred grains with gas (tests/test_checkpoint_scenes.hpp), 1500 steps (a
// second or two on 2 cores): long enough to be stopped mid-way after its first checkpoints, written
// every 0.05 s of wall time. Series rows every 10 steps, snapshots and frames every 500.
constexpr int64_t kEndStep = 1500;
std::string killTestScene() {
  Scene s = testing_scenes::stirred(true);
  s.name = "kill-test";
  s.time.end = 0.015;
  s.output.series_interval = 1e-4;
  s.output.snapshot_interval = 5e-3;
  s.output.frame_interval = 5e-3;
  s.output.frame_width = 64;
  s.output.checkpoint_interval = 0.05;
  s.output.progress_interval = 0.5;
  return sceneToToml(s);
}

std::map<std::string, std::string> filesUnder(const fs::path &dir) {
  std::map<std::string, std::string> m;
  for (const auto &e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) m[fs::relative(e.path(), dir).string()] = slurp(e.path());
  return m;
}

class CheckpointCli : public ::testing::Test {
 protected:
  // The uninterrupted run, shared by the tests of this suite.
  static void SetUpTestSuite() {
    tmp_ = new TempDir("suite");
    std::ofstream(tmp_->path / "kill-test.toml") << killTestScene();
    const fs::path run = tmp_->path / "reference";
    const auto t0 = Clock::now();
    const Result r = gasgrain({"run", scenePath(), "--out", run.string(), "--threads", "2"}, tmp_->path / "reference");
    reference_seconds_ = std::chrono::duration<double>(Clock::now() - t0).count();
    reference_rc_ = r.rc;
    reference_err_ = r.err;
    reference_hash_ = stateHashOf(r.err);
    reference_series_ = slurp(run / "series.csv");
    std::printf("[ kill     ] uninterrupted run: %.2f s wall, state hash %#018llx\n", reference_seconds_,
                static_cast<unsigned long long>(reference_hash_));
  }
  static void TearDownTestSuite() {
    delete tmp_;
    tmp_ = nullptr;
  }
  void SetUp() override {
    ASSERT_EQ(reference_rc_, 0) << reference_err_;
    ASSERT_NE(reference_hash_, 0u) << reference_err_;
  }
  static std::string scenePath() { return (tmp_->path / "kill-test.toml").string(); }

  // Starts the run in `run` and returns once it has written a checkpoint of a step >= min_step.
  static Child startAndWaitForCheckpoint(const fs::path &run, const fs::path &log_stem, int64_t min_step) {
    const Child c = spawn({"run", scenePath(), "--out", run.string(), "--threads", "2"}, log_stem);
    const auto t0 = Clock::now();
    while (std::chrono::duration<double>(Clock::now() - t0).count() < 60) {
      std::error_code ec;
      if (fs::exists(checkpointFile(run), ec)) {
        try {
          if (checkpointStep(run) >= min_step) break;
        } catch (const CheckpointError &) {
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return c;
  }

  static TempDir *tmp_;
  static int reference_rc_;
  static double reference_seconds_;
  static std::string reference_err_, reference_series_;
  static uint64_t reference_hash_;
};
TempDir *CheckpointCli::tmp_ = nullptr;
int CheckpointCli::reference_rc_ = -1;
double CheckpointCli::reference_seconds_ = 0;
std::string CheckpointCli::reference_err_, CheckpointCli::reference_series_;
uint64_t CheckpointCli::reference_hash_ = 0;

TEST_F(CheckpointCli, UninterruptedRunEndsWithACheckpointAndItsHash) {
  EXPECT_NE(reference_err_.find("completed at t = 0.015 s (step 1500)"), std::string::npos) << reference_err_;
  EXPECT_NE(reference_err_.find("checkpoint at step 1500"), std::string::npos) << reference_err_;
  EXPECT_EQ(checkpointStep(tmp_->path / "reference"), kEndStep);
}

TEST_F(CheckpointCli, KilledRunResumedEndsInTheUninterruptedState) {
  const fs::path run = tmp_->path / "killed";
  const Child c = startAndWaitForCheckpoint(run, tmp_->path / "killed", kEndStep / 4);
  ASSERT_EQ(::kill(c.pid, SIGKILL), 0);
  ASSERT_EQ(waitFor(c), 1000 + SIGKILL) << slurp(c.err);
  const int64_t at = checkpointStep(run);
  ASSERT_GT(at, 0);
  ASSERT_LT(at, kEndStep) << "the run ended before it was killed: make the kill-test scene longer";
  const Result res = gasgrain({"run", "--resume", run.string(), "--threads", "2"}, tmp_->path / "resumed");
  ASSERT_EQ(res.rc, 0) << res.err;
  EXPECT_NE(res.err.find("resuming 'kill-test' at"), std::string::npos) << res.err;
  const uint64_t h = stateHashOf(res.err);
  std::printf("[ kill     ] SIGKILL after the checkpoint at step %lld of %lld; resumed: state hash %#018llx, "
              "uninterrupted %#018llx\n",
              static_cast<long long>(at), static_cast<long long>(kEndStep), static_cast<unsigned long long>(h),
              static_cast<unsigned long long>(reference_hash_));
  EXPECT_EQ(h, reference_hash_) << res.err;
  // Outputs: series.csv byte for byte (rows after the checkpoint were cut and written again), and the
  // same snapshot and frame files.
  EXPECT_EQ(slurp(run / "series.csv"), reference_series_);
  std::map<std::string, std::string> a = filesUnder(run), b = filesUnder(tmp_->path / "reference");
  std::vector<std::string> na, nb;
  for (const auto &[k, v] : a)
    if (k.rfind("checkpoints", 0) != 0) na.push_back(k);
  for (const auto &[k, v] : b)
    if (k.rfind("checkpoints", 0) != 0) nb.push_back(k);
  EXPECT_EQ(na, nb);
  EXPECT_EQ(a["frames/frame_000003.png"], b["frames/frame_000003.png"]);
}

class StopSignal : public CheckpointCli, public ::testing::WithParamInterface<int> {};

TEST_P(StopSignal, StopsCleanlyWithACheckpointAndResumes) {
  const int sig = GetParam();
  const std::string name = sig == SIGINT ? "sigint" : "sigterm";
  const fs::path run = tmp_->path / name;
  const Child c = startAndWaitForCheckpoint(run, tmp_->path / name, kEndStep / 4);
  ASSERT_EQ(::kill(c.pid, sig), 0);
  const int rc = waitFor(c);
  const std::string err = slurp(c.err);
  ASSERT_EQ(rc, 128 + sig) << err;
  EXPECT_NE(err.find("stopped on request"), std::string::npos) << err;
  EXPECT_NE(err.find("gasgrain run --resume '" + run.string() + "'"), std::string::npos) << err;
  // The checkpoint is of the step the run stopped at, and so is the last series row.
  const Checkpoint ck = readCheckpoint(checkpointFile(run));
  ASSERT_LT(ck.step, kEndStep) << "the run ended before the signal: make the kill-test scene longer";
  EXPECT_EQ(ck.driver.series_step, ck.step);
  EXPECT_EQ(ck.driver.totals.end, RunEnd::StopRequested);
  const std::string csv = slurp(run / "series.csv");
  EXPECT_EQ(csv.size(), ck.series_bytes);
  const std::string last_row = csv.substr(csv.rfind('\n', csv.size() - 2) + 1);
  EXPECT_EQ(std::stoll(last_row.substr(last_row.find(',') + 1)), ck.step) << last_row;
  const Result res = gasgrain({"run", "--resume", run.string(), "--threads", "2", "--quiet"}, tmp_->path / (name + "_resumed"));
  ASSERT_EQ(res.rc, 0) << res.err;
  EXPECT_TRUE(res.err.empty()) << res.err;  // --quiet
  const Checkpoint end = readCheckpoint(checkpointFile(run));
  EXPECT_EQ(end.step, kEndStep);
  std::printf("[ %-8s ] stopped at step %lld (exit %d); resumed: state hash %#018llx, uninterrupted %#018llx\n",
              name.c_str(), static_cast<long long>(ck.step), rc, static_cast<unsigned long long>(end.state_hash),
              static_cast<unsigned long long>(reference_hash_));
  EXPECT_EQ(end.state_hash, reference_hash_);
}

INSTANTIATE_TEST_SUITE_P(Signals, StopSignal, ::testing::Values(SIGINT, SIGTERM),
                         [](const auto &param_info) { return std::string(param_info.param == SIGINT ? "SIGINT" : "SIGTERM"); });

// Bad checkpoints and changed run directories: exit 2, one line, nothing in the directory changes.
TEST_F(CheckpointCli, BadCheckpointIsRefusedAndNothingChanges) {
  const fs::path run = tmp_->path / "bad";
  Result r = gasgrain({"run", scenePath(), "--out", run.string(), "--until", "0.001", "--quiet"}, tmp_->path / "bad0");
  ASSERT_EQ(r.rc, 0) << r.err;
  const fs::path file = checkpointFile(run);
  const std::string good = slurp(file);
  auto refused = [&](const std::string &what, const std::vector<std::string> &extra = {}) {
    const std::map<std::string, std::string> before = filesUnder(run);
    std::vector<std::string> args = {"run", "--resume", run.string()};
    args.insert(args.end(), extra.begin(), extra.end());
    if (extra.empty()) args.insert(args.end(), {"--until", "0.002"});
    const Result res = gasgrain(args, tmp_->path / "bad1");
    EXPECT_EQ(res.rc, 2) << what << ": " << res.err;
    EXPECT_NE(res.err.find(what), std::string::npos) << res.err;
    EXPECT_EQ(std::count(res.err.begin(), res.err.end(), '\n'), 1) << res.err;
    EXPECT_TRUE(filesUnder(run) == before) << what << ": the run directory changed";
  };
  {
    std::string bad = good;
    bad[bad.size() / 2] ^= 0x01;
    std::ofstream(file, std::ios::binary | std::ios::trunc) << bad;
  }
  refused("checksum mismatch");
  std::ofstream(file, std::ios::binary | std::ios::trunc) << good.substr(0, good.size() - 100);
  refused("truncated");
  fs::remove(file);
  refused("missing");
  std::ofstream(file, std::ios::binary | std::ios::trunc) << good;
  refused("takes no SCENE", {"--set", "grains.count=5"});
  refused("the end time may not lie before it", {"--until", "0.0005"});
  const std::string scene = slurp(run / "scene.toml"), series = slurp(run / "series.csv");
  {
    std::string changed = scene;
    const std::size_t at = changed.find("restitution = 0.5");
    ASSERT_NE(at, std::string::npos) << changed;
    changed.replace(at, 17, "restitution = 0.7");
    std::ofstream(run / "scene.toml", std::ios::trunc) << changed;
  }
  refused("restitution = 0.7");
  std::ofstream(run / "scene.toml", std::ios::trunc) << scene;
  std::ofstream(run / "series.csv", std::ios::trunc) << series.substr(0, series.size() - 30);
  refused("rows were lost");
  std::ofstream(run / "series.csv", std::ios::trunc) << series;

  // The intact directory resumes and extends the run; series.csv continues without a duplicate row.
  r = gasgrain({"run", "--resume", run.string(), "--until", "0.002", "--quiet"}, tmp_->path / "bad2");
  ASSERT_EQ(r.rc, 0) << r.err;
  EXPECT_EQ(checkpointStep(run), 200);
  std::istringstream rows(slurp(run / "series.csv"));
  int64_t prev = -1, count = 0;
  for (std::string l; std::getline(rows, l);) {
    if (l.empty() || l[0] == '#' || l[0] == 't') continue;
    const int64_t s = std::stoll(l.substr(l.find(',') + 1));
    EXPECT_GT(s, prev) << l;
    prev = s;
    ++count;
  }
  EXPECT_EQ(prev, 200);
  EXPECT_EQ(count, 21);  // every 10 steps, 0 .. 200
}

// An edit of scene.toml that a resume accepts although it alters the state (a solver knob, here
// cg-lagged's refresh policy): it continues, and says that the state now differs from the
// uninterrupted run's.
TEST_F(CheckpointCli, ChangedRefreshPolicyResumesWithANote) {
  const fs::path run = tmp_->path / "policy";
  Result r = gasgrain({"run", scenePath(), "--out", run.string(), "--until", "0.001", "--quiet"}, tmp_->path / "policy0");
  ASSERT_EQ(r.rc, 0) << r.err;
  std::string scene = slurp(run / "scene.toml");
  ASSERT_NE(scene.find("solver = \"cg-lagged\""), std::string::npos) << scene;
  const std::size_t at = scene.find("refresh_iterations = 0");
  ASSERT_NE(at, std::string::npos) << scene;
  scene.replace(at, 22, "refresh_iterations = 4");
  std::ofstream(run / "scene.toml", std::ios::trunc) << scene;
  r = gasgrain({"run", "--resume", run.string(), "--until", "0.002", "--quiet"}, tmp_->path / "policy1");
  EXPECT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.err.find("note: resuming with gas.refresh_iterations 0 -> 4"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("not bit-identical"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("contacts.relaxation"), std::string::npos) << r.err;  // unchanged: not named
  EXPECT_EQ(checkpointStep(run), 200);
}

}  // namespace
}  // namespace gg
