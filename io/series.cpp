#include "io/series.hpp"

#include <fmt/format.h>

#include <stdexcept>

namespace gg {

namespace {
constexpr SeriesColumn kColumns[] = {
    {"t", "s", "simulated time"},
    {"step", "-", "steps done"},
    {"n_grains", "-", "number of grains"},
    {"n_contacts", "-", "contact rows of the last step (active and candidate, grain-grain and grain-wall)"},
    {"sweeps", "-", "Gauss-Seidel sweeps of the last contact solve"},
    {"residual", "-", "relative impulse change of the last sweep, sum|dP|/sum|P|"},
    {"kinetic_energy", "J", "sum of m v^2 / 2 over grains (m of the 3-D sphere)"},
    {"mean_vy", "m/s", "grain-averaged vertical velocity"},
    {"max_overlap", "m", "largest overlap over the contact rows, >= 0"},
    {"contact_error_max", "m/s", "contact error of the last step, max over rows of |min(u + bias, W p)| (docs/MODEL.md 6.4)"},
    {"contact_error_rms", "m/s", "contact error of the last step, root mean square over rows"},
    {"contact_error_rel_l2", "-", "contact error ||r||_2 / ||q||_2, q = J v_free + b (Siconos's relative measure)"},
    {"p_bottom", "Pa", "gas pressure deviation P - P0 averaged over the bottom grid row"},
    {"p_top", "Pa", "gas pressure deviation P - P0 averaged over the top grid row"},
    {"gas_mass_drift", "-", "relative change of the gas mass: integral(phi P dA) / its value at t = 0 - 1"},
    {"pressure_iters", "-", "iterations of the last pressure solve (1 for a direct solver)"},
};
constexpr std::size_t kDryColumns = 12;
}  // namespace

std::span<const SeriesColumn> seriesColumns(bool gas) {
  return std::span<const SeriesColumn>(kColumns, gas ? std::size(kColumns) : kDryColumns);
}

std::string seriesHeader(bool gas) {
  std::string h;
  for (const SeriesColumn &c : seriesColumns(gas)) h += fmt::format("# {}: {}, {}\n", c.name, c.unit, c.meaning);
  bool first = true;
  for (const SeriesColumn &c : seriesColumns(gas)) {
    h += first ? "" : ",";
    h += c.name;
    first = false;
  }
  return h + "\n";
}

std::string seriesRow(const Observables &o, bool gas, double gas_mass0) {
  // {} prints the shortest decimal that reads back to the same double.
  std::string r = fmt::format("{},{},{},{},{},{},{},{},{},{},{},{}", o.t, o.step, o.n_grains, o.n_contacts, o.sweeps,
                              o.residual, o.kinetic_energy, o.mean_vy, o.max_overlap, o.contact_error.max_abs,
                              o.contact_error.rms, o.contact_error.rel_l2);
  if (gas) {
    const double drift = gas_mass0 != 0.0 ? o.gas_mass / gas_mass0 - 1.0 : 0.0;
    r += fmt::format(",{},{},{},{}", o.p_bottom, o.p_top, drift, o.pressure_iters);
  }
  return r;
}

SeriesWriter::SeriesWriter(const std::filesystem::path &path, bool gas) : path_(path), gas_(gas) {
  f_ = std::fopen(path.c_str(), "wb");
  if (!f_) throw std::runtime_error("cannot create " + path.string());
  const std::string h = seriesHeader(gas);
  if (std::fputs(h.c_str(), f_) < 0 || std::fflush(f_) != 0) throw std::runtime_error("cannot write " + path.string());
}

SeriesWriter::SeriesWriter(const std::filesystem::path &path, bool gas, std::uintmax_t bytes, std::size_t rows)
    : path_(path), gas_(gas), rows_(rows) {
  std::error_code ec;
  std::filesystem::resize_file(path, bytes, ec);
  if (ec) throw std::runtime_error("cannot cut " + path.string() + " to " + std::to_string(bytes) + " bytes: " + ec.message());
  f_ = std::fopen(path.c_str(), "ab");
  if (!f_) throw std::runtime_error("cannot open " + path.string() + " for appending");
}

SeriesWriter::~SeriesWriter() {
  if (f_) std::fclose(f_);
}

void SeriesWriter::append(const Observables &o) {
  const std::string row = seriesRow(o, gas_, gas_mass0_) + "\n";
  if (std::fputs(row.c_str(), f_) < 0 || std::fflush(f_) != 0) throw std::runtime_error("cannot write " + path_.string());
  ++rows_;
}

}  // namespace gg
