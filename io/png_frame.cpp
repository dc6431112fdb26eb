#include "io/png_frame.hpp"

#include <png.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "io/atomic_file.hpp"

namespace gg {

namespace {
using Rgb = std::array<float, 3>;

constexpr Rgb kBlack{0.f, 0.f, 0.f};
constexpr Rgb kPalette[] = {{31, 119, 180}, {255, 127, 14}, {44, 160, 44},  {214, 39, 40},
                            {148, 103, 189}, {140, 86, 75}, {227, 119, 194}, {23, 190, 207}};
constexpr Rgb kViridis[] = {{68, 1, 84}, {59, 82, 139}, {33, 145, 140}, {94, 201, 98}, {253, 231, 37}};

Rgb scaled(const Rgb &c) { return {c[0] / 255.f, c[1] / 255.f, c[2] / 255.f}; }

Rgb viridis(double s) {
  s = std::clamp(s, 0.0, 1.0) * 4.0;
  const int k = std::min(3, static_cast<int>(s));
  const float f = static_cast<float>(s - k);
  Rgb c;
  for (int ch = 0; ch < 3; ++ch) c[ch] = ((1 - f) * kViridis[k][ch] + f * kViridis[k + 1][ch]) / 255.f;
  return c;
}

// Fraction of pixel (ix, iy) (unit square at [ix, ix+1] x [iy, iy+1]) covered by the disc (cx, cy, R).
float coverage(int ix, int iy, double cx, double cy, double R) {
  const double dx = ix + 0.5 - cx, dy = iy + 0.5 - cy, d = std::sqrt(dx * dx + dy * dy);
  constexpr double half_diag = 0.70710678118654752;
  if (d <= R - half_diag) return 1.f;
  if (d >= R + half_diag) return 0.f;
  int inside = 0;
  for (int a = 0; a < 4; ++a)
    for (int b = 0; b < 4; ++b) {
      const double sx = ix + (a + 0.5) * 0.25 - cx, sy = iy + (b + 0.5) * 0.25 - cy;
      inside += sx * sx + sy * sy <= R * R;
    }
  return inside / 16.f;
}
}  // namespace

int frameHeight(const CellBox &box, int width) {
  if (width < 1) throw std::runtime_error("frame width must be at least 1 pixel");
  return std::max(1, static_cast<int>(std::lround(width * box.height / box.width)));
}

double largestSpeed(const Grains &g, std::size_t n) {
  double vmax = 0;
  for (std::size_t i = 0; i < n; ++i) vmax = std::max(vmax, norm(g.v[i]));
  return vmax;
}

FrameLayer renderLayer(const Grains &g, std::span<const uint32_t> order, const CellBox &box, int width,
                       ColourBy colour_by, double vmax) {
  FrameLayer L;
  L.width = width;
  L.height = frameHeight(box, width);
  const double sx = L.width / box.width, sy = L.height / box.height;  // px per m
  // The columns the grains reach, so that a rank's layer holds its strip's columns only.
  L.x0 = L.width;
  L.x1 = 0;
  for (uint32_t i : order) {
    const double cx = g.x[i].x * sx, R = std::max(g.radius[i] * 0.5 * (sx + sy), 0.5);
    L.x0 = std::min(L.x0, std::max(0, static_cast<int>(std::floor(cx - R))));
    L.x1 = std::max(L.x1, std::min(L.width, static_cast<int>(std::ceil(cx + R)) + 1));
  }
  if (L.x0 >= L.x1) L.x0 = L.x1 = 0;
  const int cols = L.x1 - L.x0;
  L.c.assign(static_cast<std::size_t>(cols) * L.height * 3, 0.f);
  L.t.assign(static_cast<std::size_t>(cols) * L.height, 1.f);
  for (uint32_t i : order) {
    Rgb col = kBlack;
    if (colour_by == ColourBy::Label && g.label[i] >= 0) col = scaled(kPalette[g.label[i] % 8]);
    if (colour_by == ColourBy::Velocity) col = viridis(vmax > 0 ? norm(g.v[i]) / vmax : 0.0);
    const double cx = g.x[i].x * sx, cy = (box.height - g.x[i].y) * sy;
    const double R = g.radius[i] * 0.5 * (sx + sy);
    auto blend = [&](int ix, int iy, float a) {
      if (a <= 0.f || ix < L.x0 || iy < 0 || ix >= L.x1 || iy >= L.height) return;
      const std::size_t k = static_cast<std::size_t>(iy) * cols + (ix - L.x0);
      for (int ch = 0; ch < 3; ++ch) L.c[3 * k + ch] = L.c[3 * k + ch] * (1.f - a) + col[ch] * a;
      L.t[k] *= 1.f - a;
    };
    if (R < 0.5) {  // below a pixel: deposit its area where its centre is
      blend(static_cast<int>(std::floor(cx)), static_cast<int>(std::floor(cy)), static_cast<float>(std::numbers::pi * R * R));
      continue;
    }
    const int x0 = static_cast<int>(std::floor(cx - R)), x1 = static_cast<int>(std::ceil(cx + R));
    const int y0 = static_cast<int>(std::floor(cy - R)), y1 = static_cast<int>(std::ceil(cy + R));
    for (int iy = std::max(0, y0); iy <= std::min(L.height - 1, y1); ++iy)
      for (int ix = std::max(L.x0, x0); ix <= std::min(L.x1 - 1, x1); ++ix) blend(ix, iy, coverage(ix, iy, cx, cy, R));
  }
  return L;
}

FrameLayer emptyLayer(const CellBox &box, int width) {
  FrameLayer L;
  L.width = width;
  L.height = frameHeight(box, width);
  L.x0 = 0;
  L.x1 = width;
  L.c.assign(static_cast<std::size_t>(width) * L.height * 3, 0.f);
  L.t.assign(static_cast<std::size_t>(width) * L.height, 1.f);
  return L;
}

void drawOver(FrameLayer &below, const FrameLayer &top) {
  if (top.width != below.width || top.height != below.height || top.x0 < below.x0 || top.x1 > below.x1)
    throw std::runtime_error("frame layers of different shapes");
  const int cb = below.x1 - below.x0, ct = top.x1 - top.x0;
  for (int iy = 0; iy < top.height; ++iy)
    for (int ix = top.x0; ix < top.x1; ++ix) {
      const std::size_t kb = static_cast<std::size_t>(iy) * cb + (ix - below.x0), kt = static_cast<std::size_t>(iy) * ct + (ix - top.x0);
      for (int ch = 0; ch < 3; ++ch) below.c[3 * kb + ch] = below.c[3 * kb + ch] * top.t[kt] + top.c[3 * kt + ch];
      below.t[kb] *= top.t[kt];
    }
}

Image onWhite(const FrameLayer &L) {
  if (L.x0 != 0 || L.x1 != L.width) throw std::runtime_error("a frame needs a layer of every column");
  Image img;
  img.width = L.width;
  img.height = L.height;
  img.rgb.resize(L.c.size());
  for (std::size_t k = 0; k < L.c.size(); ++k)
    img.rgb[k] = static_cast<uint8_t>(std::lround(std::clamp(L.t[k / 3] + L.c[k], 0.f, 1.f) * 255.f));
  return img;
}

Image renderGrains(const Grains &g, const CellBox &box, int width, ColourBy colour_by) {
  std::vector<uint32_t> order(g.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<uint32_t>(i);
  FrameLayer all = emptyLayer(box, width);
  drawOver(all, renderLayer(g, order, box, width, colour_by, largestSpeed(g, g.size())));
  return onWhite(all);
}

void writePng(const std::filesystem::path &path, const Image &img) {
  writeAtomically(path, [&](const std::filesystem::path &tmp) {
    png_image pi{};
    pi.version = PNG_IMAGE_VERSION;
    pi.width = static_cast<png_uint_32>(img.width);
    pi.height = static_cast<png_uint_32>(img.height);
    pi.format = PNG_FORMAT_RGB;
    if (!png_image_write_to_file(&pi, tmp.c_str(), 0, img.rgb.data(), 0, nullptr))
      throw std::runtime_error("cannot write PNG " + tmp.string() + ": " + pi.message);
  });
}

Image readPng(const std::filesystem::path &path) {
  png_image pi{};
  pi.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&pi, path.c_str()))
    throw std::runtime_error("cannot read PNG " + path.string() + ": " + pi.message);
  pi.format = PNG_FORMAT_RGB;
  Image img;
  img.width = static_cast<int>(pi.width);
  img.height = static_cast<int>(pi.height);
  img.rgb.resize(PNG_IMAGE_SIZE(pi));
  if (!png_image_finish_read(&pi, nullptr, img.rgb.data(), 0, nullptr)) {
    png_image_free(&pi);
    throw std::runtime_error("cannot read PNG " + path.string() + ": " + pi.message);
  }
  return img;
}

}  // namespace gg
