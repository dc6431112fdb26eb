#include "io/snapshot.hpp"

#include <fmt/format.h>

#include <algorithm>

#include "core/columns.hpp"
#include "io/atomic_file.hpp"
#include "io/h5_util.hpp"

namespace gg {

namespace {
constexpr const char *kKind = "gasgrain-snapshot";
constexpr const char *kPartKind = "gasgrain-snapshot-part";  // one rank's grains of a distributed snapshot

std::string xmfName(const std::string &h5) { return h5.substr(0, h5.size() - 3) + ".xmf"; }

std::string dataItem(const std::string &file, const std::string &path, const std::string &dims, const char *type,
                     int precision) {
  return fmt::format(R"(<DataItem Dimensions="{}" NumberType="{}" Precision="{}" Format="HDF">{}:{}</DataItem>)", dims,
                     type, precision, file, path);
}

// The spatial collection (grains as points, fields on the rectilinear node grid) of one snapshot.
std::string gridXml(const SnapshotRecord &r, const std::string &indent) {
  std::string s;
  auto line = [&](const std::string &l) { s += indent + l + "\n"; };
  const std::string n = std::to_string(r.n_grains);
  line(fmt::format(R"(<Grid Name="{}" GridType="Collection" CollectionType="Spatial">)", r.file));
  line(fmt::format(R"(  <Time Value="{}"/>)", r.t));
  line(R"(  <Grid Name="grains" GridType="Uniform">)");
  line(fmt::format(R"(    <Time Value="{}"/>)", r.t));
  line(fmt::format(R"(    <Topology TopologyType="Polyvertex" NumberOfElements="{}" NodesPerElement="1"/>)", n));
  line(R"(    <Geometry GeometryType="X_Y">)");
  line("      " + dataItem(r.file, "/grains/x", n, "Float", 8));
  line("      " + dataItem(r.file, "/grains/y", n, "Float", 8));
  line(R"(    </Geometry>)");
  const struct { const char *name, *type; int prec; } grain_attrs[] = {
      {"r", "Float", 8}, {"vx", "Float", 8}, {"vy", "Float", 8}, {"id", "UInt", 4}, {"label", "Int", 4}};
  for (const auto &a : grain_attrs) {
    line(fmt::format(R"(    <Attribute Name="{}" AttributeType="Scalar" Center="Node">)", a.name));
    line("      " + dataItem(r.file, std::string("/grains/") + a.name, n, a.type, a.prec));
    line(R"(    </Attribute>)");
  }
  line(R"(  </Grid>)");
  if (r.has_fields) {
    const std::string dims = fmt::format("{} {}", r.grid.ny, r.grid.nx);
    line(R"(  <Grid Name="fields" GridType="Uniform">)");
    line(fmt::format(R"(    <Time Value="{}"/>)", r.t));
    line(fmt::format(R"(    <Topology TopologyType="2DRectMesh" Dimensions="{}"/>)", dims));
    line(R"(    <Geometry GeometryType="VXVY">)");
    line("      " + dataItem(r.file, "/fields/x", std::to_string(r.grid.nx), "Float", 8));
    line("      " + dataItem(r.file, "/fields/y", std::to_string(r.grid.ny), "Float", 8));
    line(R"(    </Geometry>)");
    for (const char *f : {"rho2", "p", "ux", "uy"}) {
      line(fmt::format(R"(    <Attribute Name="{}" AttributeType="Scalar" Center="Node">)", f));
      line("      " + dataItem(r.file, std::string("/fields/") + f, dims, "Float", 8));
      line(R"(    </Attribute>)");
    }
    line(R"(  </Grid>)");
  }
  line("</Grid>");
  return s;
}

std::string xdmfDocument(const std::string &body) {
  return "<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf Version=\"2.0\">\n  <Domain>\n" + body +
         "  </Domain>\n</Xdmf>\n";
}
}  // namespace

std::string snapshotFileName(int index) { return fmt::format("snap_{:06d}.h5", index); }
std::string snapshotPartName(int index, int rank) { return fmt::format("parts/snap_{:06d}.r{:05d}.h5", index, rank); }

namespace {

// Grains [0, n) of `g` in id order, column by column as the file stores them.
struct GrainColumns {
  std::vector<double> x, y, vx, vy, r;
  std::vector<uint32_t> id;
  std::vector<int32_t> label;
};

GrainColumns columnsById(const Grains &g, std::size_t n) {
  const std::vector<uint32_t> order = orderByKey(std::span<const uint32_t>(g.id).first(n));
  GrainColumns c;
  for (auto *v : {&c.x, &c.y, &c.vx, &c.vy, &c.r}) v->resize(n);
  c.id.resize(n);
  c.label.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const uint32_t i = order[k];
    c.x[k] = g.x[i].x;
    c.y[k] = g.x[i].y;
    c.vx[k] = g.v[i].x;
    c.vy[k] = g.v[i].y;
    c.r[k] = g.radius[i];
    c.id[k] = g.id[i];
    c.label[k] = g.label[i];
  }
  return c;
}

void writeRootAttributes(hid_t root, const World &w, const char *kind) {
  h5::writeAttribute(root, "kind", std::string(kind));
  h5::writeAttribute(root, "format_version", kSnapshotFormatVersion);
  h5::writeAttribute(root, "t", w.t);
  h5::writeAttribute(root, "step", static_cast<int64_t>(w.step));
  h5::writeAttribute(root, "scene", w.scene.name);
  h5::writeAttribute(root, "cell_width", w.scene.cell.width);
  h5::writeAttribute(root, "cell_height", w.scene.cell.height);
}

void writeGrainColumns(hid_t group, const GrainColumns &c) {
  h5::writeDataset(group, "x", c.x);
  h5::writeDataset(group, "y", c.y);
  h5::writeDataset(group, "vx", c.vx);
  h5::writeDataset(group, "vy", c.vy);
  h5::writeDataset(group, "r", c.r);
  h5::writeDataset(group, "id", c.id);
  h5::writeDataset(group, "label", c.label);
}

void writeFields(hid_t root, const GasPhase &gas) {
  const GasGrid &grid = gas.grid();
  const auto nx = static_cast<hsize_t>(grid.nx), ny = static_cast<hsize_t>(grid.ny);
  h5::Handle fg = h5::createGroup(root, "fields");
  h5::writeAttribute(fg.get(), "l", grid.l);
  h5::writeAttribute(fg.get(), "width", grid.width);
  h5::writeAttribute(fg.get(), "height", grid.height);
  h5::writeDataset2D(fg.get(), "rho2", gas.rho2(), ny, nx);
  h5::writeDataset2D(fg.get(), "p", gas.pressure(), ny, nx);
  h5::writeDataset2D(fg.get(), "ux", gas.ux(), ny, nx);
  h5::writeDataset2D(fg.get(), "uy", gas.uy(), ny, nx);
  std::vector<double> cx(nx), cy(ny);
  for (hsize_t i = 0; i < nx; ++i) cx[i] = (static_cast<double>(i) + 0.5) * grid.l;
  for (hsize_t j = 0; j < ny; ++j) cy[j] = (static_cast<double>(j) + 0.5) * grid.l;
  h5::writeDataset(fg.get(), "x", cx);
  h5::writeDataset(fg.get(), "y", cy);
  fg.close("group fields");
}

SnapshotRecord recordOf(int index, const World &w, std::size_t n_grains) {
  SnapshotRecord rec;
  rec.file = snapshotFileName(index);
  rec.t = w.t;
  rec.step = w.step;
  rec.n_grains = n_grains;
  rec.has_fields = w.gas != nullptr;
  if (rec.has_fields) rec.grid = w.gas->grid();
  return rec;
}

// The snapshot file: root attributes, /grains (written by `grains`), and with gas the fields; then its .xmf.
template <class WriteGrains>
void writeSnapshotFile(const std::filesystem::path &dir, const SnapshotRecord &rec, const World &w, WriteGrains grains) {
  writeAtomically(dir / rec.file, [&](const std::filesystem::path &tmp) {
    h5::ErrorSilencer quiet;
    h5::Handle f = h5::createFile(tmp.string());
    writeRootAttributes(f.get(), w, kKind);
    h5::Handle gr = h5::createGroup(f.get(), "grains");
    h5::writeAttribute(gr.get(), "density", w.grains.density);
    grains(f.get(), gr.get());
    gr.close("group grains");
    if (rec.has_fields) writeFields(f.get(), *w.gas);
    f.close("file " + tmp.string());
  });
  writeTextAtomically(dir / xmfName(rec.file), xdmfDocument(gridXml(rec, "    ")));
}

}  // namespace

