#pragma once
// PNG frames of the grains: anti-aliased discs (exact coverage inside and outside, 4 x 4 supersampling
// on edge pixels) on white, black or coloured by label or by speed. The frame's width is given; its
// height follows the cell's aspect ratio; y points up in the cell and down in the image.
#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

#include "core/grains.hpp"
#include "core/scene.hpp"

namespace gg {

struct Image {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  // row-major from the top row, 3 bytes per pixel
};

// Renders the grains. Colour by label: label -1 black, labels >= 0 from a fixed palette of 8
// colours (cyclic). Colour by velocity: speed on a viridis-like map from 0 to the frame's largest speed.
Image renderGrains(const Grains &g, const CellBox &box, int width, ColourBy colour_by);

// The same drawing in layers, so that a distributed run draws each rank's grains where they are:
// a layer holds, for pixel columns [x0, x1) of the frame, the premultiplied colour c (3 per pixel)
// and the transmittance t (the part of what lies below that shows through). Drawing layer B over
// layer A is the same as drawing A's grains and then B's (up to float rounding).
struct FrameLayer {
  int width = 0, height = 0;  // the frame's (px)
  int x0 = 0, x1 = 0;         // the columns held (px)
  std::vector<float> c, t;    // row-major over the held columns, from the top row
};
int frameHeight(const CellBox &box, int width);
double largestSpeed(const Grains &g, std::size_t n);  // over grains [0, n) (m/s)
// Grains g[order[k]] in that order, over nothing; the columns they reach. vmax (m/s): the top of
// the speed colour map.
FrameLayer renderLayer(const Grains &g, std::span<const uint32_t> order, const CellBox &box, int width,
                       ColourBy colour_by, double vmax);
FrameLayer emptyLayer(const CellBox &box, int width);  // every column, nothing drawn
void drawOver(FrameLayer &below, const FrameLayer &top);  // top's columns within below's
Image onWhite(const FrameLayer &layer);  // a layer of every column on a white background
// Writes an 8-bit RGB PNG atomically. Throws std::runtime_error.
void writePng(const std::filesystem::path &path, const Image &img);
// Reads an 8-bit RGB PNG (tests). Throws std::runtime_error.
Image readPng(const std::filesystem::path &path);

}  // namespace gg
