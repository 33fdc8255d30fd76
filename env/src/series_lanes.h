// What the Taylor series' recurrences share (zero_dynamics.cc, error_series.cc): two-lane vectors
// and the reciprocals of the orders.
#pragma once

#include "wheelgait/taylor.h"

namespace wheelgait {
namespace series_detail {

// Two lanes (GCC's and Clang's vector extension: SSE2's registers where there are some); each
// lane rounds as a scalar.
typedef double Lanes __attribute__((vector_size(16)));

// 1/n, and (-1/n, 1/n): a sine's and cosine's recurrence gives (n sin_n, -n cos_n) swapped.
struct Reciprocals {
  double v[kMaxTaylorOrder + 2];
  constexpr Reciprocals() : v() {
    for (int n = 1; n < kMaxTaylorOrder + 2; ++n) v[n] = 1.0 / n;
  }
};
inline constexpr Reciprocals kInv;
struct ReciprocalPairs {
  Lanes v[kMaxTaylorOrder + 1];
  ReciprocalPairs() {
    for (int n = 1; n <= kMaxTaylorOrder; ++n) v[n] = Lanes{-1.0 / n, 1.0 / n};
  }
};
inline const ReciprocalPairs kInvPair;

}  // namespace series_detail
}  // namespace wheelgait
