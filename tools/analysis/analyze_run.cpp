// The analysis pipeline of one run directory: read each snapshot once, reduce it to spectra, interface
// and profiles, then fit growth rates and write every output (docs/ANALYSIS.md lists them).
#include "tools/analysis/analyze_run.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <numeric>
#include <ostream>
#include <stdexcept>

#include <fmt/format.h>

#include "tools/analysis/grid.hpp"
#include "tools/analysis/growth.hpp"
#include "tools/analysis/interface_tracking.hpp"
#include "tools/analysis/snapshot_io.hpp"

#ifndef GASGRAIN_PLOTS_SOURCE_DIR
#define GASGRAIN_PLOTS_SOURCE_DIR ""
#endif

namespace gg::analysis {
namespace fs = std::filesystem;
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kMm = 1e3;     // m -> mm
constexpr double kKpa = 1e-3;   // Pa -> kPa

// Shortest representation that reads back exactly.
std::string num(double v) { return std::isfinite(v) ? fmt::format("{}", v) : "nan"; }
std::string jnum(double v) { return std::isfinite(v) ? fmt::format("{}", v) : "null"; }
std::string jstr(const std::string &s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    o += c;
  }
  return o + "\"";
}

// A CSV output: '#' comment lines (what it is, units), one header row, then rows.
class CsvOut {
 public:
  CsvOut(const fs::path &dir, const std::string &name, std::vector<std::string> &files,
         const std::vector<std::string> &comments, const std::string &header)
      : path_(dir / name), out_(path_) {
    if (!out_) throw std::runtime_error(fmt::format("{}: cannot write", path_.string()));
    for (const auto &c : comments) out_ << "# " << c << '\n';
    out_ << header << '\n';
    files.push_back(name);
  }
  template <class... Args>
  void row(fmt::format_string<Args...> f, Args &&...args) {
    out_ << fmt::format(f, std::forward<Args>(args)...) << '\n';
  }

 private:
  fs::path path_;
  std::ofstream out_;
};

double medianSpacing(const std::vector<double> &t) {
  std::vector<double> d;
  for (std::size_t s = 1; s < t.size(); ++s)
    if (t[s] > t[s - 1]) d.push_back(t[s] - t[s - 1]);
  if (d.empty()) return 0.0;
  std::nth_element(d.begin(), d.begin() + std::ptrdiff_t(d.size() / 2), d.end());
  return d[d.size() / 2];
}

// Index of the snapshot nearest to `want`, or -1 when none lies within the tolerance: half the median
// snapshot spacing `half_spacing`, but never more than max(25 % of `want`, 0.5 ms), so that a sparse
// run does not stand in a t = 0.05 s snapshot for a requested 0.02 s.
int nearestSnapshot(const std::vector<double> &t, double want, double half_spacing) {
  const double tol = std::min(half_spacing, std::max(0.25 * std::abs(want), 0.5e-3));
  int best = -1;
  double best_d = std::numeric_limits<double>::infinity();
  for (std::size_t s = 0; s < t.size(); ++s) {
    const double d = std::abs(t[s] - want);
    if (d < best_d) {
      best_d = d;
      best = int(s);
    }
  }
  return best_d <= tol ? best : -1;
}

// A chosen snapshot for a profile or a picture: which set it belongs to and the time asked for.
struct Pick {
  std::string set;
  double t_requested = 0;
  int index = -1;
};

// Adds the snapshots nearest to the wanted times; returns the wanted times that have none close enough.
std::vector<double> addPicks(std::vector<Pick> &picks, const std::string &set, const std::vector<double> &want,
                             const std::vector<double> &t, double tol) {
  std::vector<double> missed;
  for (double w : want) {
    const int s = nearestSnapshot(t, w, tol);
    if (s < 0) {
      missed.push_back(w);
      continue;
    }
    const bool dup = std::any_of(picks.begin(), picks.end(),
                                 [&](const Pick &p) { return p.set == set && p.index == s; });
    if (!dup) picks.push_back({set, w, s});
  }
  return missed;
}

std::vector<double> evenlySpaced(double a, double b, int n) {
  std::vector<double> v;
  for (int i = 0; i < n; ++i) v.push_back(n == 1 ? a : a + (b - a) * i / (n - 1));
  return v;
}

int countSet(const std::vector<Pick> &picks, const std::string &set) {
  return int(std::count_if(picks.begin(), picks.end(), [&](const Pick &p) { return p.set == set; }));
}

