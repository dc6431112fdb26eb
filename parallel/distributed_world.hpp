#pragma once
// One rank's part of a distributed run (parallel/strips.hpp says how the cell is divided): a World
// whose grains are the rank's own, in [0, n_owned), followed during a step by the ghosts it holds
// of its left neighbour; the gas grid is whole on every rank (the smoothing's node sums are summed
// over the ranks and every rank solves the same pressure system, so it holds the same p). The
// contact rows are split into border and interior rows, each coloured, and solved by the coloured
// Gauss-Seidel sweep (the interior rows by the banded sweep where the scene asks for it) with the two
// exchanges per sweep that keep it an exact Gauss-Seidel sweep.
// The result depends on the number of ranks (the sweep order does), never on the number of TBB
// workers, and two runs on the same number of ranks are bit-identical.
#include <cstdint>
#include <string>
#include <vector>

#include "engine/world.hpp"
#include "parallel/rank_comm.hpp"
#include "parallel/strips.hpp"

namespace gg {

// A grain as it travels between ranks.
struct GrainRecord {
  Vec2 x, v;
  double radius, inv_mass;
  int32_t label;
  uint32_t id;
};

// A solved row's impulse by grain ids (b < 0: a wall), for the next step's warm start: local
// indices change every step on a rank.
struct IdImpulse {
  uint32_t a;
  int32_t b;
  double p;
};

// What a rank sent and how long it waited (s) in the last step.
struct RankStepStats {
  std::size_t owned = 0, ghosts = 0, border_rows = 0, interior_rows = 0;
  std::size_t migrated_out = 0;
  double exchange_seconds = 0;  // in the contact solve's exchanges and reductions (s)
};

struct DistributedWorld {
  World w;                 // grains [0, n_owned) own, then ghosts; t, step, gas, rows as in one process
  std::size_t n_owned = 0;
  Strips strips;
  RankComm comm;
  std::vector<IdImpulse> warm;       // the last step's impulses of this rank's rows, by grain id
  uint32_t n_border_rows = 0;        // w.contacts.rows = [border rows | interior rows]
  ColourLayout border_layout, interior_layout;  // interior_layout: with the coloured sweep
  BandColourLayout interior_bands;              // with the banded sweep (contacts.solver = "banded")
  std::vector<uint32_t> interior_strip_begin;   // the interior rows' detection strips
  ColouredGS gs;
  BandedGS banded;
  std::vector<uint32_t> to_right;    // own grains that the right neighbour holds as ghosts, in its order
  RankStepStats stats;
  uint64_t total_grains = 0;         // over all ranks (-)
};

// The contact solvers a distributed run can take: the Gauss-Seidel family, which it runs as the
// coloured sweep on each rank (banded: the interior rows banded, the border rows coloured). Others, rain and the active set are refused (SceneError), as is a
// cell too narrow for the ranks.
void checkDistributable(const Scene &scene, int ranks);
// Every rank passes the same initial grains; each keeps its strip's.
DistributedWorld makeDistributedWorld(const Scene &scene, Grains all, RankComm comm);
// A one-process state (every rank passes the same, e.g. restored from a checkpoint): each rank keeps
// its strip's grains with their warm-start impulses, the gas state whole.
DistributedWorld distributeWorld(World w, RankComm comm);
// A rank's state as a distributed run left it (its World with grains [own | ghosts], warm start in
// its local indices, as a checkpoint stores it): the run continues bit-identically on the same
// number of ranks. `total_grains`: over all ranks.
DistributedWorld resumeRank(World local, std::size_t n_owned, uint64_t total_grains, RankComm comm);
// The rank's impulses of the last step as a WarmStart in its local indices (for a checkpoint).
WarmStart localWarm(const DistributedWorld &dw);
// Impulses by grain id as a WarmStart in the local indices of `g` (pairs under both orientations);
// ids < total_grains.
WarmStart warmStartFromIds(const Grains &g, std::span<const IdImpulse> warm, uint64_t total_grains);
// The impulses of a warm start by grain id (pairs once, each as stored).
std::vector<IdImpulse> warmById(const Grains &g, const WarmStart &ws);
void stepDistributed(DistributedWorld &dw);
// The smoothing's node sums over the ranks: `values` holds [ny][nx] records of `rec` doubles. A
// rank's grains reach a band of node columns, which overlaps its neighbours' bands only near the
// borders; so each column is added up on the rank whose band begins it (the left neighbour's share
// of it sent there), and then every rank receives every column. The same bits as RankComm::sum (a
// sum in rank order where the other ranks add zeros), with about half of its traffic; where bands of
// ranks that are not neighbours overlap, or a rank reaches no column, it is RankComm::sum.
void sumNodeColumns(const RankComm &comm, std::span<double> values, int nx, int ny, int rec);
// The observables of the whole state, the same on every rank (sums in rank order). rel_l2 of the
// contact error is not evaluated (-1): the free velocities of a ghost need the other rank's rows.
Observables observeDistributed(const DistributedWorld &dw);
// All grains on rank 0, in id order (empty elsewhere). Collective.
Grains gatherGrains(const DistributedWorld &dw);
// stateHash of the whole state on rank 0 (0 elsewhere). Collective.
uint64_t distributedStateHash(const DistributedWorld &dw);

}  // namespace gg