SnapshotRecord writeSnapshot(const std::filesystem::path &dir, int index, const World &w) {
  const SnapshotRecord rec = recordOf(index, w, w.grains.size());
  const GrainColumns c = columnsById(w.grains, w.grains.size());
  writeSnapshotFile(dir, rec, w, [&](hid_t, hid_t gr) { writeGrainColumns(gr, c); });
  return rec;
}

void writeSnapshotPart(const std::filesystem::path &dir, int index, int rank, const World &w, std::size_t n_owned) {
  const std::filesystem::path file = dir / snapshotPartName(index, rank);
  std::filesystem::create_directories(file.parent_path());
  const GrainColumns c = columnsById(w.grains, n_owned);
  writeAtomically(file, [&](const std::filesystem::path &tmp) {
    h5::ErrorSilencer quiet;
    h5::Handle f = h5::createFile(tmp.string());
    writeRootAttributes(f.get(), w, kPartKind);
    h5::writeAttribute(f.get(), "rank", static_cast<int64_t>(rank));
    h5::Handle gr = h5::createGroup(f.get(), "grains");
    writeGrainColumns(gr.get(), c);
    gr.close("group grains");
    f.close("file " + tmp.string());
  });
}

SnapshotRecord writeSnapshotIndex(const std::filesystem::path &dir, int index, const World &w,
                                  std::span<const uint64_t> part_sizes) {
  std::vector<h5::VirtualPart> parts;
  std::size_t total = 0;
  for (std::size_t q = 0; q < part_sizes.size(); ++q) {
    parts.push_back({snapshotPartName(index, static_cast<int>(q)), part_sizes[q]});
    total += part_sizes[q];
  }
  const SnapshotRecord rec = recordOf(index, w, total);
  writeSnapshotFile(dir, rec, w, [&](hid_t root, hid_t gr) {
    h5::writeAttribute(root, "parts", static_cast<int64_t>(parts.size()));
    for (const char *name : {"x", "y", "vx", "vy", "r"})
      h5::writeVirtualDataset<double>(gr, name, std::string("/grains/") + name, parts);
    h5::writeVirtualDataset<uint32_t>(gr, "id", "/grains/id", parts);
    h5::writeVirtualDataset<int32_t>(gr, "label", "/grains/label", parts);
  });
  // A resume on fewer ranks leaves no part of an earlier run's snapshot of this number behind.
  for (int q = static_cast<int>(part_sizes.size());; ++q) {
    std::error_code ec;
    if (!std::filesystem::remove(dir / snapshotPartName(index, q), ec)) break;
  }
  return rec;
}

