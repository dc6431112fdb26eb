#include "parallel/distributed_world.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fmt/format.h>
#include <stdexcept>

#include "core/errors.hpp"
#include "core/hash.hpp"
#include "solvers/contact/contact_error.hpp"

namespace gg {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Message tags, one per exchange of a step.
enum Tag : int { kMigrateLeft = 1, kMigrateRight, kGhosts, kWarmDelta, kToGhosts, kToOwner };

GrainRecord record(const Grains &g, std::size_t i) {
  return {g.x[i], g.v[i], g.radius[i], g.inv_mass[i], g.label[i], g.id[i]};
}

void append(Grains &g, const GrainRecord &r) {
  g.x.push_back(r.x);
  g.v.push_back(r.v);
  g.radius.push_back(r.radius);
  g.inv_mass.push_back(r.inv_mass);
  g.label.push_back(r.label);
  g.id.push_back(r.id);
}

int leftOf(const DistributedWorld &dw) { return dw.comm.rank() > 0 ? dw.comm.rank() - 1 : -1; }
int rightOf(const DistributedWorld &dw) { return dw.comm.rank() + 1 < dw.comm.size() ? dw.comm.rank() + 1 : -1; }

// Grains that left the strip go to the neighbour whose strip they are in (a grain moves far less
// than a strip in a step); arrivals are appended, those from the left first: the same order in
// every run.
void migrate(DistributedWorld &dw) {
  Grains &g = dw.w.grains;
  const int q = dw.comm.rank();
  std::vector<GrainRecord> to_left, to_right;
  std::vector<uint32_t> keep;
  keep.reserve(g.size());
  for (std::size_t i = 0; i < g.size(); ++i) {
    const int o = dw.strips.ownerOf(g.x[i].x);
    if (o == q) keep.push_back(static_cast<uint32_t>(i));
    else if (o < q) to_left.push_back(record(g, i));
    else to_right.push_back(record(g, i));
  }
  if ((!to_left.empty() && q == 0) || (!to_right.empty() && q + 1 == dw.comm.size()))
    throw std::runtime_error("distributed step: a grain left the cell");
  const auto from_right = dw.comm.exchange<GrainRecord>(leftOf(dw), to_left, rightOf(dw), kMigrateLeft);
  const auto from_left = dw.comm.exchange<GrainRecord>(rightOf(dw), to_right, leftOf(dw), kMigrateRight);
  dw.stats.migrated_out = to_left.size() + to_right.size();
  if (keep.size() != g.size()) g.permute(keep);
  for (const GrainRecord &r : from_left) append(g, r);
  for (const GrainRecord &r : from_right) append(g, r);
  dw.n_owned = g.size();
}

// The own grains within 2 s of the right border go to the right neighbour as its ghosts; the left
// neighbour's arrive and are appended behind the own grains.
void makeGhosts(DistributedWorld &dw, double reach) {
  Grains &g = dw.w.grains;
  dw.to_right.clear();
  std::vector<GrainRecord> send;
  if (rightOf(dw) >= 0) {
    const double b = dw.strips.border(dw.comm.rank() + 1);
    for (std::size_t i = 0; i < dw.n_owned; ++i)
      if (g.x[i].x >= b - 2.0 * reach) {
        dw.to_right.push_back(static_cast<uint32_t>(i));
        send.push_back(record(g, i));
      }
  }
  const auto ghosts = dw.comm.exchange<GrainRecord>(rightOf(dw), send, leftOf(dw), kGhosts);
  for (const GrainRecord &r : ghosts) append(g, r);
  dw.stats.ghosts = ghosts.size();
}

}  // namespace

// Pairs under both orientations: detection may name a pair either way round now.

WarmStart warmStartFromIds(const Grains &g, std::span<const IdImpulse> warm, uint64_t total_grains) {
  std::vector<int32_t> local(total_grains, -1);
  for (std::size_t i = 0; i < g.size(); ++i) local[g.id[i]] = static_cast<int32_t>(i);
  std::vector<ContactRow> rows;
  rows.reserve(2 * warm.size());
  for (const IdImpulse &e : warm) {
    const int32_t a = local[e.a];
    const int32_t b = e.b < 0 ? e.b : local[static_cast<uint32_t>(e.b)];
    if (a < 0 || (e.b >= 0 && b < 0)) continue;
    rows.push_back({a, b, 0, 0, 0, 0, e.p});
    if (b >= 0) rows.push_back({b, a, 0, 0, 0, 0, e.p});
  }
  WarmStart ws;
  ws.store(rows, g.size());
  return ws;
}

