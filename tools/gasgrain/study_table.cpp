#include "tools/gasgrain/study_table.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "io/atomic_file.hpp"
#include "engine/world.hpp"
#include "io/json.hpp"
#include "tools/gasgrain/study_runner.hpp"

namespace gg::study {

namespace fs = std::filesystem;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kTimeMatch = 1e-9;  // (s) series rows are at whole steps: equal times agree far closer

std::vector<std::string> splitCsvLine(const std::string &line) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream in(line);
  while (std::getline(in, cell, ',')) out.push_back(cell);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

// The data of one member run that the table needs, loaded once per directory.
struct RunData {
  bool complete = false;
  std::string status;
  Json summary, analysis;
  std::optional<CsvColumns> series, moments;
  double d_mean = kNaN;  // mean grain diameter (m)
};

RunData loadRun(const StudyPlan &plan, const StudyMember &m, const fs::path &dir) {
  RunData r;
  r.summary = readRunSummary(dir);
  r.complete = r.summary.at("completed") && r.summary.at("completed")->boolean();
  if (r.complete) r.status = "complete";
  else if (r.summary.isNull()) r.status = fs::exists(dir / "series.csv") ? "incomplete" : "not run";
  else r.status = fmt::format("{} at t = {} s", r.summary.stringAt("end"), r.summary.numberAt("final_t_s"));
  try {
    const Scene s = memberScene(plan, m);
    r.d_mean = 0.5 * (s.grains.d_min + s.grains.d_max);
  } catch (const std::exception &) {
  }
  try {
    if (fs::exists(dir / "series.csv")) r.series = readCsvColumns(dir / "series.csv");
  } catch (const std::exception &) {
  }
  try {
    if (fs::exists(dir / "analysis" / "spectrum_moments.csv")) r.moments = readCsvColumns(dir / "analysis" / "spectrum_moments.csv");
    if (fs::exists(dir / "analysis" / "summary.json")) r.analysis = readJsonFile((dir / "analysis" / "summary.json").string());
  } catch (const std::exception &) {
  }
  return r;
}

// Overlaps are compared in units of the mean diameter: a converged reference has almost none, so a
// difference relative to its own largest overlap would say nothing.
SeriesDiff diffColumn(const RunData &a, const RunData &ref, const std::string &col, bool moments = false) {
  const auto &ca = moments ? a.moments : a.series;
  const auto &cr = moments ? ref.moments : ref.series;
  if (!ca || !cr) return {};
  const auto *ta = ca->column("t"), *xa = ca->column(col), *tr = cr->column("t"), *xr = cr->column(col);
  if (!ta || !xa || !tr || !xr) return {};
  return seriesDiff(*ta, *xa, *tr, *xr, col == "max_overlap" ? ref.d_mean : 0.0);
}

double peakOverlapPct(const RunData &r) {
  if (!r.series || !(r.d_mean > 0)) return kNaN;
  const auto *o = r.series->column("max_overlap");
  if (!o || o->empty()) return kNaN;
  double m = 0;
  for (double v : *o) if (std::isfinite(v)) m = std::max(m, v);
  return 100.0 * m / r.d_mean;
}

// A table column: name, unit and meaning for the CSV comment lines, and whether table.md shows it.
struct Column {
  std::string name, unit, meaning;
  bool md = true;
};

struct Cell {
  std::string csv, md;
};
Cell text(const std::string &s) { return {s.find(',') == std::string::npos ? s : "\"" + s + "\"", s}; }
Cell num(double x) {
  if (!std::isfinite(x)) return {"nan", "–"};
  return {fmt::format("{}", x), fmt::format("{:.3g}", x)};
}

struct Table {
  std::vector<Column> cols;
  std::vector<std::vector<Cell>> rows;
  void col(std::string name, std::string unit, std::string meaning, bool md = true) {
    cols.push_back({std::move(name), std::move(unit), std::move(meaning), md});
  }
};

double perStepMs(const Json &s, const std::string &stage) {
  const double steps = s.numberAt("steps");
  return steps > 0 ? 1e3 * s.numberAt("stage_s." + stage) / steps : kNaN;
}

}  // namespace