void writeSnapshotSeries(const std::filesystem::path &dir, std::span<const SnapshotRecord> records) {
  std::string body = "    <Grid Name=\"snapshots\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (const SnapshotRecord &r : records) body += gridXml(r, "      ");
  body += "    </Grid>\n";
  writeTextAtomically(dir / "series.xmf", xdmfDocument(body));
}

Snapshot readSnapshot(const std::filesystem::path &file) {
  Snapshot s;
  try {
    h5::ErrorSilencer quiet;
    h5::Handle f = h5::openFileReadOnly(file.string());
    const hid_t root = f.get();
    const int64_t version = h5::readAttributeInt(root, "format_version");
    if (version != kSnapshotFormatVersion)
      throw h5::H5Failure(fmt::format("snapshot format version {}, this gasgrain reads {}", version, kSnapshotFormatVersion));
    s.t = h5::readAttributeDouble(root, "t");
    s.step = h5::readAttributeInt(root, "step");
    h5::Handle gr = h5::openGroup(root, "grains");
    s.x = h5::readDoubles(gr.get(), "x");
    s.y = h5::readDoubles(gr.get(), "y");
    s.vx = h5::readDoubles(gr.get(), "vx");
    s.vy = h5::readDoubles(gr.get(), "vy");
    s.r = h5::readDoubles(gr.get(), "r");
    s.id = h5::readUInt32(gr.get(), "id");
    s.label = h5::readInt32(gr.get(), "label");
    // A distributed snapshot's grains are virtual datasets over its parts: a part that is not there
    // would read as fill values, so each must be.
    for (const std::string &part : h5::virtualSourceFiles(gr.get(), "x")) {
      const std::filesystem::path p = std::filesystem::path(part).is_absolute() ? std::filesystem::path(part) : file.parent_path() / part;
      if (!std::filesystem::exists(p)) throw h5::H5Failure("part " + part + " of the grains is missing (copy snapshots/parts/ with the snapshots)");
    }
    const std::size_t n = s.x.size();
    if (s.y.size() != n || s.vx.size() != n || s.vy.size() != n || s.r.size() != n || s.id.size() != n || s.label.size() != n)
      throw h5::H5Failure("grain arrays of different lengths");
    if (!std::is_sorted(s.id.begin(), s.id.end())) sortColumnsByKey(s.id, s.x, s.y, s.vx, s.vy, s.r, s.label);  // the parts come rank after rank
    s.has_fields = h5::exists(root, "fields");
    if (s.has_fields) {
      h5::Handle fg = h5::openGroup(root, "fields");
      s.grid.l = h5::readAttributeDouble(fg.get(), "l");
      s.grid.width = h5::readAttributeDouble(fg.get(), "width");
      s.grid.height = h5::readAttributeDouble(fg.get(), "height");
      hsize_t rows = 0, cols = 0;
      s.rho2 = h5::readDoubles2D(fg.get(), "rho2", rows, cols);
      s.grid.ny = static_cast<int>(rows);
      s.grid.nx = static_cast<int>(cols);
      for (auto [name, out] : {std::pair{"p", &s.p}, std::pair{"ux", &s.ux}, std::pair{"uy", &s.uy}}) {
        hsize_t r2 = 0, c2 = 0;
        *out = h5::readDoubles2D(fg.get(), name, r2, c2);
        if (r2 != rows || c2 != cols) throw h5::H5Failure(fmt::format("field {} is {} x {}, rho2 is {} x {}", name, r2, c2, rows, cols));
      }
      s.node_x = h5::readDoubles(fg.get(), "x");
      s.node_y = h5::readDoubles(fg.get(), "y");
      if (s.node_x.size() != cols || s.node_y.size() != rows) throw h5::H5Failure("node coordinates do not match the field shape");
    }
  } catch (const h5::H5Failure &e) {
    throw std::runtime_error("snapshot " + file.string() + ": " + e.what());
  }
  return s;
}

}  // namespace gg
