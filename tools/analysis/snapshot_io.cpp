// HDF5 (C API) reader and writer for run snapshots, the series.csv reader and the scene values the
// analysis needs. Every failure names the file and the object.
#include "tools/analysis/snapshot_io.hpp"

#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "core/columns.hpp"

namespace gg::analysis {
namespace {

// Owns one HDF5 handle and closes it with the right function.
class H5Handle {
 public:
  H5Handle(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
  ~H5Handle() {
    if (id_ >= 0) close_(id_);
  }
  H5Handle(const H5Handle &) = delete;
  H5Handle &operator=(const H5Handle &) = delete;
  H5Handle(H5Handle &&o) noexcept : id_(o.id_), close_(o.close_) { o.id_ = -1; }
  H5Handle &operator=(H5Handle &&) = delete;
  hid_t get() const { return id_; }
  bool ok() const { return id_ >= 0; }

 private:
  hid_t id_;
  herr_t (*close_)(hid_t);
};

// HDF5 prints its error stack by default; the analysis reports its own errors instead.
void quietHdf5() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }

[[noreturn]] void fail(const std::filesystem::path &file, const std::string &what) {
  throw std::runtime_error(fmt::format("{}: {}", file.string(), what));
}

bool linkExists(hid_t loc, const char *name) { return H5Lexists(loc, name, H5P_DEFAULT) > 0; }

template <class T>
hid_t memType();
template <>
hid_t memType<double>() { return H5T_NATIVE_DOUBLE; }
template <>
hid_t memType<int64_t>() { return H5T_NATIVE_INT64; }
template <>
hid_t memType<uint32_t>() { return H5T_NATIVE_UINT32; }
template <>
hid_t memType<int32_t>() { return H5T_NATIVE_INT32; }

template <class T>
T readAttribute(const std::filesystem::path &file, hid_t loc, const char *name) {
  if (H5Aexists(loc, name) <= 0) fail(file, fmt::format("attribute '{}' missing", name));
  H5Handle a(H5Aopen(loc, name, H5P_DEFAULT), H5Aclose);
  T value{};
  if (!a.ok() || H5Aread(a.get(), memType<T>(), &value) < 0)
    fail(file, fmt::format("attribute '{}' unreadable", name));
  return value;
}

// Reads a dataset of any rank into a flat vector; dims receives its shape.
template <class T>
std::vector<T> readDataset(const std::filesystem::path &file, hid_t loc, const char *name,
                           std::vector<hsize_t> *dims_out = nullptr) {
  if (!linkExists(loc, name)) fail(file, fmt::format("dataset '{}' missing", name));
  H5Handle d(H5Dopen2(loc, name, H5P_DEFAULT), H5Dclose);
  if (!d.ok()) fail(file, fmt::format("dataset '{}' cannot be opened", name));
  H5Handle space(H5Dget_space(d.get()), H5Sclose);
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0) fail(file, fmt::format("dataset '{}': bad dataspace", name));
  std::vector<hsize_t> dims(std::size_t(std::max(rank, 0)));
  if (rank > 0) H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr);
  hsize_t n = 1;
  for (hsize_t v : dims) n *= v;
  std::vector<T> out(n);
  if (n > 0 && H5Dread(d.get(), memType<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0)
    fail(file, fmt::format("dataset '{}' unreadable as the expected type", name));
  if (dims_out) *dims_out = dims;
  return out;
}

template <class T>
void writeAttribute(const std::filesystem::path &file, hid_t loc, const char *name, T value) {
  H5Handle space(H5Screate(H5S_SCALAR), H5Sclose);
  H5Handle a(H5Acreate2(loc, name, memType<T>(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (!a.ok() || H5Awrite(a.get(), memType<T>(), &value) < 0)
    fail(file, fmt::format("cannot write attribute '{}'", name));
}

template <class T>
void writeDataset(const std::filesystem::path &file, hid_t loc, const char *name, const std::vector<T> &data,
                  std::vector<hsize_t> dims) {
  H5Handle space(H5Screate_simple(int(dims.size()), dims.data(), nullptr), H5Sclose);
  H5Handle d(H5Dcreate2(loc, name, memType<T>(), space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
             H5Dclose);
  if (!d.ok() || (!data.empty() && H5Dwrite(d.get(), memType<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT,
                                            data.data()) < 0))
    fail(file, fmt::format("cannot write dataset '{}'", name));
}

H5Handle openFile(const std::filesystem::path &file) {
  quietHdf5();
  H5Handle f(H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!f.ok()) fail(file, "cannot open as HDF5");
  return f;
}

Field2D readField(const std::filesystem::path &file, hid_t group, const char *name) {
  std::vector<hsize_t> dims;
  Field2D f;
  f.v = readDataset<double>(file, group, name, &dims);
  if (dims.size() != 2) fail(file, fmt::format("/fields/{}: expected 2-D [ny][nx], rank {}", name, dims.size()));
  f.ny = int(dims[0]);
  f.nx = int(dims[1]);
  return f;
}

// A distributed run's snapshot maps its grains from one part file per rank (HDF5 virtual datasets);
// HDF5 reads a part that is not there as fill values, so every part must be.
void checkVirtualSources(const std::filesystem::path &file, hid_t group, const char *name) {
  H5Handle d(H5Dopen2(group, name, H5P_DEFAULT), H5Dclose);
  H5Handle dcpl(d.ok() ? H5Dget_create_plist(d.get()) : -1, H5Pclose);
  if (!dcpl.ok() || H5Pget_layout(dcpl.get()) != H5D_VIRTUAL) return;
  size_t count = 0;
  H5Pget_virtual_count(dcpl.get(), &count);
  for (size_t k = 0; k < count; ++k) {
    const ssize_t len = H5Pget_virtual_filename(dcpl.get(), k, nullptr, 0);
    std::string part(std::size_t(std::max<ssize_t>(len, 0)) + 1, '\0');
    if (len > 0) H5Pget_virtual_filename(dcpl.get(), k, part.data(), part.size());
    part.resize(std::size_t(std::max<ssize_t>(len, 0)));
    const std::filesystem::path p = std::filesystem::path(part).is_absolute() ? std::filesystem::path(part) : file.parent_path() / part;
    if (!std::filesystem::exists(p))
      fail(file, fmt::format("part {} of the grains is missing (copy snapshots/parts/ with the snapshots)", part));
  }
}

}  // namespace

SnapshotHeader readSnapshotHeader(const std::filesystem::path &file) {
  H5Handle f = openFile(file);
  SnapshotHeader h;
  h.path = file;
  h.t = readAttribute<double>(file, f.get(), "t");
  h.step = readAttribute<int64_t>(file, f.get(), "step");
  h.has_fields = linkExists(f.get(), "fields");
  return h;
}

std::vector<SnapshotHeader> listSnapshots(const std::filesystem::path &run_dir) {
  std::vector<SnapshotHeader> out;
  const auto dir = run_dir / "snapshots";
  if (!std::filesystem::is_directory(dir)) return out;
  for (const auto &e : std::filesystem::directory_iterator(dir)) {
    const auto name = e.path().filename().string();
    if (e.is_regular_file() && name.rfind("snap_", 0) == 0 && e.path().extension() == ".h5")
      out.push_back(readSnapshotHeader(e.path()));
  }
  std::sort(out.begin(), out.end(), [](const SnapshotHeader &a, const SnapshotHeader &b) {
    return a.t != b.t ? a.t < b.t : a.step < b.step;
  });
  return out;
}

Snapshot readSnapshot(const std::filesystem::path &file, bool read_fields) {
  H5Handle f = openFile(file);
  Snapshot s;
  s.path = file;
  s.t = readAttribute<double>(file, f.get(), "t");
  s.step = readAttribute<int64_t>(file, f.get(), "step");
  if (H5Aexists(f.get(), "cell_width") > 0) s.cell_width = readAttribute<double>(file, f.get(), "cell_width");
  if (H5Aexists(f.get(), "cell_height") > 0) s.cell_height = readAttribute<double>(file, f.get(), "cell_height");

  if (!linkExists(f.get(), "grains")) fail(file, "group '/grains' missing");
  H5Handle g(H5Gopen2(f.get(), "grains", H5P_DEFAULT), H5Gclose);
  auto &gr = s.grains;
  gr.x = readDataset<double>(file, g.get(), "x");
  gr.y = readDataset<double>(file, g.get(), "y");
  gr.r = readDataset<double>(file, g.get(), "r");
  const std::size_t n = gr.x.size();
  if (gr.y.size() != n || gr.r.size() != n) fail(file, "/grains: x, y, r differ in length");
  // Velocities, ids and labels are optional for the analysis; fill defaults where absent.
  gr.vx = linkExists(g.get(), "vx") ? readDataset<double>(file, g.get(), "vx") : std::vector<double>(n, 0.0);
  gr.vy = linkExists(g.get(), "vy") ? readDataset<double>(file, g.get(), "vy") : std::vector<double>(n, 0.0);
  gr.label = linkExists(g.get(), "label") ? readDataset<int32_t>(file, g.get(), "label")
                                          : std::vector<int32_t>(n, -1);
  if (linkExists(g.get(), "id")) {
    gr.id = readDataset<uint32_t>(file, g.get(), "id");
  } else {
    gr.id.resize(n);
    for (std::size_t i = 0; i < n; ++i) gr.id[i] = uint32_t(i);
  }
  if (gr.vx.size() != n || gr.vy.size() != n || gr.label.size() != n || gr.id.size() != n)
    fail(file, "/grains: datasets differ in length");
  checkVirtualSources(file, g.get(), "x");
  if (!std::is_sorted(gr.id.begin(), gr.id.end())) sortColumnsByKey(gr.id, gr.x, gr.y, gr.vx, gr.vy, gr.r, gr.label);  // a distributed run's parts, rank after rank

  if (read_fields && linkExists(f.get(), "fields")) {
    H5Handle fg(H5Gopen2(f.get(), "fields", H5P_DEFAULT), H5Gclose);
    auto &fl = s.fields;
    fl.present = true;
    fl.l = readAttribute<double>(file, fg.get(), "l");
    fl.width = readAttribute<double>(file, fg.get(), "width");
    fl.height = readAttribute<double>(file, fg.get(), "height");
    fl.x = readDataset<double>(file, fg.get(), "x");
    fl.y = readDataset<double>(file, fg.get(), "y");
    fl.rho2 = readField(file, fg.get(), "rho2");
    fl.p = linkExists(fg.get(), "p") ? readField(file, fg.get(), "p") : Field2D{};
    fl.ux = linkExists(fg.get(), "ux") ? readField(file, fg.get(), "ux") : Field2D{};
    fl.uy = linkExists(fg.get(), "uy") ? readField(file, fg.get(), "uy") : Field2D{};
    const int nx = fl.rho2.nx, ny = fl.rho2.ny;
    if (int(fl.x.size()) != nx || int(fl.y.size()) != ny)
      fail(file, fmt::format("/fields: x has {} and y {} nodes, rho2 is [{}][{}]", fl.x.size(), fl.y.size(),
                             ny, nx));
    for (const Field2D *fp : {&fl.p, &fl.ux, &fl.uy})
      if (!fp->empty() && (fp->nx != nx || fp->ny != ny)) fail(file, "/fields: fields differ in shape");
  }
  return s;
}

void writeSnapshot(const std::filesystem::path &file, const Snapshot &s) {
  if (file.has_parent_path()) std::filesystem::create_directories(file.parent_path());
  quietHdf5();
  H5Handle f(H5Fcreate(file.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose);
  if (!f.ok()) fail(file, "cannot create");
  writeAttribute<double>(file, f.get(), "t", s.t);
  writeAttribute<int64_t>(file, f.get(), "step", s.step);
  writeAttribute<int64_t>(file, f.get(), "format_version", 1);
  if (s.cell_width > 0) writeAttribute<double>(file, f.get(), "cell_width", s.cell_width);
  if (s.cell_height > 0) writeAttribute<double>(file, f.get(), "cell_height", s.cell_height);
  {
    H5Handle g(H5Gcreate2(f.get(), "grains", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
    const auto &gr = s.grains;
    const std::vector<hsize_t> n{hsize_t(gr.size())};
    writeDataset(file, g.get(), "x", gr.x, n);
    writeDataset(file, g.get(), "y", gr.y, n);
    writeDataset(file, g.get(), "vx", gr.vx.empty() ? std::vector<double>(gr.size(), 0.0) : gr.vx, n);
    writeDataset(file, g.get(), "vy", gr.vy.empty() ? std::vector<double>(gr.size(), 0.0) : gr.vy, n);
    writeDataset(file, g.get(), "r", gr.r, n);
    std::vector<uint32_t> id = gr.id;
    if (id.empty())
      for (std::size_t i = 0; i < gr.size(); ++i) id.push_back(uint32_t(i));
    writeDataset(file, g.get(), "id", id, n);
    writeDataset(file, g.get(), "label", gr.label.empty() ? std::vector<int32_t>(gr.size(), -1) : gr.label, n);
  }
  if (s.fields.present) {
    const auto &fl = s.fields;
    H5Handle g(H5Gcreate2(f.get(), "fields", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
    writeAttribute<double>(file, g.get(), "l", fl.l);
    writeAttribute<double>(file, g.get(), "width", fl.width);
    writeAttribute<double>(file, g.get(), "height", fl.height);
    writeDataset(file, g.get(), "x", fl.x, {hsize_t(fl.x.size())});
    writeDataset(file, g.get(), "y", fl.y, {hsize_t(fl.y.size())});
    const std::vector<hsize_t> dims{hsize_t(fl.rho2.ny), hsize_t(fl.rho2.nx)};
    writeDataset(file, g.get(), "rho2", fl.rho2.v, dims);
    const Field2D zero(fl.rho2.nx, fl.rho2.ny, 0.0);
    writeDataset(file, g.get(), "p", fl.p.empty() ? zero.v : fl.p.v, dims);
    writeDataset(file, g.get(), "ux", fl.ux.empty() ? zero.v : fl.ux.v, dims);
    writeDataset(file, g.get(), "uy", fl.uy.empty() ? zero.v : fl.uy.v, dims);
  }
}

Series readSeriesCsv(const std::filesystem::path &file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot open", file.string()));
  Series s;
  std::string line;
  bool have_header = false;
  std::size_t line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const auto first = line.find_first_not_of(" \t");
    if (first == std::string::npos || line[first] == '#') continue;
    std::vector<std::string> cells;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) {
      const auto b = cell.find_first_not_of(" \t"), e = cell.find_last_not_of(" \t");
      cells.push_back(b == std::string::npos ? std::string{} : cell.substr(b, e - b + 1));
    }
    if (!have_header) {
      s.names = cells;
      for (const auto &nm : cells) s.columns[nm];
      have_header = true;
      continue;
    }
    if (cells.size() != s.names.size())
      throw std::runtime_error(fmt::format("{}:{}: {} values for {} columns", file.string(), line_no,
                                           cells.size(), s.names.size()));
    for (std::size_t c = 0; c < cells.size(); ++c) {
      double v = std::numeric_limits<double>::quiet_NaN();
      try {
        std::size_t used = 0;
        if (!cells[c].empty()) v = std::stod(cells[c], &used);
      } catch (const std::exception &) {
        // keep NaN: a non-numeric cell (e.g. "nan" spelled otherwise) is treated as missing
      }
      s.columns[s.names[c]].push_back(v);
    }
  }
  if (!have_header) throw std::runtime_error(fmt::format("{}: no header row", file.string()));
  return s;
}

SceneInfo readSceneInfo(const std::filesystem::path &scene_toml) {
  SceneInfo info;
  if (!std::filesystem::exists(scene_toml)) return info;
  toml::table tbl;
  try {
    tbl = toml::parse_file(scene_toml.string());
  } catch (const toml::parse_error &e) {
    throw std::runtime_error(fmt::format("{}: {}", scene_toml.string(), e.description()));
  }
  info.found = true;
  info.name = tbl["name"].value_or(std::string{});
  info.width = tbl["cell"]["width"].value_or(0.0);
  info.height = tbl["cell"]["height"].value_or(0.0);
  info.gas_enabled = tbl["gas"]["enabled"].value_or(false);
  info.nodes_across = int(tbl["gas"]["nodes_across"].value_or(int64_t{-1}));
  info.restitution = tbl["contacts"]["restitution"].value_or(-1.0);
  info.density = tbl["grains"]["density"].value_or(-1.0);
  return info;
}

}  // namespace gg::analysis
