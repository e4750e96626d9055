#pragma once
// Wall time of a phase, for LinearSolveTimings and the AMG-PCG report.

#include <chrono>

namespace ipsph {

using StopwatchClock = std::chrono::steady_clock;

inline double seconds_since(StopwatchClock::time_point start) {
  return std::chrono::duration<double>(StopwatchClock::now() - start).count();
}

}  // namespace ipsph
