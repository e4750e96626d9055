#pragma once
// The IPC log barrier (Li et al. 2020, "Incremental Potential Contact", eq. 6) as a scalar
// function of the distance d with activation distance d_hat:
//   b(d) = -(d - d_hat)^2 ln(d / d_hat)  for 0 < d < d_hat,   0 for d >= d_hat,  +inf for d <= 0.
// It is C2 at d_hat, convex on (0, d_hat), and b'(d) <= 0 there.

#include <cmath>
#include <limits>

namespace ipsph {

inline double barrier(double d, double d_hat) {
  if (d <= 0) return std::numeric_limits<double>::infinity();
  if (d >= d_hat) return 0.0;
  const double t = d - d_hat;
  return -t * t * std::log(d / d_hat);
}

inline double barrier_first_derivative(double d, double d_hat) {
  if (d <= 0 || d >= d_hat) return 0.0;
  const double t = d - d_hat;
  return -2.0 * t * std::log(d / d_hat) - t * t / d;
}

inline double barrier_second_derivative(double d, double d_hat) {
  if (d <= 0 || d >= d_hat) return 0.0;
  const double t = d - d_hat;
  return -2.0 * std::log(d / d_hat) - 4.0 * t / d + t * t / (d * d);
}

}  // namespace ipsph
