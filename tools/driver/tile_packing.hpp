#pragma once
// Tilings of a stored packing: n x n copies of one packing, a large packing made from a small one
// without settling anew (pack-small tiled 4 x 4 stands in for the paper's 160k packing).
#include "io/packing_file.hpp"

namespace gg {

// n x n copies of a packing made in a cell of width W (meta.cell_width): copy (a, b) is shifted by
// (a W, b top), top = the highest grain top of the packing. Copies side by side meet where the
// packing met its side walls, and each row of copies rests on the free surface of the one below: no
// overlaps by construction (gaps where the free surface is rough). Contacts are copied with the
// grains (for warm starts; a copy's wall contacts that are no longer at a wall find no row).
Packing tilePacking(const Packing &pk, int n);

}  // namespace gg