namespace {

void localWarmStart(DistributedWorld &dw) { dw.w.contacts.warm = warmStartFromIds(dw.w.grains, dw.warm, dw.total_grains); }

bool bandedInterior(const DistributedWorld &dw) { return dw.w.scene.contacts.solver == ContactSolverKind::Banded; }

// Rows into [border | interior], each in detection order and then coloured; the rest dropped.
void splitRows(DistributedWorld &dw, double reach, std::vector<ContactRow> &border, std::vector<ContactRow> &interior) {
  ContactState &c = dw.w.contacts;
  const Grains &g = dw.w.grains;
  border.clear();
  interior.clear();
  // The interior rows keep detection's strips (banded sweep): strip s starts where its first row
  // would have gone.
  std::vector<uint32_t> &sb = dw.interior_strip_begin;
  sb.assign(c.strip_begin.size(), 0);
  std::size_t strip = 0;
  for (std::size_t k = 0; k < c.rows.size(); ++k) {
    while (strip < c.strip_begin.size() && c.strip_begin[strip] <= k) sb[strip++] = static_cast<uint32_t>(interior.size());
    const ContactRow &r = c.rows[k];
    const double xa = g.x[r.i].x, xb = r.j >= 0 ? g.x[r.j].x : xa;
    switch (rowGroup(dw.strips, dw.comm.rank(), xa, xb, reach)) {
      case RowGroup::Border: border.push_back(r); break;
      case RowGroup::Interior: interior.push_back(r); break;
      case RowGroup::Elsewhere: break;
    }
  }
  while (strip < sb.size()) sb[strip++] = static_cast<uint32_t>(interior.size());
  const int colours = dw.w.scene.contacts.max_colours;
  colourContacts(border, g.size(), colours, dw.border_layout, c.scratch);
  if (bandedInterior(dw))
    colourBands(interior, sb, dw.w.scene.contacts.bands, g.size(), colours, dw.interior_bands, c.scratch);
  else
    colourContacts(interior, g.size(), colours, dw.interior_layout, c.scratch);
  dw.n_border_rows = static_cast<uint32_t>(border.size());
  c.rows.clear();
  c.rows.insert(c.rows.end(), border.begin(), border.end());
  c.rows.insert(c.rows.end(), interior.begin(), interior.end());
  dw.stats.border_rows = border.size();
  dw.stats.interior_rows = interior.size();
}

// The right neighbour's ghosts of our grains get our velocities.
void ownerToGhosts(DistributedWorld &dw) {
  Grains &g = dw.w.grains;
  std::vector<Vec2> send(dw.to_right.size());
  for (std::size_t k = 0; k < send.size(); ++k) send[k] = g.v[dw.to_right[k]];
  const auto got = dw.comm.exchange<Vec2>(rightOf(dw), send, leftOf(dw), kToGhosts);
  if (got.size() != g.size() - dw.n_owned) throw std::logic_error("distributed step: ghost count mismatch");
  std::copy(got.begin(), got.end(), g.v.begin() + static_cast<std::ptrdiff_t>(dw.n_owned));
}

// Our ghosts' velocities, which only our border rows changed since ownerToGhosts, go back to the
// left neighbour; `add`: as changes since `before` (the warm start, when both ranks moved them).
void ghostsToOwner(DistributedWorld &dw, bool add, std::span<const Vec2> before) {
  Grains &g = dw.w.grains;
  std::vector<Vec2> send(g.v.begin() + static_cast<std::ptrdiff_t>(dw.n_owned), g.v.end());
  if (add)
    for (std::size_t k = 0; k < send.size(); ++k) send[k] -= before[k];
  const auto got = dw.comm.exchange<Vec2>(leftOf(dw), send, rightOf(dw), add ? kWarmDelta : kToOwner);
  if (got.size() != dw.to_right.size()) throw std::logic_error("distributed step: ghost count mismatch");
  for (std::size_t k = 0; k < got.size(); ++k) {
    Vec2 &v = g.v[dw.to_right[k]];
    v = add ? v + got[k] : got[k];
  }
}

void solveContacts(DistributedWorld &dw, const StepContext &ctx, StepProfile &prof) {
  World &w = dw.w;
  Grains &g = w.grains;
  std::span<ContactRow> all(w.contacts.rows);
  std::span<ContactRow> border = all.first(dw.n_border_rows), interior = all.subspan(dw.n_border_rows);
  Vec2 *v = g.v.data();
  const double *im = g.inv_mass.data();
  double t_wait = 0;
  auto timed = [&](auto &&f) {
    const auto t0 = Clock::now();
    f();
    t_wait += since(t0);
  };
  // Warm start: both ranks moved the ghosts (the owner by its rows, we by our border rows); the
  // owner adds our change, then hands the sum back.
  const std::vector<Vec2> before(g.v.begin() + static_cast<std::ptrdiff_t>(dw.n_owned), g.v.end());
  for (const ContactRow &r : all) applyImpulse(r, v, im);
  timed([&] {
    ghostsToOwner(dw, true, before);
    ownerToGhosts(dw);
  });
  const ContactSolveParams &prm = ctx.solve;
  ContactSolveStats st;
  st.converged = dw.comm.sum(static_cast<int64_t>(all.size())) == 0;
  int next_error = 1;  // the contact-error rule's schedule of sweep counts, as in one process
  while (!st.converged && st.sweeps < prm.max_sweeps) {
    std::pair<double, double> b{0, 0}, i{0, 0};
    if (!border.empty()) b = dw.gs.sweep(border, dw.border_layout, g.v, g.inv_mass, prm.relaxation);
    timed([&] { ghostsToOwner(dw, false, {}); });
    if (!interior.empty())
      i = bandedInterior(dw) ? dw.banded.sweep(interior, dw.interior_bands, g.v, g.inv_mass, prm.relaxation)
                             : dw.gs.sweep(interior, dw.interior_layout, g.v, g.inv_mass, prm.relaxation);
    double sums[2] = {b.first + i.first, b.second + i.second};
    timed([&] {
      ownerToGhosts(dw);
      dw.comm.sum(sums);
    });
    ++st.sweeps;
    st.row_updates += all.size();
    st.residual = relativeChange(sums[0], sums[1]);
    if (prm.error_tolerance <= 0.0) {
      st.converged = st.residual < prm.tolerance;
    } else if (st.sweeps >= next_error) {
      next_error = st.sweeps + std::max(1, st.sweeps / 8);
      timed([&] { st.error = dw.comm.max(all.empty() ? 0.0 : contactError(all, g.v).max_abs); });
      st.converged = st.error < prm.error_tolerance;
    }
  }
  prof.sweeps = st.sweeps;
  prof.row_updates = st.row_updates;
  prof.residual = st.residual;
  prof.contacts_converged = st.converged;
  dw.stats.exchange_seconds = t_wait;
  if (w.scene.contacts.adaptive_relaxation) w.contacts.relax.record(w.scene.contacts.relaxation, w.step, st.sweeps, st.converged);
  dw.warm.clear();
  for (const ContactRow &r : all)
    if (r.p != 0.0) dw.warm.push_back({g.id[r.i], r.j >= 0 ? static_cast<int32_t>(g.id[r.j]) : r.j, r.p});
}

template <class F>
void timeStage(StepProfile &prof, Stage s, F &&f) {
  const auto t0 = Clock::now();
  f();
  prof.seconds[static_cast<int>(s)] += since(t0);
}

}  // namespace

