#include "io/packing_file.hpp"

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <iostream>

#include "io/atomic_file.hpp"
#include "io/h5_util.hpp"
#include "io/scene_file.hpp"
#include "engine/setup.hpp"
#include "engine/world.hpp"

namespace gg {

namespace {
constexpr const char *kKind = "gasgrain-packing";
// HDF5 keeps attributes compact (< 64 KiB) in the default file format; longer scene texts are not stored.
constexpr std::size_t kMaxAttributeText = 60000;
}  // namespace

Packing packingFromWorld(const World &w, const PackingReport &rep, uint64_t scene_text_hash, bool with_velocity) {
  const Scene &s = w.scene;
  Packing p;
  p.grains.density = s.grains.density;
  for (std::size_t i = 0; i < w.grains.size(); ++i)
    p.grains.add(w.grains.x[i], w.grains.radius[i], with_velocity ? w.grains.v[i] : Vec2{});
  p.has_velocity = with_velocity;
  for (const ContactRow &r : w.contacts.rows) {
    p.contacts.i.push_back(r.i);
    p.contacts.j.push_back(r.j);
    p.contacts.p.push_back(r.p);
  }
  PackingMeta &m = p.meta;
  m.cell_width = s.cell.width;
  m.cell_height = s.cell.height;
  m.density = s.grains.density;
  m.seed = s.grains.seed;
  m.count = w.grains.size();
  m.d_min = s.grains.d_min;
  m.d_max = s.grains.d_max;
  m.source_scene = s.name;
  m.scene_text_hash = scene_text_hash;
  m.scene_toml = sceneToToml(s);
  m.packing_fraction = rep.packing_fraction;
  m.column_height = rep.column_height;
  m.settle_time = rep.t;
  m.settle_steps = rep.steps;
  m.at_rest = rep.at_rest;
  return p;
}

void savePacking(const std::filesystem::path &path, const Packing &p) {
  const std::size_t n = p.grains.size();
  if (p.contacts.i.size() != p.contacts.j.size() || p.contacts.i.size() != p.contacts.p.size())
    throw PackingFileError(fmt::format("packing file {}: contact arrays of different lengths", path.string()));
  std::vector<double> x(n), y(n), r(n), vx(n), vy(n);
  for (std::size_t k = 0; k < n; ++k) {
    x[k] = p.grains.x[k].x;
    y[k] = p.grains.x[k].y;
    r[k] = p.grains.radius[k];
    vx[k] = p.grains.v[k].x;
    vy[k] = p.grains.v[k].y;
  }
  try {
    writeAtomically(path, [&](const std::filesystem::path &tmp) {
      h5::ErrorSilencer quiet;
      h5::Handle f = h5::createFile(tmp.string());
      const hid_t root = f.get();
      const PackingMeta &m = p.meta;
      h5::writeAttribute(root, "kind", std::string(kKind));
      h5::writeAttribute(root, "format_version", kPackingFormatVersion);
      h5::writeAttribute(root, "cell_width", m.cell_width);
      h5::writeAttribute(root, "cell_height", m.cell_height);
      h5::writeAttribute(root, "density", m.density);
      h5::writeAttribute(root, "seed", m.seed);
      h5::writeAttribute(root, "count", static_cast<uint64_t>(n));
      h5::writeAttribute(root, "d_min", m.d_min);
      h5::writeAttribute(root, "d_max", m.d_max);
      h5::writeAttribute(root, "source_scene", m.source_scene);
      h5::writeAttribute(root, "scene_text_hash", m.scene_text_hash);
      h5::writeAttribute(root, "scene_toml", m.scene_toml.size() <= kMaxAttributeText ? m.scene_toml : std::string());
      h5::writeAttribute(root, "packing_fraction", m.packing_fraction);
      h5::writeAttribute(root, "column_height", m.column_height);
      h5::writeAttribute(root, "settle_time", m.settle_time);
      h5::writeAttribute(root, "settle_steps", m.settle_steps);
      h5::writeAttribute(root, "at_rest", static_cast<int64_t>(m.at_rest ? 1 : 0));
      h5::writeDataset(root, "x", x);
      h5::writeDataset(root, "y", y);
      h5::writeDataset(root, "r", r);
      if (p.has_velocity) {
        h5::writeDataset(root, "vx", vx);
        h5::writeDataset(root, "vy", vy);
      }
      h5::Handle c = h5::createGroup(root, "contacts");
      h5::writeDataset(c.get(), "i", p.contacts.i);
      h5::writeDataset(c.get(), "j", p.contacts.j);
      h5::writeDataset(c.get(), "p", p.contacts.p);
      c.close("group contacts");
      f.close("file " + tmp.string());
    });
  } catch (const std::exception &e) {
    throw PackingFileError(fmt::format("packing file {}: {}", path.string(), e.what()));
  }
}

Packing loadPacking(const std::filesystem::path &path) {
  const std::string where = "packing file " + path.string();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw PackingFileError(where + ": no such file");
  Packing p;
  try {
    h5::ErrorSilencer quiet;
    h5::Handle f = h5::openFileReadOnly(path.string());
    const hid_t root = f.get();
    if (!h5::hasAttribute(root, "format_version"))
      throw PackingFileError("not a gasgrain packing file (no format_version attribute)");
    const int64_t version = h5::readAttributeInt(root, "format_version");
    if (version != kPackingFormatVersion)
      throw PackingFileError(fmt::format("format version {}, this gasgrain reads version {} (remake it with gasgrain pack)",
                                         version, kPackingFormatVersion));
    PackingMeta &m = p.meta;
    m.format_version = version;
    m.cell_width = h5::readAttributeDouble(root, "cell_width");
    m.cell_height = h5::readAttributeDouble(root, "cell_height");
    m.density = h5::readAttributeDouble(root, "density");
    m.seed = h5::readAttributeUInt(root, "seed");
    m.count = h5::readAttributeUInt(root, "count");
    m.d_min = h5::readAttributeDouble(root, "d_min");
    m.d_max = h5::readAttributeDouble(root, "d_max");
    m.source_scene = h5::readAttributeString(root, "source_scene");
    m.scene_text_hash = h5::readAttributeUInt(root, "scene_text_hash");
    m.scene_toml = h5::readAttributeString(root, "scene_toml");
    m.packing_fraction = h5::readAttributeDouble(root, "packing_fraction");
    m.column_height = h5::readAttributeDouble(root, "column_height");
    m.settle_time = h5::readAttributeDouble(root, "settle_time");
    m.settle_steps = h5::readAttributeInt(root, "settle_steps");
    m.at_rest = h5::readAttributeInt(root, "at_rest") != 0;

    const std::vector<double> x = h5::readDoubles(root, "x"), y = h5::readDoubles(root, "y"), r = h5::readDoubles(root, "r");
    auto sameLength = [&](std::size_t len, const char *name) {
      if (len != m.count)
        throw PackingFileError(fmt::format("dataset '{}' has {} entries, the file says count = {}", name, len, m.count));
    };
    sameLength(x.size(), "x");
    sameLength(y.size(), "y");
    sameLength(r.size(), "r");
    std::vector<double> vx, vy;
    p.has_velocity = h5::exists(root, "vx") || h5::exists(root, "vy");
    if (p.has_velocity) {
      vx = h5::readDoubles(root, "vx");
      vy = h5::readDoubles(root, "vy");
      sameLength(vx.size(), "vx");
      sameLength(vy.size(), "vy");
    }
    h5::Handle c = h5::openGroup(root, "contacts");
    p.contacts.i = h5::readInt32(c.get(), "i");
    p.contacts.j = h5::readInt32(c.get(), "j");
    p.contacts.p = h5::readDoubles(c.get(), "p");
    const std::size_t nc = p.contacts.i.size();
    if (p.contacts.j.size() != nc || p.contacts.p.size() != nc)
      throw PackingFileError(fmt::format("contact arrays i, j, p have different lengths ({}, {}, {})", nc,
                                         p.contacts.j.size(), p.contacts.p.size()));
    const auto n = static_cast<int64_t>(m.count);
    for (std::size_t k = 0; k < nc; ++k) {
      const int32_t i = p.contacts.i[k], j = p.contacts.j[k];
      if (i < 0 || i >= n || j < kWallTop || j >= n)
        throw PackingFileError(fmt::format("contact {} has grain indices ({}, {}) outside [0, {}) (walls -1..-4)", k, i, j, n));
    }
    p.grains.density = m.density;
    for (std::size_t k = 0; k < m.count; ++k)
      p.grains.add({x[k], y[k]}, r[k], p.has_velocity ? Vec2{vx[k], vy[k]} : Vec2{});
  } catch (const PackingFileError &e) {
    throw PackingFileError(where + ": " + e.what());
  } catch (const h5::H5Failure &e) {
    throw PackingFileError(where + ": " + e.what());
  }
  return p;
}

}  // namespace gg