// Everything kept from one snapshot.
struct SnapReduced {
  double t = 0;
  int64_t step = 0;
  std::size_t n_grains = 0;
  RowSpectrum bulk;
  SpectralMoments bulk_moments, interface_moments;
  InterfaceProfile interface;
  std::vector<double> a_interface;  // (m)
  double k_max_interface = kNaN;    // (cm^-1)
  CapThickness cap;
  double mean_vy = kNaN;            // (m/s)
  double p_bottom = kNaN;           // bottom-row mean of p (Pa), when fields exist
  std::vector<double> rho2_profile, p_profile;  // width averages per row
};

struct Stats {
  double mean = kNaN, stddev = kNaN;
  int count = 0;
};
Stats stats(const std::vector<double> &v) {
  Stats s;
  double sum = 0;
  for (double x : v)
    if (std::isfinite(x)) {
      sum += x;
      ++s.count;
    }
  if (s.count == 0) return s;
  s.mean = sum / s.count;
  double ss = 0;
  for (double x : v)
    if (std::isfinite(x)) ss += (x - s.mean) * (x - s.mean);
  s.stddev = s.count > 1 ? std::sqrt(ss / (s.count - 1)) : 0.0;
  return s;
}

void writeGrainsF32(const fs::path &file, const GrainsData &g) {
  std::vector<float> buf;
  buf.reserve(g.size() * 4);
  for (std::size_t i = 0; i < g.size(); ++i) {
    buf.push_back(float(g.x[i] * kMm));
    buf.push_back(float(g.y[i] * kMm));
    buf.push_back(float(g.r[i] * kMm));
    buf.push_back(float(g.label[i]));
  }
  std::ofstream out(file, std::ios::binary);
  if (!out) throw std::runtime_error(fmt::format("{}: cannot write", file.string()));
  out.write(reinterpret_cast<const char *>(buf.data()), std::streamsize(buf.size() * sizeof(float)));
}

}  // namespace