void checkDistributable(const Scene &s, int ranks) {
  const ContactSolverInfo &info = contactSolverInfo(s.contacts.solver);
  if (s.contacts.enabled && !info.gauss_seidel)
    throw SceneError("contacts.solver", std::string(info.name),
                     "a distributed run takes the Gauss-Seidel solvers (sequential, coloured, banded, strip), which it "
                     "runs as the coloured sweep on each rank");
  if (s.grains.source == GrainSource::Rain)
    throw SceneError("grains.source", "rain", "is not available in a distributed run");
  const double reach = s.grains.d_max * (1.0 + s.contacts.margin);
  if (s.cell.width / ranks < Strips::minWidth(reach))
    throw SceneError("cell.width", fmt::format("{}", s.cell.width),
                     fmt::format("is too narrow for {} ranks: each rank's strip must be at least {:.4g} m wide "
                                 "(4.5 x the contact reach {:.4g} m)",
                                 ranks, Strips::minWidth(reach), reach));
}

DistributedWorld makeDistributedWorld(const Scene &scene, Grains all, RankComm comm) {
  return distributeWorld(makeWorld(scene, std::move(all)), comm);  // the gas phase starts from the whole packing
}

std::vector<IdImpulse> warmById(const Grains &g, const WarmStart &ws) {
  std::vector<IdImpulse> out;
  for (std::size_t i = 0; i + 1 < ws.start.size() && i < g.size(); ++i)
    for (uint32_t k = ws.start[i]; k < ws.start[i + 1]; ++k) {
      const int32_t j = ws.partner[k];
      // Pairs come under both orientations from warmFromIds: keep one.
      if (ws.p[k] != 0.0 && (j < 0 || g.id[i] < g.id[j])) out.push_back({g.id[i], j >= 0 ? static_cast<int32_t>(g.id[j]) : j, ws.p[k]});
      else if (ws.p[k] != 0.0 && j >= 0 && g.id[i] > g.id[j] && ws.lookup(j, static_cast<int32_t>(i)) == 0.0)
        out.push_back({g.id[i], static_cast<int32_t>(g.id[j]), ws.p[k]});
    }
  return out;
}

