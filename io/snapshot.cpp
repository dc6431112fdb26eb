#include "io/snapshot.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <numeric>

#include "io/atomic_file.hpp"
#include "io/h5_util.hpp"

namespace gg {

namespace {
constexpr const char *kKind = "gasgrain-snapshot";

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

SnapshotRecord writeSnapshot(const std::filesystem::path &dir, int index, const World &w) {
  const Grains &g = w.grains;
  const std::size_t n = g.size();
  std::vector<uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return g.id[a] < g.id[b]; });
  std::vector<double> x(n), y(n), vx(n), vy(n), r(n);
  std::vector<uint32_t> id(n);
  std::vector<int32_t> label(n);
  for (std::size_t k = 0; k < n; ++k) {
    const uint32_t i = order[k];
    x[k] = g.x[i].x;
    y[k] = g.x[i].y;
    vx[k] = g.v[i].x;
    vy[k] = g.v[i].y;
    r[k] = g.radius[i];
    id[k] = g.id[i];
    label[k] = g.label[i];
  }
  SnapshotRecord rec;
  rec.file = snapshotFileName(index);
  rec.t = w.t;
  rec.step = w.step;
  rec.n_grains = n;
  rec.has_fields = w.gas != nullptr;
  if (rec.has_fields) rec.grid = w.gas->grid();

  writeAtomically(dir / rec.file, [&](const std::filesystem::path &tmp) {
    h5::ErrorSilencer quiet;
    h5::Handle f = h5::createFile(tmp.string());
    const hid_t root = f.get();
    h5::writeAttribute(root, "kind", std::string(kKind));
    h5::writeAttribute(root, "format_version", kSnapshotFormatVersion);
    h5::writeAttribute(root, "t", w.t);
    h5::writeAttribute(root, "step", static_cast<int64_t>(w.step));
    h5::writeAttribute(root, "scene", w.scene.name);
    h5::writeAttribute(root, "cell_width", w.scene.cell.width);
    h5::writeAttribute(root, "cell_height", w.scene.cell.height);
    h5::Handle gr = h5::createGroup(root, "grains");
    h5::writeAttribute(gr.get(), "density", g.density);
    h5::writeDataset(gr.get(), "x", x);
    h5::writeDataset(gr.get(), "y", y);
    h5::writeDataset(gr.get(), "vx", vx);
    h5::writeDataset(gr.get(), "vy", vy);
    h5::writeDataset(gr.get(), "r", r);
    h5::writeDataset(gr.get(), "id", id);
    h5::writeDataset(gr.get(), "label", label);
    gr.close("group grains");
    if (rec.has_fields) {
      const GasGrid &grid = rec.grid;
      const auto nx = static_cast<hsize_t>(grid.nx), ny = static_cast<hsize_t>(grid.ny);
      h5::Handle fg = h5::createGroup(root, "fields");
      h5::writeAttribute(fg.get(), "l", grid.l);
      h5::writeAttribute(fg.get(), "width", grid.width);
      h5::writeAttribute(fg.get(), "height", grid.height);
      h5::writeDataset2D(fg.get(), "rho2", w.gas->rho2(), ny, nx);
      h5::writeDataset2D(fg.get(), "p", w.gas->pressure(), ny, nx);
      h5::writeDataset2D(fg.get(), "ux", w.gas->ux(), ny, nx);
      h5::writeDataset2D(fg.get(), "uy", w.gas->uy(), ny, nx);
      std::vector<double> cx(nx), cy(ny);
      for (hsize_t i = 0; i < nx; ++i) cx[i] = (static_cast<double>(i) + 0.5) * grid.l;
      for (hsize_t j = 0; j < ny; ++j) cy[j] = (static_cast<double>(j) + 0.5) * grid.l;
      h5::writeDataset(fg.get(), "x", cx);
      h5::writeDataset(fg.get(), "y", cy);
      fg.close("group fields");
    }
    f.close("file " + tmp.string());
  });
  writeTextAtomically(dir / xmfName(rec.file), xdmfDocument(gridXml(rec, "    ")));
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
    const std::size_t n = s.x.size();
    if (s.y.size() != n || s.vx.size() != n || s.vy.size() != n || s.r.size() != n || s.id.size() != n || s.label.size() != n)
      throw h5::H5Failure("grain arrays of different lengths");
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
