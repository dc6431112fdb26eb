// One step of docs/MODEL.md §7, composed at load time from the effects a scene enables. Each stage is
// a small free function named after the physics; step() runs the composed list and times each stage.
// Order note: detection and activation use x^n and v^n, so they run before the velocity updates
// (gravity, pressure force); this is docs/MODEL.md §7 steps 4-5 with the independent pair swapped.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <type_traits>
#include <variant>

#include "engine/setup.hpp"
#include "engine/world.hpp"

namespace gg {

const char *stageName(Stage s) {
  static constexpr const char *names[] = {"rain", "reorder", "smooth", "pressure", "detect", "colour",
                                          "pressure_force", "gravity", "contact_solve", "integrate"};
  return names[static_cast<int>(s)];
}

double StepProfile::total() const {
  double sum = 0;
  for (double s : seconds) sum += s;
  return sum;
}

namespace {

double cellSide(const World &w, const StepContext &ctx) { return w.d_max + ctx.detect.margin; }

void rainStage(World &w, const StepContext &, StepProfile &) { releaseRainBatch(w); }

void reorderStage(World &w, const StepContext &ctx, StepProfile &) {
  const int every = w.scene.contacts.reorder_interval;
  if (every <= 0 || w.step % every != 0) return;
  std::vector<uint32_t> order = spatialOrder(w.grains, w.scene.cell, cellSide(w, ctx));
  w.grains.permute(order);
  w.contacts.warm.permute(order);
}

void smoothStage(World &w, const StepContext &, StepProfile &) { w.gas->smooth(w.grains); }

void pressureStage(World &w, const StepContext &ctx, StepProfile &prof) {
  PressureSolveStatus st = w.gas->solvePressure(ctx.h);
  prof.pressure_iterations = st.iterations;
  prof.pressure_ok = st.ok;
  prof.pressure_message = st.message;
}

void detectStage(World &w, const StepContext &ctx, StepProfile &) {
  ContactState &c = w.contacts;
  binGrains(w.grains, w.scene.cell, cellSide(w, ctx), c.cells);
  detectContacts(w.grains, c.cells, ctx.detect, c.warm, c.rows, &c.strip_begin, &c.detect_scratch);
}

// The layout of the rows as the colour stage fills it, kept across steps (its vectors reused).
template <class L>
L &layoutAs(RowLayout &layout) {
  if (L *l = std::get_if<L>(&layout)) return *l;
  return layout.emplace<L>();
}

void colourStage(World &w, const StepContext &, StepProfile &) {
  ContactState &c = w.contacts;
  colourContacts(c.rows, w.grains.size(), w.scene.contacts.max_colours, layoutAs<ColourLayout>(c.layout), c.scratch);
}

void bandColourStage(World &w, const StepContext &, StepProfile &) {
  ContactState &c = w.contacts;
  colourBands(c.rows, c.strip_begin, w.scene.contacts.bands, w.grains.size(), w.scene.contacts.max_colours,
              layoutAs<BandColourLayout>(c.layout), c.scratch);
}

void bandStage(World &w, const StepContext &, StepProfile &) {
  partitionBands(w.contacts.strip_begin, w.scene.contacts.bands, layoutAs<BandLayout>(w.contacts.layout));
}

// The colour stage of a row layout; null for rows in detection order.
StageFn layoutStage(RowLayoutKind k) {
  switch (k) {
    case RowLayoutKind::Detection: return nullptr;
    case RowLayoutKind::Colours: return colourStage;
    case RowLayoutKind::Bands: return bandStage;
    case RowLayoutKind::BandColours: return bandColourStage;
  }
  return nullptr;
}

void pressureForceStage(World &w, const StepContext &ctx, StepProfile &) {
  w.gas->applyPressureForce(w.grains, ctx.h);
}

void gravityStage(World &w, const StepContext &ctx, StepProfile &) {
  const Vec2 dv = ctx.h * ctx.gravity;
  Vec2 *v = w.grains.v.data();
  tbb::parallel_for(std::size_t(0), w.grains.size(), [=](std::size_t i) { v[i] += dv; });
}

void solveContactsStage(World &w, const StepContext &ctx, StepProfile &prof) {
  ContactState &c = w.contacts;
  ContactSolveStats st = std::visit(
      [&](auto &s) {
        using Layout = typename std::decay_t<decltype(s)>::Layout;
        return s.solve(c.rows, layoutAs<Layout>(c.layout), w.grains.v, w.grains.inv_mass, ctx.solve);
      },
      c.solver);
  prof.sweeps = st.sweeps;
  prof.row_updates = st.row_updates;
  prof.residual = st.residual;
  prof.contacts_converged = st.converged;
  if (w.scene.contacts.adaptive_relaxation) c.relax.record(w.scene.contacts.relaxation, w.step, st.sweeps, st.converged);
  c.warm.store(c.rows, w.grains.size());
}

void integrateStage(World &w, const StepContext &ctx, StepProfile &prof) {
  const double h = ctx.h;
  Vec2 *x = w.grains.x.data();
  const Vec2 *v = w.grains.v.data();
  // Fused with the update, so that it costs no extra pass: the lowest index whose new position is
  // not finite (x.x + x.y is NaN or infinite iff a component is), the same for any worker count.
  auto lower = [](int64_t a, int64_t b) { return a < 0 ? b : (b < 0 ? a : std::min(a, b)); };
  prof.first_non_finite = tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, w.grains.size()), int64_t(-1),
      [=](const tbb::blocked_range<std::size_t> &r, int64_t found) {
        for (std::size_t i = r.begin(); i < r.end(); ++i) {
          x[i] += h * v[i];
          if (!std::isfinite(x[i].x + x[i].y)) found = lower(found, static_cast<int64_t>(i));
        }
        return found;
      },
      lower);
}