WarmStart localWarm(const DistributedWorld &dw) {
  return warmStartFromIds(dw.w.grains, dw.warm, dw.total_grains);
}

DistributedWorld distributeWorld(World w, RankComm comm) {
  checkDistributable(w.scene, comm.size());
  DistributedWorld dw;
  dw.comm = comm;
  dw.strips = {comm.size(), w.scene.cell.width};
  dw.warm = warmById(w.grains, w.contacts.warm);
  dw.total_grains = w.grains.size();
  std::vector<uint32_t> mine;
  for (std::size_t i = 0; i < w.grains.size(); ++i)
    if (dw.strips.ownerOf(w.grains.x[i].x) == comm.rank()) mine.push_back(static_cast<uint32_t>(i));
  dw.w = std::move(w);
  dw.w.grains.permute(mine);
  dw.w.contacts.rows.clear();
  dw.n_owned = mine.size();
  return dw;
}

DistributedWorld resumeRank(World local, std::size_t n_owned, uint64_t total_grains, RankComm comm) {
  checkDistributable(local.scene, comm.size());
  DistributedWorld dw;
  dw.comm = comm;
  dw.strips = {comm.size(), local.scene.cell.width};
  dw.warm = warmById(local.grains, local.contacts.warm);
  dw.total_grains = total_grains;
  dw.w = std::move(local);
  dw.w.contacts.rows.clear();
  dw.n_owned = n_owned;
  return dw;
}

void stepDistributed(DistributedWorld &dw) {
  World &w = dw.w;
  const Scene &s = w.scene;
  StepProfile prof;
  const auto t_step = Clock::now();
  w.grains.resize(dw.n_owned);  // the ghosts of the last step (kept for observe) go
  migrate(dw);
  Grains &g = w.grains;
  double vmax2 = 0;
  for (std::size_t i = 0; i < g.size(); ++i) vmax2 = std::max(vmax2, dot(g.v[i], g.v[i]));
  const StepContext ctx = makeStepContext(w, std::sqrt(dw.comm.max(vmax2)));
  prof.max_displacement = ctx.max_displacement;
  const double reach = w.d_max + ctx.detect.margin;
  if (dw.strips.width / dw.strips.ranks < Strips::minWidth(reach))
    throw std::runtime_error(fmt::format("distributed step: the contact reach {:.4g} m (grains at up to {:.4g} m/s) is "
                                         "too large for strips {:.4g} m wide",
                                         reach, ctx.max_displacement / ctx.h, dw.strips.width / dw.strips.ranks));
  if (s.contacts.enabled) {
    timeStage(prof, Stage::Reorder, [&] {
      const int every = s.contacts.reorder_interval;
      if (every > 0 && w.step % every == 0) g.permute(spatialOrder(g, s.cell, reach));
    });
  }
  if (w.gas) {
    timeStage(prof, Stage::Smooth, [&] {
      const GasGrid &grid = w.gas->grid();
      w.gas->smooth(g, [&](std::span<double> v) {
        if (v.size() == 4 * static_cast<std::size_t>(grid.nx) * grid.ny) sumNodeColumns(dw.comm, v, grid.nx, grid.ny, 4);
        else dw.comm.sum(v);  // the diameter moments
      });
    });
    timeStage(prof, Stage::Pressure, [&] {
      const PressureSolveStatus st = w.gas->solvePressure(ctx.h);
      prof.pressure_iterations = st.iterations;
      prof.pressure_ok = st.ok;
      prof.pressure_message = st.message;
    });
  }
  std::vector<ContactRow> border, interior;
  if (s.contacts.enabled) {
    timeStage(prof, Stage::Detect, [&] {
      makeGhosts(dw, reach);
      localWarmStart(dw);
      ContactState &c = w.contacts;
      binGrains(g, s.cell, reach, c.cells);
      detectContacts(g, c.cells, ctx.detect, c.warm, c.rows, &c.strip_begin, &c.detect_scratch);
    });
    timeStage(prof, Stage::Colour, [&] { splitRows(dw, reach, border, interior); });
  }
  if (w.gas) timeStage(prof, Stage::PressureForce, [&] { w.gas->applyPressureForce(g, ctx.h); });
  if (s.gravity.enabled)
    timeStage(prof, Stage::Gravity, [&] {
      const Vec2 dv = ctx.h * ctx.gravity;
      for (Vec2 &v : g.v) v += dv;
    });
  if (s.contacts.enabled) timeStage(prof, Stage::SolveContacts, [&] { solveContacts(dw, ctx, prof); });
  timeStage(prof, Stage::Integrate, [&] {
    const double h = ctx.h;
    double bad = -1;
    for (std::size_t i = 0; i < g.size(); ++i) {
      g.x[i] += h * g.v[i];
      if (bad < 0 && i < dw.n_owned && !std::isfinite(g.x[i].x + g.x[i].y)) bad = static_cast<double>(i);
    }
    prof.first_non_finite = dw.comm.max(bad) >= 0 ? 0 : -1;
  });
  dw.stats.owned = dw.n_owned;
  w.profile = prof;
  ++w.step;
  w.t = static_cast<double>(w.step) * ctx.h;
  (void)t_step;
}

