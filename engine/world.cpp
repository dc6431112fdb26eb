#include "engine/world.hpp"

#include <algorithm>
#include <cstring>

#include <fmt/format.h>

#include "core/hash.hpp"
#include "engine/overlap_removal.hpp"
#include "engine/setup.hpp"
#include "solvers/contact/contact_error.hpp"

namespace gg {

std::vector<StageEntry> composeStep(const Scene &s);  // step.cpp

World makeWorld(const Scene &scene, Grains grains) {
  validateScene(scene);
  World w;
  w.scene = scene;
  grains.density = scene.grains.density;
  for (std::size_t i = 0; i < grains.size(); ++i)
    grains.inv_mass[i] = 1.0 / (scene.grains.density * Grains::sphereVolume(grains.radius[i]));
  validateGrains(grains, scene, scene.grains.source == GrainSource::List ? "grains.list" : "grain");
  w.grains = std::move(grains);
  diameterStats(w.grains, scene, w.d_max, w.d_mean);
  // Before the gas smooths them: the grid fields start from the moved positions.
  if (scene.grains.overlap_removal > 0 && scene.contacts.enabled)
    w.overlap_removal = removeOverlaps(w.grains, scene.cell, scene.walls.enabled, w.d_max,
                                       scene.grains.overlap_removal * w.d_max);
  w.contacts.solver = makeContactSolver(scene.contacts.solver);
  if (scene.gas.enabled) w.gas = std::make_unique<GasPhase>(scene.gas, scene.cell, w.grains);
  w.pipeline = composeStep(scene);
  return w;
}

Observables observe(const World &w) {
  Observables o;
  const Grains &g = w.grains;
  o.t = w.t;
  o.step = w.step;
  o.n_grains = g.size();
  o.n_contacts = w.contacts.rows.size();
  o.sweeps = w.profile.sweeps;
  o.residual = w.profile.residual;
  double ke = 0, mvy = 0, vmax2 = 0;
  for (std::size_t i = 0; i < g.size(); ++i) {
    const double m = 1.0 / g.inv_mass[i], v2 = dot(g.v[i], g.v[i]);
    ke += 0.5 * m * v2;
    mvy += g.v[i].y;
    vmax2 = std::max(vmax2, v2);
  }
  o.kinetic_energy = ke;
  o.mean_vy = g.size() ? mvy / static_cast<double>(g.size()) : 0.0;
  o.max_speed = std::sqrt(vmax2);
  // Overlap at the current positions over the contact rows (pairs that can overlap are rows).
  const CellBox &b = w.scene.cell;
  double worst = 0;
  for (const ContactRow &r : w.contacts.rows) {
    const Vec2 xi = g.x[r.i];
    const double ri = g.radius[r.i];
    const double gap = r.j < 0 ? wallGap(xi, ri, r.j, b) : norm(g.x[r.j] - xi) - ri - g.radius[r.j];
    worst = std::max(worst, -gap);
  }
  o.max_overlap = worst;
  o.contact_error = contactError(w.contacts.rows, g.v, g.inv_mass);
  if (w.gas) {
    o.p_bottom = w.gas->pBottom();
    o.p_top = w.gas->pTop();
    o.gas_mass = w.gas->gasMass();
    o.pressure_iters = w.profile.pressure_iterations;
  }
  return o;
}

Vec2 wallReaction(const World &w) {
  Vec2 sum{};
  for (const ContactRow &r : w.contacts.rows)
    if (r.j < 0) sum -= r.p * Vec2{r.nx, r.ny};  // the wall pushes the grain along -n
  return (1.0 / w.scene.time.h) * sum;
}

std::string nonFiniteReport(const World &w) {
  const int64_t k = w.profile.first_non_finite;
  if (k < 0 || static_cast<std::size_t>(k) >= w.grains.size()) return {};
  const Vec2 x = w.grains.x[k], v = w.grains.v[k];
  return fmt::format("the state is not finite after step {}, t = {:.9g} s: grain id {} (index {}) at x = ({:.6g}, {:.6g}) m "
                     "with v = ({:.6g}, {:.6g}) m/s", w.step, w.t, w.grains.id[k], k, x.x, x.y, v.x, v.y);
}

uint64_t stateHash(const World &w) {
  Fnv1a f;
  f.value(w.t);
  f.value(w.step);
  const Grains &g = w.grains;
  std::vector<uint32_t> by_id(g.size());
  for (std::size_t i = 0; i < g.size(); ++i) by_id[i] = static_cast<uint32_t>(i);
  std::sort(by_id.begin(), by_id.end(), [&](uint32_t a, uint32_t b) { return g.id[a] < g.id[b]; });
  for (uint32_t i : by_id) {
    f.value(g.id[i]);
    f.value(g.x[i]);
    f.value(g.v[i]);
  }
  if (w.gas)
    for (double p : w.gas->pressure()) f.value(p);
  return f.h;
}

}  // namespace gg
