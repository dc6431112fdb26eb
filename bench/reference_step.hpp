#pragma once
// The next step's contact problem of a stored hard state (`gasgrain state make NAME`), solved to
// rounding by the Newton solver: the reference of the bench programs that compare solvers or error
// measures on the same problem (gasgrain_siconos, gasgrain_error_bound).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/scene.hpp"
#include "engine/world.hpp"
#include "io/checkpoint.hpp"
#include "io/scene_file.hpp"
#include "solvers/contact/gauss_seidel.hpp"
#include "tools/driver/hard_states.hpp"

namespace gg::bench {

struct ReferenceStep {
  std::vector<ContactRow> rows;  // the step's rows, impulses the reference's
  std::vector<double> warm;      // per row: the impulse the engine's warm start gives it (the state's
                                 // for the same pair of grains, by id; 0 for a new pair) (N s)
  std::vector<Vec2> v_free, v_ref;  // before the contact impulses, and the reference's (m/s)
  std::vector<double> inv_m;        // (1/kg)
  std::vector<uint32_t> id;         // the grains' ids, in the order of v_free and v_ref
  double gh = 0;                    // g h (m/s)
  bool converged = true;            // false: the Newton solve stopped on its cap (its best iterate)
};

// The largest |v_i - ref_i| over the grains, the two in the same order (m/s).
inline double maxVelocityError(std::span<const Vec2> v, std::span<const Vec2> ref) {
  double e = 0;
  for (std::size_t i = 0; i < v.size(); ++i) e = std::max(e, std::hypot(v[i].x - ref[i].x, v[i].y - ref[i].y));
  return e;
}

// A row's grains by identity (ids survive the reordering of the step); a wall by its code.
inline uint64_t grainPairKey(uint32_t id_i, int32_t j, const std::vector<uint32_t> &ids) {
  const uint64_t b = j >= 0 ? ids[static_cast<std::size_t>(j)] : (uint64_t{1} << 31) + static_cast<uint64_t>(-j);
  return (uint64_t{id_i} << 32) | b;
}

// `overrides` (e.g. GASGRAIN_BENCH_SET's) come before the reference's own contact settings, which
// therefore win: a scene knob of the physics applies to the reference, a stopping rule does not.
inline ReferenceStep referenceStep(const HardState &hs, std::vector<std::string> overrides = {}) {
  const StoredHardState st = storedHardState(hs, hardStatesDir());
  if (!st.stored) throw std::runtime_error(fmt::format("state {} is not stored: `gasgrain state make {}`", hs.name, hs.name));
  const Checkpoint c = readCheckpoint(st.file);
  for (const char *o : {"contacts.solver=newton", "contacts.stop_rule=impulse-change", "contacts.tolerance=1e-13",
                        "contacts.max_sweeps=10000", "contacts.adaptive_relaxation=false", "contacts.active_set=false"})
    overrides.emplace_back(o);
  const Scene scene = parseScene(c.scene_toml, "stored state " + hs.name, overrides);
  World w = makeWorld(scene, Grains{});
  restoreState(w, c);
  std::unordered_map<uint64_t, double> warm;  // the state's warm start by grain ids
  const WarmStart &ws = w.contacts.warm;
  for (std::size_t i = 0; i + 1 < ws.start.size(); ++i)
    for (uint32_t e = ws.start[i]; e < ws.start[i + 1]; ++e) warm[grainPairKey(w.grains.id[i], ws.partner[e], w.grains.id)] = ws.p[e];
  step(w);
  ReferenceStep r;
  r.converged = w.profile.contacts_converged;
  r.rows = w.contacts.rows;
  r.v_ref = w.grains.v;
  r.inv_m = w.grains.inv_mass;
  r.id = w.grains.id;
  r.gh = gravityStepVelocity(w.scene);
  r.v_free = r.v_ref;  // v_free = v_ref - M^-1 J^T p_ref, row by row in row order
  r.warm.reserve(r.rows.size());
  for (ContactRow row : r.rows) {
    const auto it = warm.find(grainPairKey(w.grains.id[static_cast<std::size_t>(row.i)], row.j, w.grains.id));
    r.warm.push_back(it == warm.end() ? 0.0 : it->second);
    row.p = -row.p;
    applyImpulse(row, r.v_free.data(), r.inv_m.data());
  }
  return r;
}

}  // namespace gg::bench
