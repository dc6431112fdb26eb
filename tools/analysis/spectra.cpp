// Row spectra, moments and the interface scan. FFTW plans live in RealDft, made once per row length.
#include "tools/analysis/spectra.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>

namespace gg::analysis {

RealDft::RealDft(int n) : n_(n) {
  if (n < 2) throw std::invalid_argument(fmt::format("RealDft: length {} < 2", n));
  in_ = fftw_alloc_real(std::size_t(n));
  out_ = fftw_alloc_complex(std::size_t(n / 2 + 1));
  // FFTW_ESTIMATE: planning does not touch the arrays and costs nothing next to reading a snapshot.
  plan_ = fftw_plan_dft_r2c_1d(n, in_, out_, FFTW_ESTIMATE);
  if (!plan_) throw std::runtime_error(fmt::format("RealDft: FFTW could not plan length {}", n));
}

RealDft::~RealDft() {
  if (plan_) fftw_destroy_plan(plan_);
  fftw_free(in_);
  fftw_free(out_);
}

void RealDft::amplitudes(std::span<const double> row, std::span<double> out) {
  if (int(row.size()) != n_ || int(out.size()) != n_ / 2 + 1)
    throw std::invalid_argument(fmt::format("RealDft({}): row {} / out {} of the wrong length", n_, row.size(),
                                            out.size()));
  for (int i = 0; i < n_; ++i) in_[i] = row[std::size_t(i)];
  fftw_execute(plan_);
  const double inv_n = 1.0 / n_;
  for (int m = 0; m <= n_ / 2; ++m) {
    const double mag = std::hypot(out_[m][0], out_[m][1]) * inv_n;
    const bool single = (m == 0) || (2 * m == n_);  // mean and Nyquist have no mirror partner
    out[std::size_t(m)] = single ? mag : 2.0 * mag;
  }
}

RealDft &DftCache::get(int n) {
  auto &slot = plans_[n];
  if (!slot) slot = std::make_unique<RealDft>(n);
  return *slot;
}

std::vector<double> waveNumbers(int n_nodes, double width_m) {
  const double width_cm = width_m * 100.0;
  std::vector<double> k(std::size_t(n_nodes / 2));
  for (int n = 1; n <= n_nodes / 2; ++n) k[std::size_t(n - 1)] = n / width_cm;
  return k;
}

RowSpectrum rowAveragedSpectrum(DftCache &dft, const Field2D &rho, double width_m, RowSelection rows) {
  RowSpectrum s;
  const int nx = rho.nx, half = nx / 2;
  s.k = waveNumbers(nx, width_m);
  s.power.assign(std::size_t(half), 0.0);
  RealDft &plan = dft.get(nx);
  std::vector<double> amp(std::size_t(half + 1));
  for (int j = 0; j < rho.ny; ++j) {
    std::span<const double> row(rho.v.data() + std::size_t(j) * nx, std::size_t(nx));
    if (rows == RowSelection::WithGrains) {
      bool any = false;
      for (double v : row) any = any || v > 0.0;
      if (!any) continue;
    }
    plan.amplitudes(row, amp);
    for (int n = 1; n <= half; ++n) s.power[std::size_t(n - 1)] += amp[std::size_t(n)] * amp[std::size_t(n)];
    ++s.rows_used;
  }
  if (s.rows_used > 0)
    for (double &p : s.power) p /= s.rows_used;
  return s;
}

SpectralMoments spectralMoments(std::span<const double> k, std::span<const double> power) {
  double sum = 0, sum_k = 0;
  for (std::size_t n = 0; n < k.size(); ++n) {
    sum += power[n];
    sum_k += k[n] * power[n];
  }
  SpectralMoments m;
  if (!(sum > 0)) {
    m.mean_k = m.sigma_k = std::numeric_limits<double>::quiet_NaN();
    return m;
  }
  m.mean_k = sum_k / sum;
  // Two passes: the central second moment avoids the cancellation of <k^2> - <k>^2 (same quantity).
  double var = 0;
  for (std::size_t n = 0; n < k.size(); ++n) var += (k[n] - m.mean_k) * (k[n] - m.mean_k) * power[n];
  m.sigma_k = std::sqrt(var / sum);
  return m;
}

InterfaceProfile findInterface(const Field2D &rho2, std::span<const double> y_nodes, double threshold) {
  if (int(y_nodes.size()) != rho2.ny)
    throw std::invalid_argument(fmt::format("findInterface: {} y nodes for {} rows", y_nodes.size(), rho2.ny));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  InterfaceProfile out;
  out.h.assign(std::size_t(rho2.nx), nan);
  out.y_enter.assign(std::size_t(rho2.nx), nan);
  for (int i = 0; i < rho2.nx; ++i) {
    int j = rho2.ny - 1;
    while (j >= 0 && rho2.at(j, i) < threshold) --j;  // dilute rows above the material
    if (j < 0) {                                      // no dense node in this column
      out.h[std::size_t(i)] = y_nodes.back();
      continue;
    }
    out.y_enter[std::size_t(i)] = y_nodes[std::size_t(j)];
    while (j >= 0 && rho2.at(j, i) >= threshold) --j;  // through the dense material
    out.h[std::size_t(i)] = j >= 0 ? y_nodes[std::size_t(j)] : 0.0;
  }
  return out;
}

std::vector<double> interfaceSpectrum(DftCache &dft, std::span<const double> h) {
  const int n = int(h.size());
  double mean = 0;
  for (double v : h) mean += v;
  mean /= n;
  std::vector<double> row(h.begin(), h.end());
  for (double &v : row) v -= mean;
  std::vector<double> amp(std::size_t(n / 2 + 1));
  dft.get(n).amplitudes(row, amp);
  return {amp.begin() + 1, amp.end()};
}

}  // namespace gg::analysis