const std::vector<double> *CsvColumns::column(const std::string &name) const {
  for (std::size_t c = 0; c < names.size(); ++c)
    if (names[c] == name) return &values[c];
  return nullptr;
}

CsvColumns readCsvColumns(const fs::path &path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot be read", path.string()));
  CsvColumns out;
  std::string line;
  bool header = false;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    const std::vector<std::string> cells = splitCsvLine(line);
    if (!header) {
      out.names = cells;
      out.values.assign(cells.size(), {});
      header = true;
      continue;
    }
    if (cells.size() != out.names.size()) continue;  // a partial last line of a killed run
    for (std::size_t c = 0; c < cells.size(); ++c) {
      char *end = nullptr;
      const double v = std::strtod(cells[c].c_str(), &end);
      out.values[c].push_back(end == cells[c].c_str() ? kNaN : v);
    }
  }
  if (!header) throw std::runtime_error(fmt::format("{}: no header row", path.string()));
  return out;
}

SeriesDiff seriesDiff(const std::vector<double> &t, const std::vector<double> &x, const std::vector<double> &t_ref,
                      const std::vector<double> &x_ref, double scale_in) {
  SeriesDiff d;
  double scale = 0, max_abs = 0, end_abs = kNaN;
  std::size_t j = 0;
  for (std::size_t i = 0; i < t.size() && i < x.size(); ++i) {
    while (j < t_ref.size() && t_ref[j] < t[i] - kTimeMatch) ++j;
    if (j >= t_ref.size() || j >= x_ref.size()) break;
    if (std::abs(t_ref[j] - t[i]) > kTimeMatch) continue;
    if (!std::isfinite(x[i]) || !std::isfinite(x_ref[j])) continue;
    const double e = std::abs(x[i] - x_ref[j]);
    max_abs = std::max(max_abs, e);
    end_abs = e;
    scale = std::max(scale, std::abs(x_ref[j]));
    ++d.common;
  }
  if (d.common == 0) return d;
  const double s = scale_in > 0 ? scale_in : scale > 0 ? scale : 1.0;
  d.max = max_abs / s;
  d.end = end_abs / s;
  return d;
}

