#pragma once
// Growth rates of Fourier modes and the dissipation model [docs/MODEL.md §9].
#include <span>
#include <vector>

namespace gg::analysis {

struct LineFit {
  double slope = 0, intercept = 0;  // y = intercept + slope * t
  int points = 0;                   // finite points used
};
// Ordinary least squares of y against t over the points with t0 <= t <= t1 and finite y. NaN slope and
// intercept when fewer than two such points (or all at one time).
LineFit fitLine(std::span<const double> t, std::span<const double> y, double t0, double t1);

// Growth rate of each mode: the least-squares slope of ln A(k, t) over [t0, t1] (1/s).
// ln_a[s][n] is ln A of mode n at time t[s]; the result has one rate per mode.
std::vector<double> growthRates(std::span<const double> t, const std::vector<std::vector<double>> &ln_a,
                                double t0, double t1);

struct BoxAverage {
  double k_centre = 0;  // mean wave number of the box (cm^-1)
  double mean = 0;      // mean of the values in the box
  double stddev = 0;    // sample standard deviation (n - 1) of the values; 0 for a single value
  int count = 0;        // finite values in the box
};
// Averages in boxes of `box` consecutive modes (1-8, 9-16, ...); the last box may be partial. NaN values
// are skipped; a box with none gives NaN mean and stddev.
std::vector<BoxAverage> boxAverages(std::span<const double> k, std::span<const double> values, int box = 8);

// Impacts needed to remove the fraction F of momentum at restitution r: n(r) = ln(1 - F) / ln r.
double impactsToDissipate(double r, double fraction);

}  // namespace gg::analysis
