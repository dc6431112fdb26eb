#pragma once
// Contact rows' construction (the rows themselves: core/contact_rows.hpp): cell-list detection,
// activation, warm start, and the colour stages that lay the rows out for a solver.
// Invariants: after buildContacts the rows are in a deterministic order that depends only on the
// grain state (never on thread count or scheduling); after colourContacts rows of one colour share
// no grain, so a colour's rows may be solved in parallel.
#include <cstdint>
#include <span>
#include <vector>

#include "core/contact_rows.hpp"
#include "core/grains.hpp"

namespace gg {

// Previous step's impulses keyed by pair, in compressed rows by grain i: partners and impulses of
// grain i are at [start[i], start[i+1]).
struct WarmStart {
  std::vector<uint32_t> start;
  std::vector<int32_t> partner;
  std::vector<double> p;
  void clear() { start.clear(); partner.clear(); p.clear(); }
  double lookup(int32_t i, int32_t j) const;
  // Rebuilds from solved rows.
  void store(std::span<const ContactRow> rows, std::size_t n_grains);
  // Renames grain indices after a reordering (new index k holds old grain order[k]).
  void permute(std::span<const uint32_t> order);
};

// The binned grid of the cell list. Cell side >= largest diameter + margin.
struct CellList {
  int nx = 0, ny = 0;
  double sx = 0, sy = 0;            // cell sides (m), each >= the side asked for
  std::vector<uint32_t> cell_start; // nx*ny + 1
  std::vector<uint32_t> grains;     // grain indices sorted by cell
  std::vector<uint32_t> cell_of;    // cell of each grain (scratch)
};

// Per-strip row buffers kept across steps: detection refills them instead of allocating ~5 % of
// the rows' memory per strip every step (fresh pages are faulted in serially by the kernel).
struct DetectScratch {
  std::vector<std::vector<ContactRow>> strips;
};

struct DetectParams {
  double h;                 // time step (s)
  double margin;            // gap margin delta (m)
  double restitution;       // e (-)
  bool predictive;          // every candidate within the margin is a row
  double gamma;             // otherwise: open pairs are active when g + gamma h u <= 0
  double beta;              // overlap correction: u+ >= -beta g / h for g < 0
  bool walls;               // detect grain-wall contacts
  CellBox box;
};

// Bins grains (counting sort, deterministic) for a cell side >= side_min.
void binGrains(const Grains &g, const CellBox &box, double side_min, CellList &cells);
// Finds candidate pairs with gap < margin, activates them and writes rows with warm-started
// impulses. Parallel over strips of cells; strips are concatenated in order (deterministic).
// `strip_begin` receives the first row of each strip (+ the end): rows of strip s touch only grains
// binned in cell rows [2s, 2s + 2], which the strip solver uses to run separated strips in parallel.
void detectContacts(const Grains &g, const CellList &cells, const DetectParams &prm,
                    const WarmStart &warm, std::vector<ContactRow> &rows,
                    std::vector<uint32_t> *strip_begin = nullptr, DetectScratch *scratch = nullptr);
// Groups detection strips into `bands` bands of about equal row counts (each >= 1 strip): bands b
// and b + 2 never share a grain.
void partitionBands(std::span<const uint32_t> strip_begin, int bands, BandLayout &layout);
// Greedy colouring in row order with a per-grain bit mask; rows are permuted into colour order.
void colourContacts(std::vector<ContactRow> &rows, std::size_t n_grains, int max_colours,
                    ColourLayout &layout, std::vector<ContactRow> &scratch);
// Bands as partitionBands, each coloured greedily in row order on its own (rows of one band are
// never swept at the same time as those of the next), rows permuted into (band, colour) order in
// place of the band's detection-order range. Bands of a parity are coloured in parallel.
void colourBands(std::vector<ContactRow> &rows, std::span<const uint32_t> strip_begin, int bands, std::size_t n_grains,
                 int max_colours, BandColourLayout &layout, std::vector<ContactRow> &scratch);
// Orders grains by cell (row-major cell index; within a cell, by old index): neighbours sit close in
// memory.
std::vector<uint32_t> spatialOrder(const Grains &g, const CellBox &box, double side);

}  // namespace gg
