#pragma once
// Snapshots (HDF5 + XDMF, format in docs/OUTPUTS.md): the grains, and with gas the grid fields, at
// one time. snapshots/snap_NNNNNN.h5 holds the data; snap_NNNNNN.xmf beside it and series.xmf (all
// snapshots as a temporal collection) let ParaView open it. Every file is written atomically.
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "engine/gas/gas_phase.hpp"
#include "engine/world.hpp"

namespace gg {

inline constexpr int64_t kSnapshotFormatVersion = 1;

// What the XDMF files need to describe one snapshot.
struct SnapshotRecord {
  std::string file;         // file name, relative to the snapshot directory
  double t = 0;             // (s)
  int64_t step = 0;
  std::size_t n_grains = 0;
  bool has_fields = false;
  GasGrid grid;             // when has_fields
};

std::string snapshotFileName(int index);  // snap_NNNNNN.h5
// Writes snapshot `index` of `w` into `dir` (an existing directory): the .h5 and its .xmf.
SnapshotRecord writeSnapshot(const std::filesystem::path &dir, int index, const World &w);
// A distributed run's snapshot `index`: every rank writes its own grains [0, n_owned) of `w`, in id
// order, to dir/parts/snap_NNNNNN.rQQQQQ.h5 (snapshotPartName); then rank 0 writes dir/snap_NNNNNN.h5,
// whose /grains datasets are HDF5 virtual datasets over the parts (rank after rank, part_sizes[q]
// grains from rank q) and whose /fields are rank 0's whole grid. Any HDF5 reader reads it as one
// file; the grains are then in id order within each part (readSnapshot sorts them).
std::string snapshotPartName(int index, int rank);  // relative to the snapshot directory
void writeSnapshotPart(const std::filesystem::path &dir, int index, int rank, const World &w, std::size_t n_owned);
SnapshotRecord writeSnapshotIndex(const std::filesystem::path &dir, int index, const World &w,
                                  std::span<const uint64_t> part_sizes);
// Writes dir/series.xmf, a temporal collection of `records`.
void writeSnapshotSeries(const std::filesystem::path &dir, std::span<const SnapshotRecord> records);

// A snapshot read back (tests, analysis). Grains are in id order; fields row-major [ny][nx].
struct Snapshot {
  double t = 0;
  int64_t step = 0;
  std::vector<double> x, y, vx, vy, r;  // (m, m/s, m)
  std::vector<uint32_t> id;
  std::vector<int32_t> label;
  bool has_fields = false;
  GasGrid grid;
  std::vector<double> node_x, node_y;          // node coordinates (m): nx and ny entries
  std::vector<double> rho2, p, ux, uy;         // (-), (Pa), (m/s), (m/s)
};
// Throws std::runtime_error naming the file and what is wrong (a missing part of a distributed one too).
Snapshot readSnapshot(const std::filesystem::path &file);

}  // namespace gg
