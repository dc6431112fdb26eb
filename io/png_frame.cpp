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

Image renderGrains(const Grains &g, const CellBox &box, int width, ColourBy colour_by) {
  if (width < 1) throw std::runtime_error("frame width must be at least 1 pixel");
  Image img;
  img.width = width;
  img.height = std::max(1, static_cast<int>(std::lround(width * box.height / box.width)));
  const double sx = img.width / box.width, sy = img.height / box.height;  // px per m
  std::vector<float> buf(static_cast<std::size_t>(img.width) * img.height * 3, 1.f);
  double vmax = 0;
  if (colour_by == ColourBy::Velocity)
    for (const Vec2 &v : g.v) vmax = std::max(vmax, norm(v));

  for (std::size_t i = 0; i < g.size(); ++i) {
    Rgb col = kBlack;
    if (colour_by == ColourBy::Label && g.label[i] >= 0) col = scaled(kPalette[g.label[i] % 8]);
    if (colour_by == ColourBy::Velocity) col = viridis(vmax > 0 ? norm(g.v[i]) / vmax : 0.0);
    const double cx = g.x[i].x * sx, cy = (box.height - g.x[i].y) * sy;
    const double R = g.radius[i] * 0.5 * (sx + sy);
    auto blend = [&](int ix, int iy, float a) {
      if (a <= 0.f || ix < 0 || iy < 0 || ix >= img.width || iy >= img.height) return;
      float *p = &buf[(static_cast<std::size_t>(iy) * img.width + ix) * 3];
      for (int ch = 0; ch < 3; ++ch) p[ch] = p[ch] * (1.f - a) + col[ch] * a;
    };
    if (R < 0.5) {  // below a pixel: deposit its area where its centre is
      blend(static_cast<int>(std::floor(cx)), static_cast<int>(std::floor(cy)), static_cast<float>(std::numbers::pi * R * R));
      continue;
    }
    const int x0 = static_cast<int>(std::floor(cx - R)), x1 = static_cast<int>(std::ceil(cx + R));
    const int y0 = static_cast<int>(std::floor(cy - R)), y1 = static_cast<int>(std::ceil(cy + R));
    for (int iy = std::max(0, y0); iy <= std::min(img.height - 1, y1); ++iy)
      for (int ix = std::max(0, x0); ix <= std::min(img.width - 1, x1); ++ix) blend(ix, iy, coverage(ix, iy, cx, cy, R));
  }
  img.rgb.resize(buf.size());
  for (std::size_t k = 0; k < buf.size(); ++k)
    img.rgb[k] = static_cast<uint8_t>(std::lround(std::clamp(buf[k], 0.f, 1.f) * 255.f));
  return img;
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
