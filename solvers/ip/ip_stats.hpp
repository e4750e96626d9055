#pragma once
// What the IP solver accumulates over a run from its Newton reports, and writes to
// summary.json.

#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <vector>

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

  /// Every counter, for a checkpoint (from_json restores them exactly).
  nlohmann::json to_json() const {
    return {
        {"steps", steps},
        {"iterations_total", iterations_total},
        {"iterations_max", iterations_max},
        {"backtracks", backtracks},
        {"line_search_failures", line_search_failures},
        {"cap_hits", cap_hits},
        {"analyses", analyses},
        {"viscosity_iterations", viscosity_iterations},
        {"seconds", {viscosity_s, hessian_s, line_search_s, factorization_s, solve_s, analysis_s}},
        {"min_boundary_distance", std::isfinite(min_boundary_distance)
                                      ? nlohmann::json(min_boundary_distance)
                                      : nlohmann::json(nullptr)}};
  }
  void from_json(const nlohmann::json& j) {
    steps = j.at("steps");
    iterations_total = j.at("iterations_total");
    iterations_max = j.at("iterations_max");
    backtracks = j.at("backtracks");
    line_search_failures = j.at("line_search_failures");
    cap_hits = j.at("cap_hits");
    analyses = j.at("analyses");
    viscosity_iterations = j.at("viscosity_iterations");
    const std::vector<double> s = j.at("seconds");
    viscosity_s = s.at(0), hessian_s = s.at(1), line_search_s = s.at(2);
    factorization_s = s.at(3), solve_s = s.at(4), analysis_s = s.at(5);
    const nlohmann::json& d = j.at("min_boundary_distance");
    min_boundary_distance = d.is_null() ? std::numeric_limits<double>::infinity() : d.get<double>();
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
