#pragma once
// Fourier analysis of the solid fraction and of the interface [docs/MODEL.md §9].
//
// Conventions (docs/ANALYSIS.md):
//  - wave numbers k_n = n / W in cm^-1, without 2 pi, n = 1 ... N/2 (k = 0 excluded);
//  - one-sided amplitudes: for a row f_i = a sin(2 pi n x_i / W) the amplitude of mode n is exactly a
//    (A_n = 2 |F_n| / N for 0 < n < N/2, A_{N/2} = |F_{N/2}| / N, F the unnormalised DFT);
//  - the row power is A_n^2; the solid-fraction spectrum S(k) is its mean over the rows of interest.
#include <fftw3.h>

#include <map>
#include <memory>
#include <span>
#include <vector>

#include "tools/analysis/snapshot_io.hpp"

namespace gg::analysis {

// One real-to-complex DFT of a fixed length: the FFTW plan is made once here and only executed after.
class RealDft {
 public:
  explicit RealDft(int n);
  ~RealDft();
  RealDft(const RealDft &) = delete;
  RealDft &operator=(const RealDft &) = delete;
  int size() const { return n_; }
  // One-sided amplitudes of `row` (length n): out[m] for m = 0 ... n/2; out[0] is |mean|.
  void amplitudes(std::span<const double> row, std::span<double> out);

 private:
  int n_;
  double *in_ = nullptr;
  fftw_complex *out_ = nullptr;
  fftw_plan plan_ = nullptr;
};

// Keeps one RealDft per row length, created on first use and reused for every later row.
class DftCache {
 public:
  RealDft &get(int n);

 private:
  std::map<int, std::unique_ptr<RealDft>> plans_;
};

// k_n = n / W (cm^-1), n = 1 ... N/2, for N nodes across a width W (m).
std::vector<double> waveNumbers(int n_nodes, double width_m);

enum class RowSelection {
  WithGrains,  // rows where some node has a positive solid fraction (default)
  All,         // every grid row
};

struct RowSpectrum {
  std::vector<double> k;      // (cm^-1), n = 1 ... N/2
  std::vector<double> power;  // S(k): mean over the rows used of A_n^2 (solid fraction squared)
  int rows_used = 0;
};
// Row-averaged power spectrum of a field (solid fraction) across a cell of width W (m).
RowSpectrum rowAveragedSpectrum(DftCache &dft, const Field2D &rho, double width_m,
                                RowSelection rows = RowSelection::WithGrains);

struct SpectralMoments {
  double mean_k = 0;   // <k> = sum k S / sum S (cm^-1)
  double sigma_k = 0;  // sqrt(<k^2> - <k>^2) (cm^-1), evaluated as sqrt(sum (k - <k>)^2 S / sum S)
};
// NaN moments when the power is zero everywhere.
SpectralMoments spectralMoments(std::span<const double> k, std::span<const double> power);

// Interface by the top-down scan of each grid column [docs/MODEL.md §9]. In column i the scan starts at the top
// row, passes any dilute rows above the material, enters the dense material at the first node with
// rho2 >= threshold (y_enter) and stops at the first node below it with rho2 < threshold: its y is h.
// A column with no dense node (dilute from top to bottom) has h = y of the top row and y_enter = NaN; a
// column dense down to the bottom row has h = 0 (the interface is the bottom wall).
struct InterfaceProfile {
  std::vector<double> h;        // interface height per column (m)
  std::vector<double> y_enter;  // top of the dense material per column (m)
};
InterfaceProfile findInterface(const Field2D &rho2, std::span<const double> y_nodes, double threshold);

// One-sided amplitudes |h^(k)| of the interface with its mean removed, n = 1 ... N/2 (unit of h).
std::vector<double> interfaceSpectrum(DftCache &dft, std::span<const double> h);

}  // namespace gg::analysis
