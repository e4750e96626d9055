#pragma once
// The files of `ipsph stress`: stability.csv (one row per case), stability.md (per solver:
// the kappa x h grid, the extreme scenes, pass counts) and stability.png (app/plot_stress.py),
// plus the reader of steps.csv the suite measures runs with.

#include <filesystem>
#include <string>
#include <vector>

#include "app/stress.hpp"

namespace ipsph {

/// The columns of a steps.csv by name (nan, inf, -inf read as such).
struct SteppedColumns {
  std::vector<std::string> names;
  std::vector<std::vector<double>> values;  // values[column][row]
  /// The column called `name`, or nullptr.
  const std::vector<double>* column(const std::string& name) const;
};

/// Reads a steps.csv; an absent file gives no columns. Throws std::runtime_error naming the
/// file and line on a row with the wrong number of values or a malformed number.
SteppedColumns read_steps_csv(const std::filesystem::path& path);

/// How a child process ended.
struct ChildEnd {
  int exit_code = -1;  // when it exited
  int signal = 0;      // when a signal ended it
  bool timed_out = false;
};

/// Runs `argv` (argv[0] a path) with stdout and stderr into `log`; kills it (SIGKILL) after
/// `timeout` seconds. Throws std::runtime_error if it cannot start.
ChildEnd run_child(const std::vector<std::string>& argv, const std::filesystem::path& log,
                   double timeout);

/// The outcome word of a result in tables and the plot: the status, or "VIOLATION" when the
/// contract is broken.
std::string stress_outcome(const StressResult& r);

/// Writes DIR/stability.csv, DIR/stability.md and (when `plot`) DIR/stability.png; a failed
/// plot is a warning on stderr.
void write_stress_report(const std::filesystem::path& out, const std::vector<StressResult>& results,
                         bool quick, double wall_time, bool plot);

}  // namespace ipsph
