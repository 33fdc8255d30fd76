// First-return sweeps over (θ̇1^(1), T_set): the maps of Figs. 3 and 4, on a thread pool.
#include <atomic>
#include <cmath>
#include <limits>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <string>

#include "invalid_value.h"
#include "wheelgait/analysis.h"

namespace wheelgait {
namespace {

using detail::invalid_value;
using detail::require;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

}  // namespace

double SweepAxis::value(int i) const {
  if (n <= 1) return min;
  return min + (max - min) * static_cast<double>(i) / static_cast<double>(n - 1);
}

void SweepGrid::validate() const {
  const auto check = [](const SweepAxis& a, const std::string& name) {
    if (!std::isfinite(a.min)) throw invalid_value(name + ".min", a.min, "must be finite");
    if (!std::isfinite(a.max)) throw invalid_value(name + ".max", a.max, "must be finite");
    if (a.n < 1) throw invalid_value(name + ".n", a.n, "must be >= 1");
  };
  check(dtheta1_first, "dtheta1_first");
  check(T_set, "T_set");
  for (int j = 0; j < T_set.n; ++j)
    if (!(T_set.value(j) > 0))
      throw invalid_value("T_set", T_set.value(j), "grid values must be > 0");
}

namespace {

// θ̇1⁺ per unit θ̇⁻ of the Eq. (20) impact (linear in the rates at fixed angles).
double impact_gain(const ReturnMap& map) {
  const double gain = paper_start_post_impact(map.model(), 1.0)[2];
  if (!(std::abs(gain) > 1e-12)) throw std::invalid_argument("the Eq. (20) impact gain is zero");
  return gain;
}

SweepPoint sweep_point(const ReturnMap& map, const SweepGrid& grid, double gain, std::size_t k) {
  const std::size_t n_t = grid.T_set.n;
  SweepPoint p;
  p.dtheta1_first = grid.dtheta1_first.value(static_cast<int>(k / n_t));
  p.T_set = grid.T_set.value(static_cast<int>(k % n_t));
  p.dtheta1_second = p.difference = kNaN;
  State post;
  try {
    post = paper_start_post_impact(map.model(), p.dtheta1_first / gain);
  } catch (const std::invalid_argument&) {
    p.outcome = Outcome::kScuff;  // the Eq. (20) impact itself cannot take off
  }
  if (p.outcome != Outcome::kScuff) {
    const StrideResult s = map.stride(post, p.T_set);
    p.outcome = s.outcome;
    p.early_contact = s.diagnostics.early_contact;
    p.period = s.diagnostics.period;
    p.fz_min = s.diagnostics.fz_min;
    if (s.walking()) {
      p.dtheta1_second = s.post[2];
      p.difference = s.post[2] - post[2];
    }
  }
  return p;
}

}  // namespace

void sweep_first_return_range(const ReturnMap& map, const SweepGrid& grid, std::size_t begin,
                              std::size_t end, SweepPoint* out) {
  const double gain = impact_gain(map);
  for (std::size_t k = begin; k < end; ++k) out[k] = sweep_point(map, grid, gain, k);
}

std::vector<SweepPoint> sweep_first_return(
    const ReturnMap& map, const SweepGrid& grid, ThreadPool& pool,
    const std::function<void(std::size_t, std::size_t)>& progress) {
  grid.validate();
  const double gain = impact_gain(map);
  const std::size_t total =
      static_cast<std::size_t>(grid.dtheta1_first.n) * static_cast<std::size_t>(grid.T_set.n);
  std::vector<SweepPoint> points(total);

  // Dynamic scheduling: each pool thread takes the next index; results go to their own slot, so
  // the output does not depend on which thread computed what.
  std::atomic<std::size_t> next{0};
  std::mutex progress_mutex;
  std::size_t done = 0;
  const int threads = pool.threads();
  pool.parallel_for(static_cast<std::size_t>(threads), [&](std::size_t, std::size_t) {
    for (std::size_t k; (k = next.fetch_add(1)) < total;) {
      points[k] = sweep_point(map, grid, gain, k);
      if (progress) {
        const std::lock_guard<std::mutex> lock(progress_mutex);
        progress(++done, total);
      }
    }
  });
  return points;
}

}  // namespace wheelgait
