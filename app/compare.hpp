#pragma once
// `ipsph compare`: a work-precision sweep. Each solver (or variant, app/compare_solvers.hpp) is
// run over its own accuracy knob on one scene, at one or more resolutions — the IP solver over
// the time step h and the Newton density tolerance ε_ρ, WCSPH over its CFL factor at two
// stiffnesses — and every run's error is set against its wall time (docs/results.md,
// docs/design.md §6). The definitions of the sweep, the columns, the reference error and the
// headline are in docs/results.md ("How the comparison is made"). This header is the command:
// running the sweep and measuring each run against its resolution's reference run.

#include <filesystem>
#include <string>
#include <vector>

#include "app/compare_plan.hpp"
#include "app/compare_report.hpp"
#include "app/compare_solvers.hpp"
#include "app/compare_table.hpp"
#include "app/vtu.hpp"

namespace ipsph {

/// sqrt(mean_i |x_i - y_i|^2) over the particles of a, each matched by id with the particle
/// of b. Throws std::invalid_argument if the two frames do not hold the same ids.
double position_rms(const ParticleFrame& a, const ParticleFrame& b);

/// Position RMS against the reference: `end` compares the frames at end_time (NaN unless both
/// series reach it); `frames` is sqrt(mean over the frames k with t_k > 0 present in both
/// series of rms_k^2), frames matched by time within time_tolerance.
ReferenceError reference_error(const std::vector<ParticleFrame>& run,
                               const std::vector<ParticleFrame>& reference, double end_time,
                               double time_tolerance);

/// Runs /usr/bin/python3 app/plot_compare.py CSV PNG (the script found through
/// IPSPH_SOURCE_DIR); returns an empty string on success, else what went wrong.
std::string plot_compare(const std::filesystem::path& csv, const std::filesystem::path& png);

/// The whole command: plans every resolution, checks every run's scene (a variant's setting the
/// scene format rejects is bad input), runs each run into DIR/runs/<name>/, measures the
/// reference errors per resolution, writes DIR/compare.csv, DIR/compare.md and
/// DIR/compare.png. Returns the exit
/// status: 0 when the sweep completed (runs that failed or went over budget are results, and
/// a failed plot is a warning), 2 on bad input (thrown as SceneError / invalid_argument
/// before any run). `results_out`, if given, receives the results.
int run_compare(const CompareOptions& options, std::vector<CompareResult>* results_out = nullptr);

}  // namespace ipsph