StepContext makeContext(const World &w) {
  double vmax = 0;
  for (const Vec2 &v : w.grains.v) vmax = std::max(vmax, dot(v, v));
  return makeStepContext(w, std::sqrt(vmax));
}

}  // namespace

StepContext makeStepContext(const World &w, double vmax) {
  const Scene &s = w.scene;
  StepContext ctx;
  ctx.h = s.time.h;
  ctx.gravity = {0.0, s.gravity.enabled ? -s.gravity.g : 0.0};
  // The margin must also cover the fastest approach within a step, or a fast grain tunnels.
  ctx.detect = {ctx.h, std::max(s.contacts.margin * w.d_max, 2.0 * vmax * ctx.h),
                s.contacts.restitution, s.contacts.predictive, s.contacts.activation_gamma, s.contacts.overlap_correction,
                s.walls.enabled, s.cell};
  ctx.solve = {s.contacts.tolerance, s.contacts.max_sweeps,
               s.contacts.adaptive_relaxation ? w.contacts.relax.omegaForStep(s.contacts.relaxation, w.step)
                                              : s.contacts.relaxation,
               s.contacts.active_set,
               s.contacts.stop_rule == ContactStopRule::ContactError ? s.contacts.error_tolerance : 0.0};
  ctx.max_displacement = vmax * ctx.h;
  return ctx;
}

std::vector<StageEntry> composeStep(const Scene &s) {
  std::vector<StageEntry> p;
  const bool contacts = s.contacts.enabled;
  if (s.grains.source == GrainSource::Rain) p.push_back({Stage::Rain, rainStage});
  if (contacts) p.push_back({Stage::Reorder, reorderStage});
  if (s.gas.enabled) {
    p.push_back({Stage::Smooth, smoothStage});
    p.push_back({Stage::Pressure, pressureStage});
  }
  if (contacts) {
    p.push_back({Stage::Detect, detectStage});
    if (StageFn lay = layoutStage(contactSolverInfo(s.contacts.solver).layout)) p.push_back({Stage::Colour, lay});
  }
  if (s.gas.enabled) p.push_back({Stage::PressureForce, pressureForceStage});
  if (s.gravity.enabled) p.push_back({Stage::Gravity, gravityStage});
  if (contacts) p.push_back({Stage::SolveContacts, solveContactsStage});
  p.push_back({Stage::Integrate, integrateStage});
  return p;
}

void step(World &w) {
  const StepContext ctx = makeContext(w);
  StepProfile prof;
  prof.max_displacement = ctx.max_displacement;
  for (const StageEntry &stage : w.pipeline) {
    const auto t0 = std::chrono::steady_clock::now();
    stage.run(w, ctx, prof);
    prof.seconds[static_cast<int>(stage.id)] =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  w.profile = prof;
  ++w.step;
  w.t = static_cast<double>(w.step) * ctx.h;  // no accumulated round-off in t
}

std::vector<Stage> composedStages(const World &w) {
  std::vector<Stage> s;
  for (const StageEntry &e : w.pipeline) s.push_back(e.id);
  return s;
}

}  // namespace gg
