#pragma once
// `ipsph run`: one scene, one solver, results in an output folder.

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "scenes/scene.hpp"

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
  /// Simulated seconds between restart files (OUT/checkpoint.cbor); 0: none.
  double checkpoint_every = 0;
  /// Continue the run of out_dir from its checkpoint (the scene, solver and options are the
  /// checkpoint's; only quiet, threads and on_step are taken from here).
  bool resume = false;
  /// Adds the columns kinetic_energy and total_energy (kinetic + gravity + the bulk energy
  /// V0 kappa/2 min(J - 1, 0)^2 of every particle) to steps.csv (for `ipsph stress`).
  bool track_energy = false;
  /// Called after every step with the simulated time and the end time (the progress bar of
  /// `ipsph compare`); may be empty.
  std::function<void(double t, double end_time)> on_step;
};

/// Exit status of a run (docs/design.md §5).
enum ExitStatus {
  exit_ok = 0,
  exit_bad_input = 2,
  exit_failed = 3,
  exit_interrupted = 128  // plus the signal: 130 for SIGINT, 143 for SIGTERM
};

struct RunOutcome {
  int exit_code = exit_ok;
  nlohmann::json summary;
};

/// Runs the scene; writes summary.json, steps.csv and frames into options.out_dir, after
/// removing what an earlier run wrote there (clear_run_outputs; not when resuming). Bad input
/// throws SceneError / std::invalid_argument before anything runs or is removed. Once the
/// run has started it always writes its summary: a failing simulation or a failed write
/// returns exit_failed, SIGINT / SIGTERM return exit_interrupted + the signal with status
/// "interrupted".
RunOutcome run_scene(const RunOptions& options);

/// A run ready to start: its options (a resumed run's from its checkpoint, read once), scene
/// and saved state (empty unless resuming). run_scene(o) is run_prepared(prepare_run(o)); the
/// split lets a caller look at the scene first (main chooses the thread count from its size).
struct PreparedRun {
  RunOptions options;
  Scene scene;
  nlohmann::json state;
};
PreparedRun prepare_run(const RunOptions& options);
RunOutcome run_prepared(const PreparedRun& run);

/// The BLAS library whose dgemm_ this process calls (the file that defines it first in the
/// global scope; else the first BLAS file mapped, from /proc/self/maps).
std::string loaded_blas();

}  // namespace ipsph
