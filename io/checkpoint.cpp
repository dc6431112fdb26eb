// Checkpoint files (format in checkpoint.hpp): a fixed sequence of fields between a header and an
// FNV-1a checksum. Encoding writes the World's arrays as they are; decoding checks the header, the
// length and the checksum before it reads a field, and every count against the bytes left.
#include "io/checkpoint.hpp"

#include <unistd.h>

#include <fmt/format.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <type_traits>

#include "core/hash.hpp"
#include "io/atomic_file.hpp"
#include "io/scene_file.hpp"

namespace gg {

namespace fs = std::filesystem;

namespace {

constexpr char kMagic[8] = {'G', 'G', 'C', 'K', 'P', 'T', '\r', '\n'};
constexpr uint32_t kEndianTag = 0x01020304u;
constexpr std::size_t kHeaderBytes = 24, kChecksumBytes = 8;

static_assert(std::is_trivially_copyable_v<Vec2> && sizeof(Vec2) == 16);

// --- writing -------------------------------------------------------------------------------------

struct Out {
  std::string buf;
  template <class T>
  void put(const T &v) {
    static_assert(std::is_trivially_copyable_v<T>);
    buf.append(reinterpret_cast<const char *>(&v), sizeof v);
  }
  template <class T>
  void array(const std::vector<T> &a) {
    static_assert(std::is_trivially_copyable_v<T>);
    put<uint64_t>(a.size());
    buf.append(reinterpret_cast<const char *>(a.data()), a.size() * sizeof(T));
  }
  void str(std::string_view s) {
    put<uint64_t>(s.size());
    buf.append(s);
  }
};

void putIncidents(Out &o, const Incidents &i) {
  o.put(i.count);
  o.put(i.first_step);
  o.put(i.last_step);
  o.put(i.first_t);
  o.put(i.last_t);
}

void putRelax(Out &o, const RelaxationControl &r) {
  for (int32_t v : {r.level, r.moves, r.level_lo, r.level_hi, r.prev_sweeps, r.probe_dir, r.probe_sweeps, r.capped_in_row})
    o.put(v);
  for (int k = 0; k < 2; ++k) {
    o.put(r.log_ratio_sum[k]);
    o.put<int32_t>(r.probes[k]);
  }
}

void putDriver(Out &o, const DriverState &d) {
  o.put<uint64_t>(d.snapshots.size());
  for (const SnapshotRecord &r : d.snapshots) {
    o.str(r.file);
    o.put(r.t);
    o.put(r.step);
    o.put<uint64_t>(r.n_grains);
    o.put<uint8_t>(r.has_fields);
    o.put<int32_t>(r.grid.nx);
    o.put<int32_t>(r.grid.ny);
    o.put(r.grid.l);
    o.put(r.grid.width);
    o.put(r.grid.height);
  }
  o.put<int32_t>(d.frames);
  o.put(d.series_step);
  o.put(d.snapshot_step);
  o.put(d.frame_step);
  o.put<uint64_t>(d.series_rows);
  o.put(d.gas_mass0);
  const RunSummary &s = d.totals;
  o.put<int32_t>(static_cast<int32_t>(s.end));
  o.put(s.steps);
  o.put(s.final_step);
  o.put(s.final_t);
  o.put(s.wall_seconds);
  o.array(std::vector<double>(s.stage_seconds.begin(), s.stage_seconds.end()));
  putIncidents(o, s.sweep_cap);
  putIncidents(o, s.pressure_failure);
  o.put<uint64_t>(s.series_rows);
  o.put<uint64_t>(s.snapshots);
  o.put<uint64_t>(s.frames);
  o.str(s.stop_reason);
}

// --- reading -------------------------------------------------------------------------------------

struct In {
  std::string_view b;
  std::size_t at = 0;
  const std::string &origin;
  [[noreturn]] void fail(const std::string &what) const {
    throw CheckpointError(fmt::format("{}: malformed checkpoint: {} at payload byte {}", origin, what, at));
  }
  void need(std::size_t n, const char *what) const {
    if (n > b.size() - at) fail(fmt::format("{} needs {} bytes, {} left", what, n, b.size() - at));
  }
  template <class T>
  T get(const char *what) {
    static_assert(std::is_trivially_copyable_v<T>);
    need(sizeof(T), what);
    T v;
    std::memcpy(&v, b.data() + at, sizeof v);
    at += sizeof v;
    return v;
  }
  template <class T>
  std::vector<T> array(const char *what) {
    const uint64_t n = get<uint64_t>(what);
    if (n > (b.size() - at) / sizeof(T)) fail(fmt::format("{} claims {} entries", what, n));
    std::vector<T> a(static_cast<std::size_t>(n));
    if (n) std::memcpy(a.data(), b.data() + at, a.size() * sizeof(T));
    at += a.size() * sizeof(T);
    return a;
  }
  std::string str(const char *what) {
    const uint64_t n = get<uint64_t>(what);
    if (n > b.size() - at) fail(fmt::format("{} claims {} bytes", what, n));
    std::string s(b.substr(at, static_cast<std::size_t>(n)));
    at += s.size();
    return s;
  }
  bool flag(const char *what) {
    const auto v = get<uint8_t>(what);
    if (v > 1) fail(fmt::format("{} = {} is not a flag", what, v));
    return v == 1;
  }
};

// Version 3 (commit 3dc071a) had no count of capped solves in a row: it starts from 0.
RelaxationControl getRelax(In &in, uint32_t version) {
  RelaxationControl r;
  for (int *v : {&r.level, &r.moves, &r.level_lo, &r.level_hi, &r.prev_sweeps, &r.probe_dir, &r.probe_sweeps})
    *v = in.get<int32_t>("relaxation control");
  if (version >= 4) r.capped_in_row = in.get<int32_t>("relaxation control");
  for (int k = 0; k < 2; ++k) {
    r.log_ratio_sum[k] = in.get<double>("relaxation control log ratio");
    r.probes[k] = in.get<int32_t>("relaxation control probes");
  }
  if (r.level < r.level_lo || r.level > r.level_hi || r.level_lo < -64 || r.level_hi > 64 || r.moves < 0 ||
      r.probe_dir < -1 || r.probe_dir > 1 || r.capped_in_row < 0 || r.probes[0] < 0 || r.probes[1] < 0 ||
      r.probes[0] >= RelaxationControl::kProbes || r.probes[1] >= RelaxationControl::kProbes)
    in.fail("a relaxation controller state out of range");
  return r;
}

Incidents getIncidents(In &in) {
  Incidents i;
  i.count = in.get<int64_t>("incidents.count");
  i.first_step = in.get<int64_t>("incidents.first_step");
  i.last_step = in.get<int64_t>("incidents.last_step");
  i.first_t = in.get<double>("incidents.first_t");
  i.last_t = in.get<double>("incidents.last_t");
  return i;
}

DriverState getDriver(In &in) {
  DriverState d;
  const uint64_t n = in.get<uint64_t>("snapshot count");
  if (n > in.b.size()) in.fail(fmt::format("snapshot count {}", n));
  for (uint64_t k = 0; k < n; ++k) {
    SnapshotRecord r;
    r.file = in.str("snapshot file");
    r.t = in.get<double>("snapshot t");
    r.step = in.get<int64_t>("snapshot step");
    r.n_grains = static_cast<std::size_t>(in.get<uint64_t>("snapshot n_grains"));
    r.has_fields = in.flag("snapshot has_fields");
    r.grid.nx = in.get<int32_t>("snapshot grid nx");
    r.grid.ny = in.get<int32_t>("snapshot grid ny");
    r.grid.l = in.get<double>("snapshot grid l");
    r.grid.width = in.get<double>("snapshot grid width");
    r.grid.height = in.get<double>("snapshot grid height");
    d.snapshots.push_back(std::move(r));
  }
  d.frames = in.get<int32_t>("frames");
  d.series_step = in.get<int64_t>("series_step");
  d.snapshot_step = in.get<int64_t>("snapshot_step");
  d.frame_step = in.get<int64_t>("frame_step");
  d.series_rows = static_cast<std::size_t>(in.get<uint64_t>("series_rows"));
  d.gas_mass0 = in.get<double>("gas_mass0");
  RunSummary &s = d.totals;
  const int32_t end = in.get<int32_t>("run end");
  if (end < 0 || end > static_cast<int32_t>(RunEnd::StopRequested)) in.fail(fmt::format("run end {}", end));
  s.end = static_cast<RunEnd>(end);
  s.steps = in.get<int64_t>("steps");
  s.final_step = in.get<int64_t>("final_step");
  s.final_t = in.get<double>("final_t");
  s.wall_seconds = in.get<double>("wall_seconds");
  const std::vector<double> stages = in.array<double>("stage_seconds");
  if (stages.size() != s.stage_seconds.size())
    in.fail(fmt::format("{} stage times for {} stages", stages.size(), s.stage_seconds.size()));
  std::copy(stages.begin(), stages.end(), s.stage_seconds.begin());
  s.sweep_cap = getIncidents(in);
  s.pressure_failure = getIncidents(in);
  s.series_rows = static_cast<std::size_t>(in.get<uint64_t>("summary series_rows"));
  s.snapshots = static_cast<std::size_t>(in.get<uint64_t>("summary snapshots"));
  s.frames = static_cast<std::size_t>(in.get<uint64_t>("summary frames"));
  s.stop_reason = in.str("stop_reason");
  return d;
}



// The first line where two scene texts differ, with its [section], for error messages.
std::string firstDifference(const std::string &a, const std::string &b) {
  std::istringstream ia(a), ib(b);
  std::string la, lb, section;
  while (true) {
    const bool ga = static_cast<bool>(std::getline(ia, la)), gb = static_cast<bool>(std::getline(ib, lb));
    if (!ga && !gb) return "?";
    if (!ga) la = "(nothing)";
    if (!gb) lb = "(nothing)";
    if (la != lb)
      return fmt::format("{}the run directory's scene has `{}`, the checkpoint's `{}`",
                         section.empty() ? "" : "in [" + section + "] ", la, lb);
    if (!la.empty() && la.front() == '[' && la.back() == ']') section = la.substr(1, la.size() - 2);
  }
}

}  // namespace

fs::path checkpointFile(const fs::path &run_dir) { return run_dir / "checkpoints" / "checkpoint.bin"; }
fs::path checkpointPrevFile(const fs::path &run_dir) { return run_dir / "checkpoints" / "checkpoint.prev"; }

std::string encodeCheckpoint(const World &w, const DriverState &driver, uint64_t series_bytes) {
  Out o;
  o.buf.append(kMagic, sizeof kMagic);
  o.put(kCheckpointFormatVersion);
  o.put(kEndianTag);
  o.put<uint64_t>(0);  // payload length, filled in below
  o.str(sceneToToml(w.scene));
  o.put(w.t);
  o.put(w.step);
  o.put<uint64_t>(w.rained);
  o.put(w.d_max);
  o.put(w.d_mean);
  const Grains &g = w.grains;
  o.put(g.density);
  o.array(g.x);
  o.array(g.v);
  o.array(g.radius);
  o.array(g.inv_mass);
  o.array(g.label);
  o.array(g.id);
  o.array(w.contacts.warm.start);
  o.array(w.contacts.warm.partner);
  o.array(w.contacts.warm.p);
  putRelax(o, w.contacts.relax);
  o.put<uint8_t>(w.gas != nullptr);
  if (w.gas) {
    o.put<int32_t>(w.gas->grid().nx);
    o.put<int32_t>(w.gas->grid().ny);
    const std::span<const double> p = w.gas->pressure();
    o.array(std::vector<double>(p.begin(), p.end()));
    const GasRestartState gs = w.gas->restartState();
    o.put(gs.diameter);
    o.put(gs.diameter_count);
    o.array(gs.analysis_values);
    o.put(gs.solver_solves);
    o.array(gs.factor_values);
    o.array(gs.p_prev1);
    o.array(gs.p_prev2);
    o.array(gs.phi_prev);
  }
  putDriver(o, driver);
  o.put(series_bytes);
  o.put(stateHash(w));
  const uint64_t payload = o.buf.size() - kHeaderBytes;
  std::memcpy(o.buf.data() + 16, &payload, sizeof payload);
  o.put(fnv1a(o.buf));
  return std::move(o.buf);
}

Checkpoint decodeCheckpoint(std::string_view bytes, const std::string &origin) {
  auto refuse = [&](const std::string &what) { throw CheckpointError(fmt::format("{}: {}", origin, what)); };
  if (bytes.size() < sizeof kMagic || std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0)
    refuse(bytes.size() < sizeof kMagic ? fmt::format("truncated: {} bytes, not even a header", bytes.size())
                                        : "not a gasgrain checkpoint (wrong magic bytes)");
  if (bytes.size() < kHeaderBytes + kChecksumBytes)
    refuse(fmt::format("truncated: {} bytes, shorter than header and checksum", bytes.size()));
  uint32_t version, tag;
  uint64_t payload;
  std::memcpy(&version, bytes.data() + 8, 4);
  std::memcpy(&tag, bytes.data() + 12, 4);
  std::memcpy(&payload, bytes.data() + 16, 8);
  if (tag != kEndianTag) refuse("written on a machine of another byte order, or corrupt (endian tag)");
  if (version < kOldestCheckpointFormatVersion || version > kCheckpointFormatVersion)
    refuse(fmt::format("format version {}, this gasgrain reads versions {} to {}", version,
                       kOldestCheckpointFormatVersion, kCheckpointFormatVersion));
  const uint64_t expected = kHeaderBytes + payload + kChecksumBytes;
  if (payload > bytes.size() || bytes.size() != expected)
    refuse(fmt::format("{}: {} bytes, the header says {}", bytes.size() < expected ? "truncated" : "wrong length",
                       bytes.size(), expected));
  uint64_t stored;
  std::memcpy(&stored, bytes.data() + bytes.size() - kChecksumBytes, 8);
  const uint64_t actual = fnv1a(bytes.substr(0, bytes.size() - kChecksumBytes));
  if (stored != actual)
    refuse(fmt::format("checksum mismatch (stored {:#018x}, computed {:#018x}): the file is corrupt", stored, actual));

  In in{bytes.substr(kHeaderBytes, static_cast<std::size_t>(payload)), 0, origin};
  Checkpoint c;
  c.scene_toml = in.str("scene");
  c.t = in.get<double>("t");
  c.step = in.get<int64_t>("step");
  c.rained = in.get<uint64_t>("rained");
  c.d_max = in.get<double>("d_max");
  c.d_mean = in.get<double>("d_mean");
  Grains &g = c.grains;
  g.density = in.get<double>("density");
  g.x = in.array<Vec2>("x");
  g.v = in.array<Vec2>("v");
  g.radius = in.array<double>("radius");
  g.inv_mass = in.array<double>("inv_mass");
  g.label = in.array<int32_t>("label");
  g.id = in.array<uint32_t>("id");
  const std::size_t n = g.x.size();
  if (g.v.size() != n || g.radius.size() != n || g.inv_mass.size() != n || g.label.size() != n || g.id.size() != n)
    in.fail("grain arrays of different lengths");
  c.warm.start = in.array<uint32_t>("warm.start");
  c.warm.partner = in.array<int32_t>("warm.partner");
  c.warm.p = in.array<double>("warm.p");
  if (c.warm.partner.size() != c.warm.p.size() ||
      (!c.warm.start.empty() && (c.warm.start.size() != n + 1 || c.warm.start.back() != c.warm.p.size())))
    in.fail("warm start arrays that do not fit the grains");
  for (int32_t j : c.warm.partner)
    if (j >= static_cast<int32_t>(n) || j < kWallTop) in.fail(fmt::format("warm start partner {}", j));
  if (version >= 3) c.relax = getRelax(in, version);
  c.has_gas = in.flag("gas");
  if (c.has_gas) {
    c.gas_nx = in.get<int32_t>("gas nx");
    c.gas_ny = in.get<int32_t>("gas ny");
    c.pressure = in.array<double>("pressure");
    if (c.gas_nx < 1 || c.gas_ny < 1 ||
        c.pressure.size() != static_cast<std::size_t>(c.gas_nx) * static_cast<std::size_t>(c.gas_ny))
      in.fail("a pressure field that does not fit its grid");
    c.gas.diameter = in.get<double>("gas diameter");
    c.gas.diameter_count = in.get<uint64_t>("gas diameter_count");
    c.gas.analysis_values = in.array<double>("gas analysis values");
    c.gas.solver_solves = in.get<int64_t>("gas solver solves");
    c.gas.factor_values = in.array<double>("gas factor values");
    c.gas.p_prev1 = in.array<double>("gas previous pressure 1");
    c.gas.p_prev2 = in.array<double>("gas previous pressure 2");
    if (version >= 5) c.gas.phi_prev = in.array<double>("gas previous capacity");
  }
  c.driver = getDriver(in);
  c.series_bytes = in.get<uint64_t>("series_bytes");
  c.state_hash = in.get<uint64_t>("state hash");
  if (in.at != in.b.size()) in.fail(fmt::format("{} bytes after the last field", in.b.size() - in.at));
  return c;
}

void writeCheckpoint(const fs::path &file, const fs::path &prev, const World &w, const DriverState &driver,
                     uint64_t series_bytes) {
  const std::string bytes = encodeCheckpoint(w, driver, series_bytes);
  fs::create_directories(file.parent_path());
  if (fs::exists(file)) {
    // prev becomes the old checkpoint before the new one replaces it: link to a temporary name,
    // then rename over prev (both atomic), so a complete checkpoint exists at every moment.
    fs::path tmp = prev;
    tmp += ".tmp." + std::to_string(::getpid());  // the writeAtomically convention: removeAtomicLeftovers finds it
    std::error_code ec;
    fs::remove(tmp, ec);
    fs::create_hard_link(file, tmp, ec);
    if (ec) fs::copy_file(file, tmp, fs::copy_options::overwrite_existing);
    fs::rename(tmp, prev);
  }
  writeTextAtomically(file, bytes);
}

Checkpoint readCheckpoint(const fs::path &file) {
  std::ifstream f(file, std::ios::binary);
  if (!f) throw CheckpointError(fmt::format("{}: cannot open: {}", file.string(), std::strerror(errno)));
  std::ostringstream s;
  s << f.rdbuf();
  if (f.bad()) throw CheckpointError(fmt::format("{}: read error", file.string()));
  return decodeCheckpoint(s.str(), file.string());
}

namespace {
Scene storedScene(const Checkpoint &c) {
  try {
    return parseScene(c.scene_toml, "the checkpoint's scene");
  } catch (const SceneError &e) {
    throw CheckpointError(fmt::format("the checkpoint's scene does not parse: {}", e.what()));
  }
}

bool isGaussSeidel(ContactSolverKind k) { return contactSolverInfo(k).gauss_seidel; }
}  // namespace

void checkSceneMatches(const Scene &scene, const Checkpoint &c) {
  Scene stored = storedScene(c);
  stored.time.end = scene.time.end;
  stored.output.checkpoint_interval = scene.output.checkpoint_interval;
  stored.output.progress_interval = scene.output.progress_interval;
  stored.gas.lag = scene.gas.lag;
  stored.gas.refresh_iterations = scene.gas.refresh_iterations;
  stored.gas.parallel_solve = scene.gas.parallel_solve;
  stored.contacts.relaxation = scene.contacts.relaxation;
  stored.contacts.adaptive_relaxation = scene.contacts.adaptive_relaxation;
  stored.contacts.active_set = scene.contacts.active_set;
  // A Gauss-Seidel solver's state is the warm start alone: any of them continues another's run.
  if (isGaussSeidel(stored.contacts.solver) && isGaussSeidel(scene.contacts.solver)) {
    stored.contacts.solver = scene.contacts.solver;
    stored.contacts.bands = scene.contacts.bands;
    stored.contacts.max_colours = scene.contacts.max_colours;
  }
  const std::string a = sceneToToml(scene), b = sceneToToml(stored);
  if (a != b)
    throw CheckpointError("the scene differs from the one the checkpoint was made with (only time.end, "
                          "output.checkpoint_interval, output.progress_interval, gas.lag, "
                          "gas.refresh_iterations, gas.parallel_solve, contacts.relaxation, contacts.adaptive_relaxation, contacts.active_set and, among the Gauss-Seidel "
                          "solvers, contacts.solver, contacts.bands and contacts.max_colours may change on a resume): " +
                          firstDifference(a, b));
}

std::string resumeChanges(const Scene &scene, const Checkpoint &c) {
  const Scene stored = storedScene(c);
  std::string out;
  auto note = [&](const char *key, auto was, auto now) {
    if (was != now) out += fmt::format("{}{} {} -> {}", out.empty() ? "" : ", ", key, was, now);
  };
  note("contacts.relaxation", stored.contacts.relaxation, scene.contacts.relaxation);
  note("contacts.adaptive_relaxation", stored.contacts.adaptive_relaxation, scene.contacts.adaptive_relaxation);
  note("contacts.active_set", stored.contacts.active_set, scene.contacts.active_set);
  note("contacts.solver", contactSolverName(stored.contacts.solver), contactSolverName(scene.contacts.solver));
  note("contacts.bands", stored.contacts.bands, scene.contacts.bands);
  note("contacts.max_colours", stored.contacts.max_colours, scene.contacts.max_colours);
  if (scene.gas.enabled && scene.gas.solver == PressureSolverKind::CgLagged) {
    note("gas.lag", stored.gas.lag, scene.gas.lag);
    note("gas.refresh_iterations", stored.gas.refresh_iterations, scene.gas.refresh_iterations);
  }
  if (scene.gas.enabled && !scene.gas.supernodal &&
      (scene.gas.solver == PressureSolverKind::CgLagged || scene.gas.solver == PressureSolverKind::Cholmod))
    note("gas.parallel_solve", stored.gas.parallel_solve, scene.gas.parallel_solve);
  return out;
}

std::string resumeNote(const Scene &scene, const Checkpoint &c) {
  const std::string changed = resumeChanges(scene, c);
  return changed.empty() ? changed
                         : "resuming with " + changed +
                               ": the state differs from the uninterrupted run's within the solver tolerances (not "
                               "bit-identical)";
}

std::string stateMismatch(const World &w, const Checkpoint &c) {
  if ((w.gas != nullptr) != c.has_gas) return "the checkpoint's gas state does not fit the scene";
  if (w.gas) {
    const GasGrid &g = w.gas->grid();
    if (g.nx != c.gas_nx || g.ny != c.gas_ny)
      return fmt::format("the checkpoint's pressure grid is {} x {}, the scene's {} x {}", c.gas_nx, c.gas_ny, g.nx,
                         g.ny);
  }
  return {};
}

void restoreState(World &w, const Checkpoint &c) {
  if (const std::string why = stateMismatch(w, c); !why.empty()) throw CheckpointError(why);
  w.grains = c.grains;
  w.t = c.t;
  w.step = c.step;
  w.rained = static_cast<std::size_t>(c.rained);
  w.d_max = c.d_max;
  w.d_mean = c.d_mean;
  w.contacts.warm = c.warm;
  w.contacts.relax = c.relax;
  if (w.gas) {
    std::span<double> p = w.gas->pressureMutable();
    std::copy(c.pressure.begin(), c.pressure.end(), p.begin());
    try {
      w.gas->restore(c.gas, w.grains);
    } catch (const std::runtime_error &e) {
      throw CheckpointError(e.what());
    }
  }
  const uint64_t h = stateHash(w);
  if (h != c.state_hash)
    throw CheckpointError(fmt::format("the restored state hash {:#018x} is not the checkpoint's {:#018x}", h,
                                      c.state_hash));
}

World restoreWorld(const Scene &scene, const Checkpoint &c) {
  checkSceneMatches(scene, c);
  // An empty World of the scene (pipeline, solvers, grid), then the stored state in place of the
  // scene's initial grains: they would be generated (or a packing read) only to be replaced.
  World w = makeWorld(scene, Grains{});
  restoreState(w, c);
  return w;
}

void checkRunOutputs(const fs::path &run_dir, const Checkpoint &c) {
  const fs::path series = run_dir / "series.csv";
  std::error_code ec;
  const uintmax_t size = fs::file_size(series, ec);
  if (ec)
    throw CheckpointError(fmt::format("{}: {}; the checkpoint needs its first {} bytes", series.string(), ec.message(),
                                      c.series_bytes));
  if (size < c.series_bytes)
    throw CheckpointError(fmt::format("{} has {} bytes, fewer than the {} it had at the checkpoint: rows were lost",
                                      series.string(), size, c.series_bytes));
  if (c.series_bytes > 0) {
    std::ifstream f(series, std::ios::binary);
    f.seekg(static_cast<std::streamoff>(c.series_bytes - 1));
    char last = 0;
    if (!f.get(last) || last != '\n')
      throw CheckpointError(fmt::format("{}: no complete row ends at byte {}, where the checkpoint's last row ended",
                                        series.string(), c.series_bytes));
  }
}

}  // namespace gg