Observables observeDistributed(const DistributedWorld &dw) {
  const World &w = dw.w;
  const Grains &g = w.grains;
  Observables o;
  o.t = w.t;
  o.step = w.step;
  o.sweeps = w.profile.sweeps;
  o.residual = w.profile.residual;
  double ke = 0, mvy = 0, vmax2 = 0;
  for (std::size_t i = 0; i < dw.n_owned; ++i) {
    const double v2 = dot(g.v[i], g.v[i]);
    ke += 0.5 * v2 / g.inv_mass[i];
    mvy += g.v[i].y;
    vmax2 = std::max(vmax2, v2);
  }
  double worst = 0;
  for (const ContactRow &r : w.contacts.rows) {
    const Vec2 xi = g.x[r.i];
    const double ri = g.radius[r.i];
    const double gap = r.j < 0 ? wallGap(xi, ri, r.j, w.scene.cell) : norm(g.x[r.j] - xi) - ri - g.radius[r.j];
    worst = std::max(worst, -gap);
  }
  const ContactError e = w.contacts.rows.empty() ? ContactError{} : contactError(w.contacts.rows, g.v);
  const double n_rows = static_cast<double>(w.contacts.rows.size());
  double sums[5] = {static_cast<double>(dw.n_owned), ke, mvy, n_rows, e.rms * e.rms * n_rows};
  dw.comm.sum(sums);
  o.n_grains = static_cast<std::size_t>(sums[0]);
  o.kinetic_energy = sums[1];
  o.mean_vy = sums[0] > 0 ? sums[2] / sums[0] : 0.0;
  o.n_contacts = static_cast<std::size_t>(sums[3]);
  o.max_speed = std::sqrt(dw.comm.max(vmax2));
  o.max_overlap = dw.comm.max(worst);
  o.contact_error.max_abs = dw.comm.max(e.max_abs);
  o.contact_error.rms = sums[3] > 0 ? std::sqrt(sums[4] / sums[3]) : 0.0;
  o.contact_error.rel_l2 = -1.0;
  if (w.gas) {
    o.p_bottom = w.gas->pBottom();
    o.p_top = w.gas->pTop();
    o.gas_mass = w.gas->gasMass();
    o.pressure_iters = w.profile.pressure_iterations;
  }
  return o;
}

