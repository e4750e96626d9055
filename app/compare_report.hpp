#pragma once
// What a person reads first of an `ipsph compare` sweep: the headline (at the error the scene
// or the user accepts, which solver is fastest and by how much), each solver's Pareto front of
// wall time against error, the short table, and compare.md around them (docs/results.md, "How
// the comparison is made").

#include <string>
#include <vector>

#include "app/compare_plan.hpp"
#include "app/compare_table.hpp"
#include "scenes/scene.hpp"

namespace ipsph {

/// The error a user accepts: a metric column and the largest value of it that counts.
struct ErrorTarget {
  std::string metric;  // a column of the compare table
  double value = 0;    // 0: no target
  std::string source;  // where the value comes from, for the headline
};

/// The metric a validation type is judged by: front_rms_error (martin_moyce, in column widths
/// a), semi_axis_error (elliptical_drop, relative), pressure_rms_error (hydrostatic, relative
/// to rho0 g H); any other scene: reference_position_rms_frames_per_spacing.
std::string headline_metric(const std::string& validation_type);

/// The target of a sweep: --error-target if given, else the scene's validation.error_target
/// (value 0 when neither is set), on the headline metric of the scene's validation type.
ErrorTarget error_target(const Scene& scene, const CompareOptions& options);

/// For each row, whether it is on its solver's Pareto front of (wall_time_s, error_column):
/// finished (is_finished), both values finite, and no other finished row of the same solver
/// at most as slow and at most as wrong, better in one of the two. The front of a solver spans
/// all its runs, at every resolution. On a reference_* column the reference rows are left out.
std::vector<bool> pareto_front(const CompareTable& table, const std::string& error_column);

/// The headline sentence: among the finished runs with error_column <= target, the fastest of
/// each solver, the fastest solver named with its run and how many times faster it is than
/// each other solver that reaches the target; which solvers do not reach it; or, when no run
/// does, the lowest error reached; or, without a target, that none is set.
std::string headline(const CompareTable& table, const ErrorTarget& target);

/// The short table of compare.md: per solver (grouped) and setting, the resolution, status,
/// wall time, steps, the scene's error metrics, mean and max compression, penetrations, and
/// whether the run is on its solver's Pareto front of `front_metric`.
std::string short_table(const CompareTable& table, const std::string& front_metric);

/// compare.md: the headline, a header describing the scene and the sweep at each resolution,
/// the short table, the full table with its legend, the figure, and the messages of the runs
/// that did not finish cleanly.
std::string compare_markdown(const CompareTable& table, const std::vector<ResolutionLevel>& levels,
                             const CompareOptions& options, const Scene& scene,
                             const std::vector<CompareResult>& results);

}  // namespace ipsph
