// Packing files: bit-identical round trip, refusal of truncated / wrong-version / malformed files,
// initialGrains dispatch and the "@name" packing cache.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "io/h5_util.hpp"
#include "io/packing_file.hpp"
#include "tools/driver/initial_grains.hpp"
#include "io/scene_file.hpp"
#include "engine/setup.hpp"
#include "engine/world.hpp"
#include "tests/test_support.hpp"

namespace gg {
namespace {

namespace fs = std::filesystem;

// A fresh directory per test, removed afterwards.
using gg::testing_support::TempDir;

Packing samplePacking(std::size_t n, bool velocity) {
  Packing p;
  p.grains.density = 1050;
  for (std::size_t k = 0; k < n; ++k) {
    // Values with full mantissas (1/3, 1/7 multiples) so a lossy path would show.
    const double x = 1e-3 + (static_cast<double>(k) / 3.0) * 1e-4, y = 1e-3 + (static_cast<double>(k % 7) / 7.0) * 1e-4;
    p.grains.add({x, y}, 63e-6 + k * 1e-9 / 3.0, velocity ? Vec2{k / 11.0, -1.0 / (k + 3.0)} : Vec2{});
  }
  p.has_velocity = velocity;
  for (std::size_t k = 0; k + 1 < n; ++k) {
    p.contacts.i.push_back(static_cast<int32_t>(k));
    p.contacts.j.push_back(k % 5 == 0 ? kWallBottom : static_cast<int32_t>(k + 1));
    p.contacts.p.push_back(1e-9 * (k + 1) / 3.0);
  }
  PackingMeta &m = p.meta;
  m.cell_width = 0.014;
  m.cell_height = 0.017;
  m.density = 1050;
  m.seed = 12345678901234ull;
  m.count = n;
  m.d_min = 126e-6;
  m.d_max = 154e-6;
  m.source_scene = "pack-test";
  m.scene_text_hash = 0xfedcba9876543210ull;
  m.scene_toml = "name = \"pack-test\"\n";
  m.packing_fraction = 0.8312345678;
  m.column_height = 0.01301234567;
  m.settle_time = 0.123;
  m.settle_steps = 12300;
  m.at_rest = true;
  return p;
}

template <class T>
bool bitEqual(const std::vector<T> &a, const std::vector<T> &b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

std::string errorOf(const fs::path &file) {
  try {
    loadPacking(file);
  } catch (const PackingFileError &e) {
    return e.what();
  }
  return {};
}

TEST(PackingFile, RoundTripIsBitIdentical) {
  TempDir dir("pack_roundtrip");
  const Packing p = samplePacking(257, true);
  const fs::path f = dir.path / "p.h5";
  savePacking(f, p);
  const Packing q = loadPacking(f);
  EXPECT_TRUE(bitEqual(p.grains.x, q.grains.x));
  EXPECT_TRUE(bitEqual(p.grains.v, q.grains.v));
  EXPECT_TRUE(bitEqual(p.grains.radius, q.grains.radius));
  EXPECT_TRUE(bitEqual(p.contacts.i, q.contacts.i));
  EXPECT_TRUE(bitEqual(p.contacts.j, q.contacts.j));
  EXPECT_TRUE(bitEqual(p.contacts.p, q.contacts.p));
  EXPECT_TRUE(q.has_velocity);
  const PackingMeta &a = p.meta, &b = q.meta;
  EXPECT_EQ(b.format_version, kPackingFormatVersion);
  EXPECT_EQ(a.cell_width, b.cell_width);
  EXPECT_EQ(a.cell_height, b.cell_height);
  EXPECT_EQ(a.density, b.density);
  EXPECT_EQ(a.seed, b.seed);
  EXPECT_EQ(b.count, 257u);
  EXPECT_EQ(a.d_min, b.d_min);
  EXPECT_EQ(a.d_max, b.d_max);
  EXPECT_EQ(a.source_scene, b.source_scene);
  EXPECT_EQ(a.scene_text_hash, b.scene_text_hash);
  EXPECT_EQ(a.scene_toml, b.scene_toml);
  EXPECT_EQ(a.packing_fraction, b.packing_fraction);
  EXPECT_EQ(a.column_height, b.column_height);
  EXPECT_EQ(a.settle_time, b.settle_time);
  EXPECT_EQ(a.settle_steps, b.settle_steps);
  EXPECT_EQ(a.at_rest, b.at_rest);
  // No temporary file left beside it.
  EXPECT_EQ(std::distance(fs::directory_iterator(dir.path), fs::directory_iterator()), 1);
}

TEST(PackingFile, WithoutVelocitiesAndEmpty) {
  TempDir dir("pack_novel");
  savePacking(dir.path / "a.h5", samplePacking(10, false));
  const Packing a = loadPacking(dir.path / "a.h5");
  EXPECT_FALSE(a.has_velocity);
  for (const Vec2 &v : a.grains.v) EXPECT_EQ(v.x, 0.0);
  savePacking(dir.path / "e.h5", samplePacking(0, false));
  EXPECT_EQ(loadPacking(dir.path / "e.h5").grains.size(), 0u);
}

TEST(PackingFile, TruncatedFileIsRefused) {
  TempDir dir("pack_trunc");
  const fs::path f = dir.path / "p.h5";
  savePacking(f, samplePacking(2000, true));
  const auto size = fs::file_size(f);
  for (auto keep : {size / 2, size - 100, std::uintmax_t(100)}) {
    const fs::path t = dir.path / "t.h5";
    fs::copy_file(f, t, fs::copy_options::overwrite_existing);
    fs::resize_file(t, keep);
    const std::string err = errorOf(t);
    EXPECT_FALSE(err.empty()) << "a file truncated to " << keep << " of " << size << " bytes was accepted";
    EXPECT_NE(err.find(t.string()), std::string::npos) << err;
  }
}

TEST(PackingFile, WrongVersionIsRefused) {
  TempDir dir("pack_version");
  const fs::path f = dir.path / "p.h5";
  savePacking(f, samplePacking(20, true));
  {
    h5::ErrorSilencer quiet;
    h5::Handle file(H5Fopen(f.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
    ASSERT_TRUE(file.valid());
    ASSERT_GE(H5Adelete(file.get(), "format_version"), 0);
    h5::writeAttribute(file.get(), "format_version", int64_t{99});
  }
  const std::string err = errorOf(f);
  EXPECT_NE(err.find("format version 99"), std::string::npos) << err;
}

TEST(PackingFile, MismatchedShapesAreRefused) {
  TempDir dir("pack_shape");
  const fs::path f = dir.path / "p.h5";
  savePacking(f, samplePacking(20, true));
  {
    h5::ErrorSilencer quiet;
    h5::Handle file(H5Fopen(f.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
    ASSERT_GE(H5Ldelete(file.get(), "r", H5P_DEFAULT), 0);
    const std::vector<double> r(19, 60e-6);
    h5::writeDataset(file.get(), "r", r);
  }
  const std::string err = errorOf(f);
  EXPECT_NE(err.find("'r' has 19 entries"), std::string::npos) << err;
}

TEST(PackingFile, BadContactIndexIsRefused) {
  TempDir dir("pack_contact");
  Packing p = samplePacking(20, true);
  p.contacts.j[3] = 20;  // one past the last grain
  savePacking(dir.path / "p.h5", p);
  EXPECT_NE(errorOf(dir.path / "p.h5").find("contact 3"), std::string::npos);
}

TEST(PackingFile, OtherFilesAreRefused) {
  TempDir dir("pack_other");
  {
    std::ofstream(dir.path / "text.h5") << "not hdf5\n";
  }
  EXPECT_NE(errorOf(dir.path / "text.h5").find("not an HDF5 file"), std::string::npos);
  {
    h5::Handle file = h5::createFile((dir.path / "plain.h5").string());
  }
  EXPECT_NE(errorOf(dir.path / "plain.h5").find("not a gasgrain packing file"), std::string::npos);
  EXPECT_NE(errorOf(dir.path / "missing.h5").find("no such file"), std::string::npos);
}

TEST(PackingFile, InitialGrainsLoadsAndPlaces) {
  TempDir dir("pack_initial");
  Packing p = samplePacking(30, true);
  savePacking(dir.path / "p.h5", p);
  Scene s;
  s.cell = {0.014, 0.017};
  s.grains.source = GrainSource::Packing;
  s.grains.packing_file = (dir.path / "p.h5").string();
  s.grains.transform = PackingTransform::Flip;
  const Grains g = initialGrains(s, nullptr);
  ASSERT_EQ(g.size(), 30u);
  for (std::size_t i = 0; i < g.size(); ++i) {
    EXPECT_EQ(g.x[i].x, s.cell.width - p.grains.x[i].x);
    EXPECT_EQ(g.x[i].y, s.cell.height - p.grains.x[i].y);
    EXPECT_EQ(g.v[i].x, 0.0);  // placement zeroes velocities
    EXPECT_EQ(g.id[i], i);
  }
  s.grains.source = GrainSource::Lattice;  // other sources go to generateGrains
  s.grains.count = 12;
  EXPECT_EQ(initialGrains(s, nullptr).size(), 12u);
}

// Interface B (flip-trim) and the crop (remove_above) drop grains: what is left is exactly the grains
// below the cut, flipped, with nothing left over (a subset permutation once kept the old length and
// padded with zero-diameter grains, which validation then refused).
TEST(PackingFile, TrimAndCropKeepOnlyTheGrainsBelowTheCut) {
  TempDir dir("pack_trim");
  const Packing p = samplePacking(30, true);
  savePacking(dir.path / "p.h5", p);
  double top = 0;
  for (std::size_t i = 0; i < p.grains.size(); ++i) top = std::max(top, p.grains.x[i].y + p.grains.radius[i]);
  Scene s;
  s.cell = {0.014, 0.017};
  s.grains.source = GrainSource::Packing;
  s.grains.packing_file = (dir.path / "p.h5").string();
  for (const bool crop : {false, true}) {
    SCOPED_TRACE(crop ? "remove_above" : "flip-trim");
    const double cut = 1.04e-3;  // inside the sample's centres' range, 1.0 to 1.086 mm
    s.grains.transform = crop ? PackingTransform::None : PackingTransform::FlipTrim;
    s.grains.trim_depth = crop ? 0.0 : top - cut;
    s.grains.remove_above = crop ? cut : 0.0;
    std::size_t below = 0;
    for (std::size_t i = 0; i < p.grains.size(); ++i) below += p.grains.x[i].y <= cut;
    ASSERT_GT(below, 0u);
    ASSERT_LT(below, p.grains.size()) << "the cut must remove some grains";
    const Grains g = initialGrains(s, nullptr);
    ASSERT_EQ(g.size(), below);
    EXPECT_EQ(g.v.size(), below);
    EXPECT_EQ(g.radius.size(), below);
    EXPECT_EQ(g.inv_mass.size(), below);
    EXPECT_EQ(g.label.size(), below);
    EXPECT_EQ(g.id.size(), below);
    for (std::size_t i = 0; i < g.size(); ++i) {
      EXPECT_GT(g.radius[i], 0.0) << "grain " << i;
      EXPECT_GT(g.inv_mass[i], 0.0) << "grain " << i;
      const double y_before = crop ? g.x[i].y : s.cell.height - g.x[i].y;
      EXPECT_LE(y_before, cut) << "grain " << i;
    }
  }
}

TEST(PackingFile, InitialGrainsNamesTheField) {
  Scene s;
  s.grains.source = GrainSource::Packing;
  s.grains.packing_file = "/nonexistent/packing.h5";
  try {
    initialGrains(s, nullptr);
    FAIL() << "a missing packing file was accepted";
  } catch (const SceneError &e) {
    EXPECT_EQ(e.field, "grains.packing_file");
    EXPECT_NE(std::string(e.what()).find("no such file"), std::string::npos) << e.what();
  }
  s.grains.packing_file = "@no-such-builtin-scene";
  EXPECT_THROW(initialGrains(s, nullptr), SceneError);
}

// A packing scene that settles in a few hundred steps: a touching lattice near the floor with a loose
// rest criterion.
std::string tinyPackingScene(int count) {
  return "name = \"tiny-pack\"\n"
         "[cell]\nwidth = 0.002\nheight = 0.002\n"
         "[grains]\nsource = \"lattice\"\ncount = " +
         std::to_string(count) +
         "\nlattice_spacing = 1.02\n"
         "[rain]\nrest_speed = 1.0\nmax_time = 0.01\n"
         "[time]\nh = 1e-5\nend = 0.01\n";
}

TEST(PackingCache, MadeOnceThenReusedThenRemadeWhenStale) {
  TempDir dir("pack_cache");
  const fs::path cache = dir.path / "packings" / "tiny-pack.h5";
  std::ostringstream log1, log2, log3;
  const Packing a = cachedPacking("tiny-pack", tinyPackingScene(40), cache, &log1);
  EXPECT_TRUE(fs::exists(cache));
  EXPECT_EQ(a.grains.size(), 40u);
  EXPECT_NE(log1.str().find("is missing"), std::string::npos) << log1.str();
  EXPECT_NE(log1.str().find(" s wall"), std::string::npos) << log1.str();

  const Packing b = cachedPacking("tiny-pack", tinyPackingScene(40), cache, &log2);
  EXPECT_TRUE(log2.str().empty()) << log2.str();
  EXPECT_TRUE(bitEqual(a.grains.x, b.grains.x));

  const Packing c = cachedPacking("tiny-pack", tinyPackingScene(30), cache, &log3);
  EXPECT_NE(log3.str().find("stale"), std::string::npos) << log3.str();
  EXPECT_EQ(c.grains.size(), 30u);
  EXPECT_EQ(loadPacking(cache).grains.size(), 30u);
}

}  // namespace
}  // namespace gg
