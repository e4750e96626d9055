#pragma once
// What the IP solver accumulates over a run from its Newton reports, and writes to
// summary.json.

#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>

#include "optim/projected_newton.hpp"

namespace ipsph {

struct IpStats {
  long steps = 0;
  long iterations_total = 0;
  int iterations_max = 0;
  long backtracks = 0;
  int line_search_failures = 0;
  int cap_hits = 0;
  int analyses = 0;
  long viscosity_iterations = 0;
  double viscosity_s = 0;
  double hessian_s = 0, line_search_s = 0, factorization_s = 0, solve_s = 0, analysis_s = 0;
  double min_boundary_distance = std::numeric_limits<double>::infinity();

  /// Adds one step's minimizer report.
  void add(const NewtonReport& report) {
    ++steps;
    iterations_total += report.iterations;
    iterations_max = std::max(iterations_max, report.iterations);
    backtracks += report.backtracks;
    line_search_failures += report.line_search_failures;
    if (report.hit_cap) ++cap_hits;
    hessian_s += report.hessian_s;
    line_search_s += report.line_search_s;
    factorization_s += report.linear.factorization_s;
    solve_s += report.linear.solve_s;
    analyses += report.linear.analyses;
    analysis_s += report.linear.analysis_s;
  }

  /// The run-level figures, as summary.json has them.
  void write(nlohmann::json& summary) const {
    summary["newton_iterations_total"] = iterations_total;
    summary["newton_iterations_max"] = iterations_max;
    summary["newton_iterations_mean"] = steps ? static_cast<double>(iterations_total) / steps : 0.0;
    summary["line_search_backtracks"] = backtracks;
    summary["line_search_failures"] = line_search_failures;
    summary["iteration_cap_hits"] = cap_hits;
    summary["min_boundary_distance"] =
        std::isfinite(min_boundary_distance) ? nlohmann::json(min_boundary_distance) : nlohmann::json(nullptr);
    summary["symbolic_analyses"] = analyses;
  }
};

}  // namespace ipsph
