#pragma once
// series.csv: one row of observables per output.series_interval, SI units, documented in the file's
// own header comment lines ("# column: unit, meaning") and in docs/OUTPUTS.md. Rows are appended and
// flushed one at a time, so a killed run leaves every completed row (and at most one partial last
// line, which a resume truncates).
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <span>
#include <string>

#include "engine/world.hpp"

namespace gg {

struct SeriesColumn {
  const char *name;
  const char *unit;
  const char *meaning;
};
// The columns in file order; the gas columns follow the dry ones when `gas` is on.
std::span<const SeriesColumn> seriesColumns(bool gas);
// The header (comment lines, then the column names), as written at the top of series.csv.
std::string seriesHeader(bool gas);
// One CSV row (no newline). gas_mass0 is the gas mass at t = 0 (gas_mass_drift = gas_mass/gas_mass0 - 1).
std::string seriesRow(const Observables &o, bool gas, double gas_mass0);

class SeriesWriter {
 public:
  // Creates (truncates) the file and writes the header.
  SeriesWriter(const std::filesystem::path &path, bool gas);
  // Continues an existing file (a resumed run): cuts it to its first `bytes` bytes, which hold the
  // header and `rows` rows, and appends after them.
  SeriesWriter(const std::filesystem::path &path, bool gas, std::uintmax_t bytes, std::size_t rows);
  ~SeriesWriter();
  SeriesWriter(const SeriesWriter &) = delete;
  SeriesWriter &operator=(const SeriesWriter &) = delete;
  void setGasMass0(double m0) { gas_mass0_ = m0; }
  // Appends and flushes one row.
  void append(const Observables &o);
  std::size_t rows() const { return rows_; }

 private:
  std::FILE *f_ = nullptr;
  std::filesystem::path path_;
  bool gas_;
  double gas_mass0_ = 0.0;
  std::size_t rows_ = 0;
};

}  // namespace gg
