#pragma once
// The study's table: one row per member, from each run's run_summary.json, series.csv and (physics
// and accuracy studies) analysis/; written as table.csv (every column, full precision, units in
// comment lines) and table.md (the columns worth reading, 3 significant digits).
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "tools/gasgrain/study_plan.hpp"

namespace gg::study {

// A CSV file with '#' comment lines and a header row, as gasgrain writes them: numeric columns by name.
struct CsvColumns {
  std::vector<std::string> names;
  std::vector<std::vector<double>> values;  // values[c][row]; non-numbers read as NaN
  const std::vector<double> *column(const std::string &name) const;
  std::size_t rows() const { return values.empty() ? 0 : values.front().size(); }
};
// Throws std::runtime_error naming the file when it is missing or has no header.
CsvColumns readCsvColumns(const std::filesystem::path &path);

// Difference of a series x(t) from a reference x_ref(t) over their common times (|t - t_ref| <= 1e-9 s),
// divided by `scale` when it is > 0, else by max |x_ref| over those times (absolute when that is 0):
// `max` along the series and `end` at the last common time. NaN when there is no common time.
struct SeriesDiff {
  double end = std::numeric_limits<double>::quiet_NaN();
  double max = std::numeric_limits<double>::quiet_NaN();
  int common = 0;  // common times compared
};
SeriesDiff seriesDiff(const std::vector<double> &t, const std::vector<double> &x, const std::vector<double> &t_ref,
                      const std::vector<double> &x_ref, double scale = 0);

struct TableFiles {
  std::filesystem::path csv, md;
  std::string markdown;  // the content of table.md
  int missing = 0;       // members without a complete run
};
TableFiles writeStudyTable(const StudyPlan &plan, const std::filesystem::path &study_dir);

}  // namespace gg::study
