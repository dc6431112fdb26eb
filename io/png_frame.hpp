#pragma once
// PNG frames of the grains: anti-aliased discs (exact coverage inside and outside, 4 x 4 supersampling
// on edge pixels) on white, black or coloured by label or by speed. The frame's width is given; its
// height follows the cell's aspect ratio; y points up in the cell and down in the image.
#include <cstdint>
#include <filesystem>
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
// Writes an 8-bit RGB PNG atomically. Throws std::runtime_error.
void writePng(const std::filesystem::path &path, const Image &img);
// Reads an 8-bit RGB PNG (tests). Throws std::runtime_error.
Image readPng(const std::filesystem::path &path);

}  // namespace gg
