#pragma once
// Reading a run directory for the analysis: the HDF5 snapshots DIR/snapshots/snap_NNNNNN.h5 written by the
// run driver, series.csv and the few scene values the analysis needs from scene.toml. A writer for the same
// snapshot format is here too, so that tests can build synthetic run directories.
//
// Snapshot format (docs/ANALYSIS.md): root attributes t (s, double) and step (int64); group /grains with 1-D
// datasets x, y, vx, vy, r (m, m/s), id (uint32), label (int32); optional group /fields (gas runs) with 2-D
// datasets rho2, p, ux, uy of shape [ny][nx] (rho2 the 2-D solid fraction, p = P - P0 in Pa), 1-D datasets
// x (nx) and y (ny) with node coordinates (m), and group attributes l, width, height (m).
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace gg::analysis {

// A scalar field on the grid, row-major [ny][nx]: at(j, i) is node (x_i, y_j).
struct Field2D {
  int nx = 0, ny = 0;
  std::vector<double> v;

  Field2D() = default;
  Field2D(int nx_, int ny_, double fill = 0.0) : nx(nx_), ny(ny_), v(std::size_t(nx_) * ny_, fill) {}
  double &at(int j, int i) { return v[std::size_t(j) * nx + i]; }
  double at(int j, int i) const { return v[std::size_t(j) * nx + i]; }
  bool empty() const { return v.empty(); }
};

struct GrainsData {
  std::vector<double> x, y, vx, vy, r;  // (m), (m/s), (m)
  std::vector<uint32_t> id;
  std::vector<int32_t> label;
  std::size_t size() const { return x.size(); }
};

struct FieldsData {
  bool present = false;
  double l = 0, width = 0, height = 0;  // lattice constant and cell size (m)
  std::vector<double> x, y;             // node coordinates (m), nx and ny of them
  Field2D rho2, p, ux, uy;              // 2-D solid fraction (-), p = P - P0 (Pa), grain velocity (m/s)
};

struct Snapshot {
  std::filesystem::path path;
  double t = 0;      // (s)
  int64_t step = 0;
  double cell_width = 0, cell_height = 0;  // optional root attributes cell_width, cell_height (m); 0 if absent
  GrainsData grains;
  FieldsData fields;
};

struct SnapshotHeader {
  std::filesystem::path path;
  double t = 0;
  int64_t step = 0;
  bool has_fields = false;
};

// All DIR/snapshots/snap_*.h5, header only, sorted by time. Empty when there is no snapshots folder.
std::vector<SnapshotHeader> listSnapshots(const std::filesystem::path &run_dir);
SnapshotHeader readSnapshotHeader(const std::filesystem::path &file);
// Reads a snapshot; a file without /fields is fine (fields.present = false). Throws std::runtime_error
// naming the file and the dataset when something is missing or malformed.
Snapshot readSnapshot(const std::filesystem::path &file, bool read_fields = true);
// Writes the same format (used by tests for synthetic runs). fields are written when fields.present.
void writeSnapshot(const std::filesystem::path &file, const Snapshot &snap);

// series.csv: '#' comment lines, then a header row, then numbers. Columns by name, in SI units as written.
struct Series {
  std::vector<std::string> names;
  std::map<std::string, std::vector<double>> columns;
  bool has(const std::string &name) const { return columns.count(name) != 0; }
  std::size_t rows() const { return columns.empty() ? 0 : columns.begin()->second.size(); }
};
Series readSeriesCsv(const std::filesystem::path &file);

// What the analysis needs from scene.toml (NaN / -1 / empty where the key is absent).
struct SceneInfo {
  bool found = false;
  std::string name;
  double width = 0, height = 0;   // cell (m)
  bool gas_enabled = false;
  int nodes_across = -1;          // gas grid nodes across the width
  double restitution = -1;        // (-)
  double density = -1;            // grain material density (kg/m^3)
};
SceneInfo readSceneInfo(const std::filesystem::path &scene_toml);

}  // namespace gg::analysis
