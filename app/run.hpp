#pragma once
// `ipsph run`: one scene, one solver, results in an output folder.

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace ipsph {

struct RunOptions {
  std::string scene_path;
  std::string solver = "ip";
  std::string out_dir = "out";
  double end_time = 0;                 // > 0 overrides the scene
  double dt = 0;                       // > 0 fixes the step
  std::vector<std::string> overrides;  // --set a.b=value
  int threads = 0;                     // 0: OpenMP default
  bool quiet = false;
  bool write_frames = true;
  double wall_time_budget = 0;         // s; > 0 stops the run as "over budget"
  /// Called after every step with the simulated time and the end time (the progress bar of
  /// `ipsph compare`); may be empty.
  std::function<void(double t, double end_time)> on_step;
};

/// Exit status of a run (docs/design.md §5).
enum ExitStatus { exit_ok = 0, exit_bad_input = 2, exit_failed = 3 };

struct RunOutcome {
  int exit_code = exit_ok;
  nlohmann::json summary;
};

/// Runs the scene; writes summary.json, steps.csv and frames into options.out_dir. Bad input
/// throws SceneError / std::invalid_argument before anything runs; a failing simulation still
/// writes its summary and returns exit_failed.
RunOutcome run_scene(const RunOptions& options);

/// Name of the BLAS library this process loaded (read from /proc/self/maps).
std::string loaded_blas();

}  // namespace ipsph
