#pragma once
// Initial grains for a scene: generators (lattice, list, geometric deposition), raining batches,
// placement of a stored packing (flip / translate / trim) and validation of input grains.
#include <cstdint>
#include <string>

#include "core/grains.hpp"
#include "core/scene.hpp"

namespace gg {

struct World;

// Counter-based uniform random number in [0, 1) from (seed, stream, k): no RNG state to store, so
// runs are reproducible and checkpoints need no generator state.
double uniform01(uint64_t seed, uint64_t stream, uint64_t k);
// Diameter of grain k, uniform in [d_min, d_max] (m).
double grainDiameter(const GrainSettings &g, uint64_t k);

// Grains for sources Lattice, List and Deposit (Rain starts empty; Packing is read by engine/io).
Grains generateGrains(const Scene &s);
// Geometric deposition: each grain falls at a random x and slides down to rest on two supports
// (grains or walls); the result has overlaps below 1e-9 d. Then relax it with contact dynamics.
Grains depositGrains(const Scene &s);
// Releases the next raining batch when its time has come (stage Rain).
void releaseRainBatch(World &w);
// Places a stored packing into the scene's cell (transform, crop, labels); velocities zeroed.
void placePacking(Grains &g, const Scene &s);
// Moves each grain's centre by grains.perturbation * d_i * (a, b), a and b uniform in [-1, 1), drawn in
// grain order from std::mt19937_64(grains.perturbation_seed); nothing when the perturbation is 0.
// Applied to the initial grains of every source (generateGrains, placePacking).
void perturbGrains(Grains &g, const GrainSettings &s);
// Assigns band labels (alternating 0/1 by initial height) when scene.grains.band_height > 0.
void assignBandLabels(Grains &g, double band_height);
// Throws SceneError naming the grain (`what` names where grains came from) when a grain is not
// finite, has a non-positive radius, lies outside the cell or overlaps another beyond tolerance.
void validateGrains(const Grains &g, const Scene &s, const std::string &what);
// Throws SceneError for settings out of range (each field, its value and the allowed range).
void validateScene(const Scene &s);
// The grains' largest and mean diameters (m); scene d_max for an empty (raining) start.
void diameterStats(const Grains &g, const Scene &s, double &d_max, double &d_mean);

}  // namespace gg