AnalyzeResult analyzeRun(const AnalyzeOptions &opt) {
  auto log = [&](const std::string &s) {
    if (opt.log) *opt.log << "analyze: " << s << '\n' << std::flush;
  };
  if (!(opt.threshold > 0)) throw std::invalid_argument(fmt::format("--threshold {}: must be > 0", opt.threshold));
  if (!(opt.window_t1 > opt.window_t0))
    throw std::invalid_argument(fmt::format("--window {} {}: need T0 < T1", opt.window_t0, opt.window_t1));
  if (opt.box < 1 || opt.modes < 1) throw std::invalid_argument("--box and --modes must be >= 1");
  if (opt.plateau && !(opt.plateau->second > opt.plateau->first))
    throw std::invalid_argument(fmt::format("--plateau {} {}: need T0 < T1", opt.plateau->first, opt.plateau->second));

  AnalyzeResult res;
  res.out_dir = opt.out_dir.empty() ? opt.run_dir / "analysis" : opt.out_dir;
  const fs::path &out = res.out_dir;

  const auto headers = listSnapshots(opt.run_dir);
  if (headers.empty())
    throw std::invalid_argument(fmt::format("{}: no snapshots (expected snapshots/snap_NNNNNN.h5)",
                                         opt.run_dir.string()));
  fs::create_directories(out);
  const SceneInfo scene = readSceneInfo(opt.run_dir / "scene.toml");
  std::vector<double> times;
  for (const auto &h : headers) times.push_back(h.t);
  const double t_first = times.front(), t_last = times.back();
  const double tol = std::max(0.5 * medianSpacing(times), 1e-9);
  log(fmt::format("{} snapshots, t = {} ... {} s", headers.size(), t_first, t_last));

  // ---- The analysis grid: the run's own /fields grid, else bin the grains on one of our choosing.
  Grid grid;
  std::string grid_source;
  {
    const Snapshot first = readSnapshot(headers.front().path, true);
    if (first.fields.present) {
      grid = gridOfFields(first.fields);
      grid_source = "fields";
    } else {
      double w = scene.width, h = scene.height;
      if (!(w > 0) || !(h > 0)) {  // no scene.toml: the snapshot's cell attributes
        w = first.cell_width;
        h = first.cell_height;
      }
      if (!(w > 0) || !(h > 0)) {  // neither: the grains' extent
        w = h = 0;
        for (std::size_t i = 0; i < first.grains.size(); ++i) {
          w = std::max(w, first.grains.x[i] + first.grains.r[i]);
          h = std::max(h, first.grains.y[i] + first.grains.r[i]);
        }
        log("no cell size in scene.toml or the snapshot: using the grains' extent");
      }
      int nx = opt.dry_nodes > 0 ? opt.dry_nodes : scene.nodes_across;
      if (nx <= 1) {
        double mean_d = 0;
        for (double r : first.grains.r) mean_d += 2 * r;
        mean_d = first.grains.size() ? mean_d / double(first.grains.size()) : w / 40;
        nx = std::max(2, int(std::lround(w / (2.5 * mean_d))));
      }
      grid = makeGrid(w, h, nx);
      grid_source = "binned grains";
    }
  }
  log(fmt::format("grid {} x {}, l = {:.4g} mm ({})", grid.nx, grid.ny, grid.l * kMm, grid_source));

  // ---- Which snapshots give profiles and pictures.
  std::vector<Pick> profile_picks, strip_picks;
  if (!opt.profile_times.empty()) {
    for (double w : addPicks(profile_picks, "user", opt.profile_times, times, tol))
      log(fmt::format("warning: no snapshot near profile time {} s", w));
  } else {
    addPicks(profile_picks, "initial", {0.0, 0.8e-3, 1.6e-3, 2.4e-3}, times, tol);  // Fig. 8a
    addPicks(profile_picks, "evolved", {0.0, 0.06, 0.12, 0.18, 0.24, 0.30}, times, tol);  // Figs. 8b, 9
    if (countSet(profile_picks, "evolved") < 3) {
      std::erase_if(profile_picks, [](const Pick &p) { return p.set == "evolved"; });
      addPicks(profile_picks, "evolved", evenlySpaced(t_first, t_last, 6), times, tol);
    }
  }
  if (!opt.strip_times.empty()) {
    for (double w : addPicks(strip_picks, "strip", opt.strip_times, times, tol))
      log(fmt::format("warning: no snapshot near strip time {} s", w));
  } else {
    addPicks(strip_picks, "strip", {0.0, 0.09, 0.19, 0.28, 0.38, 0.47, 0.56, 0.66}, times, tol);  // Fig. 5
    if (countSet(strip_picks, "strip") < 4) {
      strip_picks.clear();
      addPicks(strip_picks, "strip", evenlySpaced(t_first, t_last, 8), times, tol);
    }
    addPicks(strip_picks, "closeup", {0.02, 0.04, 0.06}, times, tol);  // Fig. 6
    addPicks(strip_picks, "restitution", {0.125, 0.25}, times, tol);   // Fig. 20
  }
  if (opt.export_grains && !strip_picks.empty()) fs::create_directories(out / "grains");

  // ---- One pass over the snapshots.
  DftCache dft;
  std::vector<SnapReduced> red(headers.size());
  for (std::size_t s = 0; s < headers.size(); ++s) {
    const Snapshot snap = readSnapshot(headers[s].path, true);
    SnapReduced &r = red[s];
    r.t = snap.t;
    r.step = snap.step;
    r.n_grains = snap.grains.size();
    Field2D rho2;
    const Field2D *p = nullptr;
    if (snap.fields.present) {
      if (snap.fields.rho2.nx != grid.nx || snap.fields.rho2.ny != grid.ny)
        throw std::runtime_error(fmt::format("{}: /fields grid {}x{} differs from the first snapshot's {}x{}",
                                             snap.path.string(), snap.fields.rho2.nx, snap.fields.rho2.ny,
                                             grid.nx, grid.ny));
      rho2 = snap.fields.rho2;
      if (!snap.fields.p.empty()) p = &snap.fields.p;
    } else {
      rho2 = binSolidFraction(snap.grains, grid);
    }
    r.bulk = rowAveragedSpectrum(dft, rho2, grid.width, opt.rows);
    r.bulk_moments = spectralMoments(r.bulk.k, r.bulk.power);
    r.interface = findInterface(rho2, grid.y, opt.threshold);
    r.a_interface = interfaceSpectrum(dft, r.interface.h);
    std::vector<double> pow_if(r.a_interface.size());
    for (std::size_t n = 0; n < pow_if.size(); ++n) pow_if[n] = r.a_interface[n] * r.a_interface[n];
    r.interface_moments = spectralMoments(r.bulk.k, pow_if);
    if (!pow_if.empty()) {
      const auto it = std::max_element(pow_if.begin(), pow_if.end());
      if (*it > 0) r.k_max_interface = r.bulk.k[std::size_t(it - pow_if.begin())];
    }
    r.cap = thinnestCap(r.interface);
    if (snap.grains.size()) {
      double sum = 0;
      for (double v : snap.grains.vy) sum += v;
      r.mean_vy = sum / double(snap.grains.size());
    }
    const bool want_profile = std::any_of(profile_picks.begin(), profile_picks.end(),
                                          [&](const Pick &pk) { return pk.index == int(s); });
    if (p) {
      const auto pm = rowMeans(*p);
      r.p_bottom = pm.front();
      if (want_profile) r.p_profile = pm;
    }
    if (want_profile) r.rho2_profile = rowMeans(rho2);
    if (opt.export_grains &&
        std::any_of(strip_picks.begin(), strip_picks.end(), [&](const Pick &pk) { return pk.index == int(s); }))
      writeGrainsF32(out / "grains" / fmt::format("grains_{:06d}.f32", s), snap.grains);
    if (opt.log && (s + 1 == headers.size() || (s + 1) % 10 == 0))
      log(fmt::format("{}/{} snapshots (t = {:.4g} s)", s + 1, headers.size(), snap.t));
  }
  res.snapshots = int(headers.size());
  const std::vector<double> &k = red.front().bulk.k;
  const int n_modes = int(k.size());

  // ---- Breakthrough and the <k> plateau.
  std::vector<double> min_cap;
  for (const auto &r : red) min_cap.push_back(r.cap.min_cap);
  const double depth = opt.breakthrough_depth * grid.l;
  int bt_index = -1;
  double t_break = breakthroughTime(times, min_cap, depth, &bt_index);
  // Defined only for a run that starts with dense material above a dilute region in every column.
  const bool bt_defined = !min_cap.empty() && min_cap.front() > depth;
  if (!bt_defined) {
    t_break = kNaN;
    bt_index = -1;
    log("breakthrough undefined: the first snapshot has no dense cap above a dilute region in some column");
  }
  res.breakthrough_t = t_break;
  double pl0, pl1;
  std::string plateau_how;
  if (opt.plateau) {
    pl0 = opt.plateau->first;
    pl1 = opt.plateau->second;
    plateau_how = "mean and sample std of <k> over the snapshots in the window given by --plateau";
  } else if (std::isfinite(t_break)) {
    pl0 = 0.5 * t_break;
    pl1 = t_break;
    plateau_how = "mean and sample std of <k> over the snapshots with t_b/2 <= t <= t_b (t_b = breakthrough)";
  } else {
    pl0 = 0.5 * t_last;
    pl1 = t_last;
    plateau_how = "no breakthrough: mean and sample std of <k> over the snapshots with t_end/2 <= t <= t_end";
  }
  std::vector<double> plateau_k;
  for (const auto &r : red)
    if (r.t >= pl0 && r.t <= pl1) plateau_k.push_back(r.bulk_moments.mean_k);
  const Stats plateau = stats(plateau_k);
  res.mean_k_plateau = plateau.mean;

  // ---- ln A of every mode and the growth rates over the window. Amplitudes below kRoundOff times the
  // snapshot's largest are DFT round-off of a mode that is absent (synthetic data): ln A = NaN, no fit.
  constexpr double kRoundOff = 1e-10;
  std::vector<std::vector<double>> ln_bulk(red.size()), ln_if(red.size());
  for (std::size_t s = 0; s < red.size(); ++s) {
    const auto &pw = red[s].bulk.power;
    const auto &ai = red[s].a_interface;
    const double sp_max = pw.empty() ? 0.0 : *std::max_element(pw.begin(), pw.end());
    const double ai_max = ai.empty() ? 0.0 : *std::max_element(ai.begin(), ai.end());
    for (int n = 0; n < n_modes; ++n) {
      const double sp = pw[std::size_t(n)], a = ai[std::size_t(n)];
      const bool bulk_ok = sp > 0 && std::sqrt(sp) > kRoundOff * std::sqrt(sp_max);
      const bool if_ok = a > 0 && a > kRoundOff * ai_max;
      ln_bulk[s].push_back(bulk_ok ? 0.5 * std::log(sp) : kNaN);  // A_S = sqrt(S)
      ln_if[s].push_back(if_ok ? std::log(a * kMm) : kNaN);       // A_I in mm
    }
  }
  const auto rate_bulk = growthRates(times, ln_bulk, opt.window_t0, opt.window_t1);
  const auto rate_if = growthRates(times, ln_if, opt.window_t0, opt.window_t1);
  const auto box_bulk = boxAverages(k, rate_bulk, opt.box);
  const auto box_if = boxAverages(k, rate_if, opt.box);
  const int in_window = int(std::count_if(times.begin(), times.end(), [&](double t) {
    return t >= opt.window_t0 && t <= opt.window_t1;
  }));
  if (in_window < 3)
    log(fmt::format("warning: only {} snapshots in the growth window [{}, {}] s", in_window, opt.window_t0,
                    opt.window_t1));
  auto boxMax = [](const std::vector<BoxAverage> &b) {
    const BoxAverage *best = nullptr;
    for (const auto &x : b)
      if (std::isfinite(x.mean) && (!best || x.mean > best->mean)) best = &x;
    return best ? *best : BoxAverage{kNaN, kNaN, kNaN, 0};
  };
  const BoxAverage max_bulk = boxMax(box_bulk), max_if = boxMax(box_if);

  // ---- Early series: series.csv when present, else the snapshots.
  struct EarlyRow {
    double t, p_bottom, p_top, mean_vy;
  };
  std::vector<EarlyRow> early;
  std::string early_source;
  const fs::path series_path = opt.run_dir / "series.csv";
  if (fs::exists(series_path)) {
    const Series ser = readSeriesCsv(series_path);
    if (!ser.has("t")) throw std::runtime_error(fmt::format("{}: no column 't'", series_path.string()));
    const auto col = [&](const char *name) -> const std::vector<double> * {
      return ser.has(name) ? &ser.columns.at(name) : nullptr;
    };
    const auto *tc = col("t"), *pb = col("p_bottom"), *pt = col("p_top"), *vy = col("mean_vy");
    for (std::size_t i = 0; i < ser.rows(); ++i)
      if ((*tc)[i] <= opt.early_end + 1e-12)
        early.push_back({(*tc)[i], pb ? (*pb)[i] : kNaN, pt ? (*pt)[i] : kNaN, vy ? (*vy)[i] : kNaN});
    early_source = "series.csv";
  } else {
    for (const auto &r : red)
      if (r.t <= opt.early_end + 1e-12) early.push_back({r.t, r.p_bottom, kNaN, r.mean_vy});
    early_source = "snapshots (no series.csv)";
  }

  // ---- Outputs.
  auto &files = res.files;
  {
    CsvOut f(out, "spectrum_moments.csv", files,
             {"Moments of the row-averaged solid-fraction power spectrum S(k) and of the interface spectrum",
              "units: t (s); k (cm^-1, k_n = n/W, no 2 pi); min_cap (mm); rows_used (-)",
              fmt::format("threshold rho2 = {}; rows = {}", opt.threshold,
                          opt.rows == RowSelection::All ? "all" : "with grains")},
             "t,step,mean_k,sigma_k,rows_used,mean_k_interface,sigma_k_interface,k_max_interface,min_cap");
    for (const auto &r : red)
      f.row("{},{},{},{},{},{},{},{},{}", num(r.t), r.step, num(r.bulk_moments.mean_k), num(r.bulk_moments.sigma_k),
            r.bulk.rows_used, num(r.interface_moments.mean_k), num(r.interface_moments.sigma_k),
            num(r.k_max_interface), num(r.cap.min_cap * kMm));
  }
  {
    CsvOut f(out, "spectra.csv", files,
             {"Row-averaged power spectrum of the 2-D solid fraction rho2, S(k) = mean over rows of A_n^2",
              "units: t (s); k (cm^-1); S (-, solid fraction squared; A_n one-sided mode amplitude)"},
             "t,n,k,S");
    for (const auto &r : red)
      for (int n = 0; n < n_modes; ++n) f.row("{},{},{},{}", num(r.t), n + 1, num(k[std::size_t(n)]),
                                              num(r.bulk.power[std::size_t(n)]));
  }
  {
    CsvOut f(out, "interface.csv", files,
             {"Interface h(x): top-down scan per grid column, first node with rho2 < threshold below the dense "
              "material",
              fmt::format("units: t (s); x, h, y_enter (mm); threshold rho2 = {}", opt.threshold)},
             "t,x,h,y_enter");
    for (const auto &r : red)
      for (int i = 0; i < grid.nx; ++i)
        f.row("{},{},{},{}", num(r.t), num(grid.x[std::size_t(i)] * kMm),
              num(r.interface.h[std::size_t(i)] * kMm), num(r.interface.y_enter[std::size_t(i)] * kMm));
  }
  {
    CsvOut f(out, "interface_spectra.csv", files,
             {"Interface spectrum A_I(k) = |h^(k)| (one-sided amplitude, mean removed)",
              "units: t (s); k (cm^-1); A_I (mm)"},
             "t,n,k,A_I");
    for (const auto &r : red)
      for (int n = 0; n < n_modes; ++n) f.row("{},{},{},{}", num(r.t), n + 1, num(k[std::size_t(n)]),
                                              num(r.a_interface[std::size_t(n)] * kMm));
  }
  {
    CsvOut f(out, "modes.csv", files,
             {fmt::format("ln-amplitude series of the {} lowest modes", std::min(opt.modes, n_modes)),
              "A_S = sqrt(S(k)) (bulk, -), A_I = |h^(k)| (interface, mm); ln of these",
              "units: t (s); k (cm^-1)"},
             "t,n,k,A_S,lnA_S,A_I,lnA_I");
    for (std::size_t s = 0; s < red.size(); ++s)
      for (int n = 0; n < std::min(opt.modes, n_modes); ++n)
        f.row("{},{},{},{},{},{},{}", num(red[s].t), n + 1, num(k[std::size_t(n)]),
              num(std::sqrt(red[s].bulk.power[std::size_t(n)])), num(ln_bulk[s][std::size_t(n)]),
              num(red[s].a_interface[std::size_t(n)] * kMm), num(ln_if[s][std::size_t(n)]));
  }
  {
    CsvOut f(out, "growth_rates.csv", files,
             {"Dispersion relation: least-squares slope of ln A over the window, averaged in boxes of "
              "consecutive wave numbers; std = sample standard deviation within the box",
              fmt::format("window = [{}, {}] s ({} snapshots); box = {} wave numbers", opt.window_t0,
                          opt.window_t1, in_window, opt.box),
              "units: k_centre (cm^-1); rates and std (1/s); n_modes (-)"},
             "k_centre,n_modes,rate_bulk,std_bulk,rate_interface,std_interface");
    for (std::size_t b = 0; b < box_bulk.size(); ++b)
      f.row("{},{},{},{},{},{}", num(box_bulk[b].k_centre), box_bulk[b].count, num(box_bulk[b].mean),
            num(box_bulk[b].stddev), num(box_if[b].mean), num(box_if[b].stddev));
  }
  {
    CsvOut f(out, "growth_rates_modes.csv", files,
             {"Growth rate of each mode before box averaging (least-squares slope of ln A over the window)",
              fmt::format("window = [{}, {}] s", opt.window_t0, opt.window_t1), "units: k (cm^-1); rates (1/s)"},
             "n,k,rate_bulk,rate_interface");
    for (int n = 0; n < n_modes; ++n)
      f.row("{},{},{},{}", n + 1, num(k[std::size_t(n)]), num(rate_bulk[std::size_t(n)]),
            num(rate_if[std::size_t(n)]));
  }
  {
    CsvOut f(out, "profiles.csv", files,
             {"Width-averaged vertical profiles at chosen times (nearest snapshot)",
              "set: initial (Fig. 8a), evolved (Figs. 8b, 9) or user (--profile-times)",
              "units: t_requested, t (s); y (mm); p = P - P0 (kPa, nan in a dry run); rho2, rho = (2/3) rho2 (-)"},
             "set,t_requested,t,y,p,rho2,rho");
    for (const auto &pk : profile_picks) {
      const auto &r = red[std::size_t(pk.index)];
      for (int j = 0; j < grid.ny; ++j) {
        const double pv = r.p_profile.empty() ? kNaN : r.p_profile[std::size_t(j)] * kKpa;
        const double rv = r.rho2_profile[std::size_t(j)];
        f.row("{},{},{},{},{},{},{}", pk.set, num(pk.t_requested), num(r.t), num(grid.y[std::size_t(j)] * kMm),
              num(pv), num(rv), num(rv * 2.0 / 3.0));
      }
    }
  }
  {
    CsvOut f(out, "series_early.csv", files,
             {fmt::format("Early series, t <= {} s, from {}", opt.early_end, early_source),
              "units: t (s); p_bottom, p_top = P - P0 at the bottom / top (kPa); mean_vy grain average (mm/s)"},
             "t,p_bottom,p_top,mean_vy");
    for (const auto &e : early)
      f.row("{},{},{},{}", num(e.t), num(e.p_bottom * kKpa), num(e.p_top * kKpa), num(e.mean_vy * kMm));
  }
  {
    CsvOut f(out, "n_of_r.csv", files,
             {"Dissipation model: impacts needed to remove the fraction F of momentum, n(r) = ln(1 - F) / ln r",
              "units: r (-), n (-)"},
             "r,n_F90,n_F99,n_F999");
    std::vector<double> rs;
    for (int i = 1; i <= 99; ++i) rs.push_back(i / 100.0);
    rs.push_back(0.995);
    rs.push_back(0.999);
    for (double r : rs)
      f.row("{},{},{},{}", num(r), num(impactsToDissipate(r, 0.9)), num(impactsToDissipate(r, 0.99)),
            num(impactsToDissipate(r, 0.999)));
  }
  if (opt.export_grains && !strip_picks.empty()) {
    CsvOut f(out, "grains/index.csv", files,
             {"Grain exports for the snapshot pictures: little-endian float32 records (x, y, r, label), x y r in mm",
              "set: strip (Fig. 5), closeup (Fig. 6), restitution (Fig. 20); units: t (s); width, height (mm)"},
             "set,t_requested,t,step,n_grains,width,height,file");
    for (const auto &pk : strip_picks) {
      const auto &r = red[std::size_t(pk.index)];
      f.row("{},{},{},{},{},{},{},grains_{:06d}.f32", pk.set, num(pk.t_requested), num(r.t), r.step, r.n_grains,
            num(grid.width * kMm), num(grid.height * kMm), pk.index);
    }
  }

  // ---- summary.json
  {
    double pb_max = kNaN, t_pb_max = kNaN, vy_min = kNaN, t_vy_min = kNaN;
    for (const auto &e : early) {
      if (std::isfinite(e.p_bottom) && !(e.p_bottom <= pb_max)) {
        pb_max = e.p_bottom;
        t_pb_max = e.t;
      }
      if (std::isfinite(e.mean_vy) && !(e.mean_vy >= vy_min)) {
        vy_min = e.mean_vy;
        t_vy_min = e.t;
      }
    }
    const EarlyRow last = early.empty() ? EarlyRow{kNaN, kNaN, kNaN, kNaN} : early.back();
    const auto &bt_col = bt_index >= 0 ? red[std::size_t(bt_index)].cap : CapThickness{kNaN, -1};
    const double bt_x_mm = bt_col.column >= 0 ? grid.x[std::size_t(bt_col.column)] * kMm : kNaN;
    std::string j = "{\n";
    j += fmt::format("  \"run_dir\": {},\n", jstr(opt.run_dir.lexically_normal().string()));
    j += fmt::format("  \"scene\": {},\n", jstr(scene.name));
    j += fmt::format("  \"snapshots\": {},\n  \"t_first_s\": {},\n  \"t_last_s\": {},\n", red.size(), jnum(t_first),
                     jnum(t_last));
    j += fmt::format(
        "  \"grid\": {{\"nx\": {}, \"ny\": {}, \"l_mm\": {}, \"width_mm\": {}, \"height_mm\": {}, \"source\": {}}},\n",
        grid.nx, grid.ny, jnum(grid.l * kMm), jnum(grid.width * kMm), jnum(grid.height * kMm), jstr(grid_source));
    j += fmt::format("  \"threshold_rho2\": {},\n  \"rows\": {},\n", jnum(opt.threshold),
                     jstr(opt.rows == RowSelection::All ? "all" : "with grains"));
    j += fmt::format(
        "  \"mean_k_plateau\": {{\"value_cm\": {}, \"std_cm\": {}, \"t0_s\": {}, \"t1_s\": {}, \"n_snapshots\": {}, "
        "\"method\": {}}},\n",
        jnum(plateau.mean), jnum(plateau.stddev), jnum(pl0), jnum(pl1), plateau.count, jstr(plateau_how));
    j += fmt::format(
        "  \"breakthrough\": {{\"t_s\": {}, \"column_x_mm\": {}, \"depth_mm\": {}, \"definition\": {}}},\n",
        jnum(t_break), jnum(bt_x_mm),
        jnum(depth * kMm),
        jstr(bt_defined
                 ? fmt::format("first snapshot where the thinnest dense cap above the dilute region, min over "
                               "grid columns of (y_enter - h), is <= {} lattice constants (time resolution = "
                               "snapshot interval){}",
                               opt.breakthrough_depth, std::isfinite(t_break) ? "" : "; not reached in this run")
                 : std::string("undefined: already at the first snapshot some column has no dense cap thicker "
                               "than the depth above a dilute region (not a flipped column)")));
    j += fmt::format(
        "  \"growth\": {{\"window_s\": [{}, {}], \"snapshots_in_window\": {}, \"box\": {},\n"
        "    \"bulk\": {{\"max_rate_per_s\": {}, \"std_per_s\": {}, \"k_cm\": {}}},\n"
        "    \"interface\": {{\"max_rate_per_s\": {}, \"std_per_s\": {}, \"k_cm\": {}}}}},\n",
        jnum(opt.window_t0), jnum(opt.window_t1), in_window, opt.box, jnum(max_bulk.mean), jnum(max_bulk.stddev),
        jnum(max_bulk.k_centre), jnum(max_if.mean), jnum(max_if.stddev), jnum(max_if.k_centre));
    j += fmt::format(
        "  \"early\": {{\"t_end_s\": {}, \"source\": {}, \"p_bottom_max_kPa\": {}, \"t_p_bottom_max_s\": {},\n"
        "    \"p_bottom_end_kPa\": {}, \"mean_vy_min_mm_s\": {}, \"t_mean_vy_min_s\": {}, \"mean_vy_end_mm_s\": {}}},\n",
        jnum(opt.early_end), jstr(early_source), jnum(pb_max * kKpa), jnum(t_pb_max), jnum(last.p_bottom * kKpa),
        jnum(vy_min * kMm), jnum(t_vy_min), jnum(last.mean_vy * kMm));
    const auto fixed = [](double x, int digits) { return std::isfinite(x) ? fmt::format("{:.{}f}", x, digits) : "n/a"; };
    res.headline = {
        std::isfinite(t_break)
            ? fmt::format("breakthrough: t = {} s at x = {} mm", fixed(t_break, 4), fixed(bt_x_mm, 1))
            : std::string(bt_defined ? "breakthrough: not reached" : "breakthrough: undefined (not a flipped column)"),
        fmt::format("<k> plateau: {} +- {} cm^-1 over {} ... {} s ({} snapshots)", fixed(plateau.mean, 3),
                    fixed(plateau.stddev, 3), fixed(pl0, 4), fixed(pl1, 4), plateau.count),
        fmt::format("largest growth rate, bulk: {} +- {} 1/s at k = {} cm^-1; interface: {} +- {} 1/s at k = {} cm^-1 "
                    "(fit {} ... {} s)",
                    fixed(max_bulk.mean, 1), fixed(max_bulk.stddev, 1), fixed(max_bulk.k_centre, 2), fixed(max_if.mean, 1),
                    fixed(max_if.stddev, 1), fixed(max_if.k_centre, 2), fixed(opt.window_t0, 3), fixed(opt.window_t1, 3)),
        fmt::format("early (to {} s): P(0) - P0 at most {} Pa at t = {} s; mean_vy at least {} mm/s at t = {} s",
                    fixed(opt.early_end, 3), fixed(pb_max, 1), fixed(t_pb_max, 4), fixed(vy_min * kMm, 2),
                    fixed(t_vy_min, 4)),
    };
    j += "  \"files\": [";
    for (std::size_t i = 0; i < files.size(); ++i) j += (i ? ", " : "") + jstr(files[i]);
    j += ", \"summary.json\"]\n}\n";
    std::ofstream f(out / "summary.json");
    if (!f) throw std::runtime_error(fmt::format("{}: cannot write", (out / "summary.json").string()));
    f << j;
    files.push_back("summary.json");
  }
  log(fmt::format("wrote {} files to {}", files.size(), out.string()));
  return res;
}

fs::path plotsDir() {
  if (const char *env = std::getenv("GASGRAIN_PLOTS_DIR"); env && *env) return env;
  return GASGRAIN_PLOTS_SOURCE_DIR;
}

std::string findPlotPython() {
  std::vector<std::string> candidates;
  if (const char *env = std::getenv("GASGRAIN_PYTHON"); env && *env) candidates.push_back(env);
  candidates.push_back("python3");
  candidates.push_back("/usr/bin/python3");
  for (const auto &py : candidates) {
    const std::string cmd = fmt::format("'{}' -c 'import matplotlib, numpy' >/dev/null 2>&1", py);
    if (std::system(cmd.c_str()) == 0) return py;
  }
  return {};
}

}  // namespace gg::analysis
