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
  // A third solve discarded at the cap and taken again as halves of 0.25 ms; three steps asked.
  NewtonReport c = a;
  c.iterations = 11;
  stats.discard(c, 0.00025);
  stats.steps = 3;
  stats.iterations_max = 11;
  return stats;
}

TEST(IpStats, ACheckpointRestoresEveryCounter) {
  const IpStats before = busy_stats();
  IpStats after;
  after.from_json(before.to_json());
  EXPECT_EQ(after.to_json(), before.to_json());
  EXPECT_EQ(after.reversal_steps, 9);
  EXPECT_EQ(after.extrapolation_steps, 15);
  EXPECT_EQ(after.curvature_jumps, 9);
  EXPECT_EQ(after.backtracks, 15);
  EXPECT_EQ(after.steps, 3);
  EXPECT_EQ(after.solves, 2);
  EXPECT_EQ(after.discarded_solves, 1);
  EXPECT_EQ(after.discarded_iterations, 11);
  EXPECT_EQ(after.shortest_half, 0.00025);
  EXPECT_EQ(after.cap_hits, 1);  // the discarded solve's cap is not counted
}

TEST(IpStats, TheSummaryCountsHalvesApartFromSteps) {
  nlohmann::json summary;
  busy_stats().write(summary);
  const nlohmann::json& h = summary.at("halved_steps");
  EXPECT_EQ(h.at("discarded_solves"), 1);
  EXPECT_EQ(h.at("discarded_iterations"), 11);
  EXPECT_EQ(h.at("accepted_solves"), 2);
  EXPECT_EQ(h.at("capped_solves"), 1);
  EXPECT_DOUBLE_EQ(h.at("shortest_dt").get<double>(), 0.00025);
  // Per step asked for: 21 iterations over 3 steps, the discarded solve's included.
  EXPECT_DOUBLE_EQ(summary.at("newton_iterations_mean").get<double>(), 7.0);
  EXPECT_EQ(summary.at("newton_iterations_max"), 11);
}

TEST(IpStats, TheSummaryCountsTheLineSearchsStarts) {
  nlohmann::json summary;
  busy_stats().write(summary);
  EXPECT_EQ(summary.at("line_search_reversal_steps").get<long>(), 9);
  EXPECT_EQ(summary.at("line_search_extrapolation_steps").get<long>(), 15);
  EXPECT_EQ(summary.at("line_search_curvature_jumps").get<long>(), 9);
  EXPECT_EQ(summary.at("line_search_backtracks").get<long>(), 15);
  EXPECT_EQ(summary.at("newton_iterations_total").get<long>(), 21);
}

}  // namespace
}  // namespace ipsph
