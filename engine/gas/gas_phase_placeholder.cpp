// Temporary: the gas phase is being written (issue 3). Constructing one throws.
#include <stdexcept>

#include "engine/gas/gas_phase.hpp"

namespace gg {
struct GasPhase::Impl {};
GasPhase::GasPhase(const GasSettings &, const CellBox &, const Grains &) { throw std::runtime_error("gas phase not built yet"); }
GasPhase::~GasPhase() = default;
GasPhase::GasPhase(GasPhase &&) noexcept = default;
GasPhase &GasPhase::operator=(GasPhase &&) noexcept = default;
void GasPhase::smooth(const Grains &) {}
PressureSolveStatus GasPhase::solvePressure(double) { return {}; }
void GasPhase::applyPressureForce(Grains &, double) const {}
const GasGrid &GasPhase::grid() const { static GasGrid g; return g; }
std::span<const double> GasPhase::rho2() const { return {}; }
std::span<const double> GasPhase::pressure() const { return {}; }
std::span<const double> GasPhase::ux() const { return {}; }
std::span<const double> GasPhase::uy() const { return {}; }
std::span<double> GasPhase::pressureMutable() { return {}; }
double GasPhase::pBottom() const { return 0; }
double GasPhase::pTop() const { return 0; }
double GasPhase::gasMass() const { return 0; }
}  // namespace gg