TableFiles writeStudyTable(const StudyPlan &plan, const fs::path &study_dir) {
  std::map<std::string, RunData> runs;
  for (const StudyMember *m : uniqueRuns(plan)) runs.emplace(m->dir, loadRun(plan, *m, study_dir / m->dir));
  const StudyMember *plan_ref = plan.reference();

  Table tab;
  tab.col("group", "-", "what the row varies");
  tab.col("label", "-", "the setting");
  tab.col("dir", "-", "run directory in the study directory");
  tab.col("status", "-", "complete, not run, or how the run ended", false);
  tab.col("threads", "-", "TBB workers of the run", plan.kind == StudyKind::Solvers);
  tab.col("steps", "-", "steps taken", false);
  tab.col("wall_s", "s", "wall time of the run, outputs included (resumed segments added)");
  tab.col("cpu_s", "s", "CPU time of the run, user + system over all threads (resumed segments added)", false);
  tab.col("step_ms", "ms", "mean time per step: the summed stage times (StepProfile) / steps");
  if (plan.kind == StudyKind::Physics) {
    tab.col("scene", "-", "built-in scene");
    tab.col("breakthrough_s", "s", "breakthrough time (analysis summary.json)");
    tab.col("mean_k_plateau_cm", "1/cm", "<k> plateau (analysis)");
    tab.col("mean_k_plateau_std_cm", "1/cm", "its standard deviation", false);
    tab.col("growth_bulk_max_per_s", "1/s", "largest box-averaged bulk growth rate");
    tab.col("growth_bulk_k_cm", "1/cm", "where it lies");
    tab.col("growth_interface_max_per_s", "1/s", "largest box-averaged interface growth rate");
    tab.col("growth_interface_k_cm", "1/cm", "where it lies");
    tab.col("p_bottom_max_kPa", "kPa", "largest early bottom pressure P - P0");
    tab.col("mean_vy_end_mm_s", "mm/s", "mean vertical velocity at the end of the early series");
    tab.col("sweeps_mean", "-", "Gauss-Seidel sweeps per step", false);
  } else if (plan.kind == StudyKind::Solvers) {
    tab.col("detect_ms", "ms", "detection per step", false);
    tab.col("colour_ms", "ms", "colouring per step", false);
    tab.col("contact_solve_ms", "ms", "contact solve per step");
    tab.col("smooth_ms", "ms", "smoothing per step", false);
    tab.col("pressure_ms", "ms", "pressure solve per step");
    tab.col("pressure_force_ms", "ms", "pressure force per step", false);
    tab.col("sweeps_mean", "-", "Gauss-Seidel sweeps per step");
    tab.col("sweeps_max", "-", "largest sweeps of one step", false);
    tab.col("pressure_iters_mean", "-", "pressure-solver iterations per step (1 for a direct solve)");
    tab.col("pressure_iters_max", "-", "largest of one step", false);
    tab.col("sweep_cap_hits", "-", "steps whose contact solve hit contacts.max_sweeps", false);
    tab.col("pressure_failures", "-", "failed pressure solves", false);
    for (const char *o : {"p_bottom", "mean_vy"}) {
      tab.col(fmt::format("d_{}_end", o), "-", fmt::format("|{0} - {0}_ref| / max|{0}_ref| at the end", o), false);
      tab.col(fmt::format("d_{}_max", o), "-", fmt::format("max over the series of |{0} - {0}_ref| / max|{0}_ref|", o));
    }
    tab.col("d_max_overlap_end", "-", "|max_overlap - max_overlap_ref| / mean diameter at the end", false);
    tab.col("d_max_overlap_max", "-", "max over the series of |max_overlap - max_overlap_ref| / mean diameter");
    tab.col("peak_overlap_pct_d", "%", "largest max_overlap of the series, in % of the mean diameter");
    tab.col("reference", "-", "run the differences are from", false);
  } else {
    tab.col("value", "knob unit", "the knob's setting: tolerance (-), time step (s), nodes across (-)", false);
    tab.col("sweeps_mean", "-", "Gauss-Seidel sweeps per step");
    tab.col("pressure_iters_mean", "-", "pressure-solver iterations per step", false);
    tab.col("sweep_cap_hits", "-", "steps whose contact solve hit contacts.max_sweeps", false);
    tab.col("err_p_bottom", "-", "max over t of |p_bottom - ref| / max|ref| (series.csv)");
    tab.col("err_mean_vy", "-", "max over t of |mean_vy - ref| / max|ref| (series.csv)");
    tab.col("err_mean_k", "-", "max over snapshots of |<k> - ref| / max|ref| (analysis spectrum_moments.csv)");
    tab.col("err_max_overlap", "-", "max over t of |max_overlap - ref| / mean diameter (series.csv)");
    tab.col("err_p_bottom_end", "-", "the same at the end time", false);
    tab.col("err_mean_vy_end", "-", "the same at the end time", false);
    tab.col("err_mean_k_end", "-", "the same at the last snapshot", false);
    tab.col("peak_overlap_pct_d", "%", "largest max_overlap of the series, in % of the mean diameter");
    tab.col("reference", "-", "run the errors are from");
  }

  int missing = 0;
  for (const StudyMember &m : plan.members) {
    const RunData &r = runs.at(m.dir);
    if (!r.complete) ++missing;
    const Json &s = r.summary;
    std::vector<Cell> row = {text(m.group), text(m.label), text(m.dir), text(r.status),
                             num(s.numberAt("threads")), num(s.numberAt("steps")), num(s.numberAt("wall_s")),
                             num(s.numberAt("cpu_s")), num(s.numberAt("step_ms_mean"))};
    std::string ref_dir = !m.ref_dir.empty() && runs.count(m.ref_dir) ? m.ref_dir : (plan_ref ? plan_ref->dir : "");
    const RunData *ref = ref_dir.empty() ? nullptr : &runs.at(ref_dir);
    if (ref && !ref->complete) ref = nullptr;  // an unfinished reference gives no differences
    if (plan.kind == StudyKind::Physics) {
      const Json &a = r.analysis;
      row.push_back(text(m.scene));
      for (const char *k : {"breakthrough.t_s", "mean_k_plateau.value_cm", "mean_k_plateau.std_cm",
                            "growth.bulk.max_rate_per_s", "growth.bulk.k_cm", "growth.interface.max_rate_per_s",
                            "growth.interface.k_cm", "early.p_bottom_max_kPa", "early.mean_vy_end_mm_s"})
        row.push_back(num(a.numberAt(k)));
      row.push_back(num(s.numberAt("sweeps_mean")));
    } else if (plan.kind == StudyKind::Solvers) {
      for (const char *st : {"detect", "colour", "contact_solve", "smooth", "pressure", "pressure_force"})
        row.push_back(num(perStepMs(s, st)));
      for (const char *k : {"sweeps_mean", "sweeps_max", "pressure_iters_mean", "pressure_iters_max", "sweep_cap_hits",
                            "pressure_failures"})
        row.push_back(num(s.numberAt(k)));
      for (const char *o : {"p_bottom", "mean_vy", "max_overlap"}) {
        const SeriesDiff d = ref && r.complete ? diffColumn(r, *ref, o) : SeriesDiff{};
        row.push_back(num(d.end));
        row.push_back(num(d.max));
      }
      row.push_back(num(peakOverlapPct(r)));
      row.push_back(text(ref ? ref_dir : "none"));
    } else {
      row.push_back(num(m.value));
      for (const char *k : {"sweeps_mean", "pressure_iters_mean", "sweep_cap_hits"}) row.push_back(num(s.numberAt(k)));
      const bool ok = ref && r.complete;
      const SeriesDiff p = ok ? diffColumn(r, *ref, "p_bottom") : SeriesDiff{};
      const SeriesDiff v = ok ? diffColumn(r, *ref, "mean_vy") : SeriesDiff{};
      const SeriesDiff k = ok ? diffColumn(r, *ref, "mean_k", true) : SeriesDiff{};
      const SeriesDiff o = ok ? diffColumn(r, *ref, "max_overlap") : SeriesDiff{};
      for (double x : {p.max, v.max, k.max, o.max, p.end, v.end, k.end}) row.push_back(num(x));
      row.push_back(num(peakOverlapPct(r)));
      row.push_back(text(ref ? ref_dir : "none"));
    }
    tab.rows.push_back(std::move(row));
  }

  const std::string ends = plan.until > 0 ? fmt::format("every run ends at t = {} s", plan.until)
                                           : std::string("every run ends at its scene's time.end");
  // table.csv: comment lines, header, rows.
  std::string csv = fmt::format("# gasgrain study {}{}: {}; {}\n", plan.name, plan.small ? " --small" : "", plan.summary, ends);
  csv += "# one row per member; rows with the same dir share one run. docs/STUDIES.md defines every column.\n";
  for (const Column &c : tab.cols) csv += fmt::format("# {}: {}, {}\n", c.name, c.unit, c.meaning);
  for (std::size_t c = 0; c < tab.cols.size(); ++c) csv += (c ? "," : "") + tab.cols[c].name;
  csv += '\n';
  for (const auto &row : tab.rows) {
    for (std::size_t c = 0; c < row.size(); ++c) csv += (c ? "," : "") + row[c].csv;
    csv += '\n';
  }

  // table.md: the columns marked md.
  std::string md = fmt::format("Study `{}`{}: {}; {}, {} TBB workers unless a row says otherwise.\n\n", plan.name,
                               plan.small ? " (--small)" : "", plan.summary, ends, plan.threads);
  std::string head = "|", rule = "|";
  for (const Column &c : tab.cols)
    if (c.md) {
      head += fmt::format(" {} |", c.name);
      rule += "---|";
    }
  md += head + "\n" + rule + "\n";
  for (const auto &row : tab.rows) {
    std::string line = "|";
    for (std::size_t c = 0; c < row.size(); ++c)
      if (tab.cols[c].md) line += " " + row[c].md + " |";
    md += line + "\n";
  }
  if (missing > 0) md += fmt::format("\n{} of {} rows have no complete run yet (–: no value).\n", missing, tab.rows.size());

  TableFiles f;
  f.csv = study_dir / "table.csv";
  f.md = study_dir / "table.md";
  writeTextAtomically(f.csv, csv);
  writeTextAtomically(f.md, md);
  f.markdown = std::move(md);
  f.missing = missing;
  return f;
}

}  // namespace gg::study