void sumNodeColumns(const RankComm &comm, std::span<double> values, int nx, int ny, int rec) {
  const int R = comm.size(), q = comm.rank();
  if (R == 1) return;
  const std::size_t row = static_cast<std::size_t>(nx) * rec;
  auto at = [&](int j, int i) { return static_cast<std::size_t>(j) * row + static_cast<std::size_t>(i) * rec; };
  // This rank's band: the first and last column holding a value other than zero.
  int lo = nx, hi = -1;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i)
      for (int c = 0; c < rec; ++c)
        if (values[at(j, i) + c] != 0.0) {
          lo = std::min(lo, i);
          hi = std::max(hi, i);
        }
  std::vector<double> band(2 * static_cast<std::size_t>(R), 0.0);
  band[2 * q] = lo;
  band[2 * q + 1] = hi;
  comm.sum(band);  // small integers: exact
  std::vector<int> b_lo(R), b_hi(R);
  for (int r = 0; r < R; ++r) {
    b_lo[r] = static_cast<int>(band[2 * r]);
    b_hi[r] = static_cast<int>(band[2 * r + 1]);
  }
  // Rank r adds up columns [own[r], own[r + 1]): from the start of its band (the grid's first
  // column for rank 0). Its contributors must be r - 1 and r alone.
  std::vector<int> own(R + 1);
  own[0] = 0;
  own[R] = nx;
  bool neighbours_only = true;
  int reach_before = -1;  // the largest column reached by the ranks before r - 1
  for (int r = 0; r < R; ++r) {
    neighbours_only &= b_lo[r] <= b_hi[r] && (r == 0 || b_lo[r] >= b_lo[r - 1]) && reach_before < b_lo[r];
    if (r > 0) own[r] = b_lo[r];
    if (r >= 1) reach_before = std::max(reach_before, b_hi[r - 1]);
  }
  if (!neighbours_only) {
    comm.sum(values);
    return;
  }
  // My share of the right neighbour's columns goes to it; the left neighbour's share of mine comes.
  auto pack = [&](int c0, int c1) {
    std::vector<double> out;
    out.reserve(static_cast<std::size_t>(std::max(0, c1 - c0)) * ny * rec);
    for (int j = 0; j < ny; ++j)
      for (int i = c0; i < c1; ++i) out.insert(out.end(), values.begin() + at(j, i), values.begin() + at(j, i) + rec);
    return out;
  };
  const int send_end = q + 1 < R ? std::min(b_hi[q] + 1, own[q + 2]) : 0;
  const std::vector<double> send = q + 1 < R && send_end > own[q + 1] ? pack(own[q + 1], send_end) : std::vector<double>{};
  const int recv_end = q > 0 ? std::min(b_hi[q - 1] + 1, own[q + 1]) : 0;
  const std::vector<double> got = comm.exchange<double>(q + 1 < R ? q + 1 : -1, send, q > 0 ? q - 1 : -1, 71);
  if (q > 0 && recv_end > own[q]) {
    std::size_t k = 0;
    for (int j = 0; j < ny; ++j)
      for (int i = own[q]; i < recv_end; ++i)
        for (int c = 0; c < rec; ++c, ++k) values[at(j, i) + c] = got[k] + values[at(j, i) + c];  // rank order
  }
  // Every rank's columns to every rank.
  const std::vector<double> all = comm.allGather<double>(pack(own[q], own[q + 1]));
  std::size_t k = 0;
  for (int r = 0; r < R; ++r)
    for (int j = 0; j < ny; ++j)
      for (int i = own[r]; i < own[r + 1]; ++i)
        for (int c = 0; c < rec; ++c, ++k) values[at(j, i) + c] = all[k];
}

Grains gatherGrains(const DistributedWorld &dw) {
  const Grains &g = dw.w.grains;
  std::vector<GrainRecord> mine(dw.n_owned);
  for (std::size_t i = 0; i < dw.n_owned; ++i) mine[i] = record(g, i);
  std::vector<GrainRecord> all = dw.comm.gather<GrainRecord>(mine);
  std::sort(all.begin(), all.end(), [](const GrainRecord &a, const GrainRecord &b) { return a.id < b.id; });
  Grains out;
  out.density = g.density;
  for (const GrainRecord &r : all) append(out, r);
  return out;
}

uint64_t distributedStateHash(const DistributedWorld &dw) {
  Grains all = gatherGrains(dw);
  if (dw.comm.rank() != 0) return 0;
  World view;
  view.t = dw.w.t;
  view.step = dw.w.step;
  view.grains = std::move(all);
  uint64_t h = stateHash(view);
  if (dw.w.gas) {
    // stateHash's pressure part, as in one process.
    Fnv1a f;
    f.h = h;
    for (double p : dw.w.gas->pressure()) f.value(p);
    h = f.h;
  }
  return h;
}

}  // namespace gg
