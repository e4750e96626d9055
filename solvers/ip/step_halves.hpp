#pragma once
// The IP solver's steps.csv columns, and the row of a step taken again as two halves after its
// Newton solve ended at the iteration cap (solvers.ip.step_cuts, docs/solver.md "Steps taken
// again as halves").
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "solvers/solver.hpp"

namespace ipsph {

/// The IP solver's extra columns, in steps.csv order.
enum IpColumn : int {
  ip_newton_iterations,     // every Newton iteration the step cost, a discarded solve's included
  ip_final_step_velocity,   // |p|inf / h of the last direction (of the last half)
  ip_line_search_backtracks,
  ip_iteration_cap_hit,     // 1 when an accepted solve ended at the cap
  ip_cfl,                   // max |v| h / r_s over the halves
  ip_energy_margin,         // the worst of the halves' energy inequalities
  ip_total_energy_change,   // over the whole step
  ip_substeps,              // accepted Newton solves: 1, or 2 to 2^step_cuts where halved
  ip_column_count
};

inline std::vector<std::string> ip_column_names() {
  return {"newton_iterations", "final_step_velocity", "line_search_backtracks", "iteration_cap_hit", "cfl",
          "energy_margin", "total_energy_change", "substeps"};
}

namespace step_halves_detail {
/// The smaller of two figures where one may be NaN (a half whose check could not run).
inline double worst_of(double a, double b) {
  if (std::isnan(a)) return b;
  if (std::isnan(b)) return a;
  return std::min(a, b);
}

/// The larger of two figures, NaN (unknown) if either is: a half that raised knows none.
inline double larger_or_unknown(double a, double b) {
  return std::isnan(a) || std::isnan(b) ? std::numeric_limits<double>::quiet_NaN() : std::max(a, b);
}
}  // namespace step_halves_detail

/// Adds a discarded whole-step solve's work to the row of what replaced it.
inline StepResult with_discarded_work(StepResult r, double iterations, double backtracks) {
  if (r.extra.size() == ip_column_count) {
    r.extra[ip_newton_iterations] += iterations;
    r.extra[ip_line_search_backtracks] += backtracks;
  }
  return r;
}

/// One row for the two halves of a step: the work summed, the end state's figures from the
/// second half, and the worst of each check over both (a half that failed makes the step fail).
inline StepResult joined_halves(const StepResult& first, const StepResult& second) {
  using step_halves_detail::larger_or_unknown;
  using step_halves_detail::worst_of;
  StepResult r = second;
  r.finite = first.finite && second.finite;
  r.failed = first.failed || second.failed;
  r.cap_hit = first.cap_hit || second.cap_hit;
  if (r.message.empty()) r.message = first.message;
  r.max_density_error = larger_or_unknown(first.max_density_error, second.max_density_error);
  r.max_speed = larger_or_unknown(first.max_speed, second.max_speed);
  r.penetrations = std::max(first.penetrations, second.penetrations);
  if (first.extra.size() != ip_column_count || second.extra.size() != ip_column_count) return r;
  const std::vector<double>& a = first.extra;
  const std::vector<double>& b = second.extra;
  for (int k : {ip_newton_iterations, ip_line_search_backtracks, ip_total_energy_change, ip_substeps})
    r.extra[k] = a[k] + b[k];
  r.extra[ip_iteration_cap_hit] = larger_or_unknown(a[ip_iteration_cap_hit], b[ip_iteration_cap_hit]);
  r.extra[ip_cfl] = larger_or_unknown(a[ip_cfl], b[ip_cfl]);
  r.extra[ip_energy_margin] = worst_of(a[ip_energy_margin], b[ip_energy_margin]);
  return r;
}

}  // namespace ipsph
