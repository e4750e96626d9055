// The IP solver's run counters survive a checkpoint: IpStats::to_json / from_json restore
// every one, and summary.json shows the line search's counts (solvers/ip/ip_stats.hpp).

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "solvers/ip/ip_stats.hpp"

namespace ipsph {
namespace {

/// Two steps' reports with every counter non-zero and distinct.
IpStats busy_stats() {
  IpStats stats;
  NewtonReport a;
  a.iterations = 7, a.backtracks = 5, a.curvature_jumps = 3, a.reversal_steps = 2;
  a.extrapolation_steps = 4;
  a.line_search_failures = 1, a.activated_directions = 4, a.activated_rows = 9;
  a.activation_fallbacks = 1, a.hit_cap = true;
  NewtonReport b = a;
  b.iterations = 3, b.reversal_steps = 5, b.extrapolation_steps = 7, b.hit_cap = false;
  stats.add(a);
  stats.add(b);
  return stats;
}

TEST(IpStats, ACheckpointRestoresEveryCounter) {
  const IpStats before = busy_stats();
  IpStats after;
  after.from_json(before.to_json());
  EXPECT_EQ(after.to_json(), before.to_json());
  EXPECT_EQ(after.reversal_steps, 7);
  EXPECT_EQ(after.extrapolation_steps, 11);
  EXPECT_EQ(after.curvature_jumps, 6);
  EXPECT_EQ(after.backtracks, 10);
}

TEST(IpStats, TheSummaryCountsTheLineSearchsStarts) {
  nlohmann::json summary;
  busy_stats().write(summary);
  EXPECT_EQ(summary.at("line_search_reversal_steps").get<long>(), 7);
  EXPECT_EQ(summary.at("line_search_extrapolation_steps").get<long>(), 11);
  EXPECT_EQ(summary.at("line_search_curvature_jumps").get<long>(), 6);
  EXPECT_EQ(summary.at("line_search_backtracks").get<long>(), 10);
  EXPECT_EQ(summary.at("newton_iterations_total").get<long>(), 10);
}

}  // namespace
}  // namespace ipsph
