// Least-squares growth rates, box averages and n(r).
#include "tools/analysis/growth.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>

namespace gg::analysis {
namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}

LineFit fitLine(std::span<const double> t, std::span<const double> y, double t0, double t1) {
  if (t.size() != y.size()) throw std::invalid_argument("fitLine: t and y differ in length");
  // Centred sums (about the mean time) keep the normal equations well conditioned.
  double st = 0, sy = 0;
  int n = 0;
  for (std::size_t s = 0; s < t.size(); ++s)
    if (t[s] >= t0 && t[s] <= t1 && std::isfinite(y[s])) {
      st += t[s];
      sy += y[s];
      ++n;
    }
  LineFit fit;
  fit.points = n;
  fit.slope = fit.intercept = kNaN;
  if (n < 2) return fit;
  const double tm = st / n, ym = sy / n;
  double stt = 0, sty = 0;
  for (std::size_t s = 0; s < t.size(); ++s)
    if (t[s] >= t0 && t[s] <= t1 && std::isfinite(y[s])) {
      stt += (t[s] - tm) * (t[s] - tm);
      sty += (t[s] - tm) * (y[s] - ym);
    }
  if (!(stt > 0)) return fit;
  fit.slope = sty / stt;
  fit.intercept = ym - fit.slope * tm;
  return fit;
}

std::vector<double> growthRates(std::span<const double> t, const std::vector<std::vector<double>> &ln_a,
                                double t0, double t1) {
  if (ln_a.size() != t.size()) throw std::invalid_argument("growthRates: one row of ln A per time needed");
  const std::size_t modes = ln_a.empty() ? 0 : ln_a.front().size();
  std::vector<double> rates(modes, kNaN), column(t.size());
  for (std::size_t n = 0; n < modes; ++n) {
    for (std::size_t s = 0; s < t.size(); ++s) column[s] = n < ln_a[s].size() ? ln_a[s][n] : kNaN;
    rates[n] = fitLine(t, column, t0, t1).slope;
  }
  return rates;
}

std::vector<BoxAverage> boxAverages(std::span<const double> k, std::span<const double> values, int box) {
  if (k.size() != values.size() || box < 1) throw std::invalid_argument("boxAverages: bad arguments");
  std::vector<BoxAverage> out;
  for (std::size_t b = 0; b < k.size(); b += std::size_t(box)) {
    const std::size_t e = std::min(k.size(), b + std::size_t(box));
    BoxAverage a;
    double sk = 0, sv = 0;
    for (std::size_t n = b; n < e; ++n) sk += k[n];
    a.k_centre = sk / double(e - b);
    for (std::size_t n = b; n < e; ++n)
      if (std::isfinite(values[n])) {
        sv += values[n];
        ++a.count;
      }
    if (a.count == 0) {
      a.mean = a.stddev = kNaN;
    } else {
      a.mean = sv / a.count;
      double ss = 0;
      for (std::size_t n = b; n < e; ++n)
        if (std::isfinite(values[n])) ss += (values[n] - a.mean) * (values[n] - a.mean);
      a.stddev = a.count > 1 ? std::sqrt(ss / (a.count - 1)) : 0.0;
    }
    out.push_back(a);
  }
  return out;
}

double impactsToDissipate(double r, double fraction) {
  if (!(r > 0 && r < 1) || !(fraction > 0 && fraction < 1))
    throw std::invalid_argument(fmt::format("n(r): need 0 < r < 1 and 0 < F < 1, got r = {}, F = {}", r, fraction));
  return std::log(1.0 - fraction) / std::log(r);
}

}  // namespace gg::analysis
