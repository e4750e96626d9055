#pragma once
// What the run loop needs around the steps: the progress line, the Ctrl-C / SIGTERM guard,
// and the clearing of an output folder an earlier run wrote into.

#include <csignal>
#include <filesystem>
#include <string>
#include <vector>

namespace ipsph {

/// The progress line on stderr: on a terminal a line rewritten at most 5 times a second
/// (t, steps, the last step's Newton iterations when the solver has them, wall time, ETA);
/// otherwise (a log file, a pipe) a plain line every `plain_interval` seconds.
class Progress {
 public:
  explicit Progress(bool enabled, double plain_interval = 5.0);
  /// newton_iterations < 0: the solver has no such column.
  void update(double t, double end, long steps, double wall, double newton_iterations);
  /// Ends the terminal line.
  void done();

 private:
  bool enabled_, terminal_;
  double interval_;
  double last_ = -1e300;
  bool written_ = false;
};

/// While alive, SIGINT and SIGTERM set a flag instead of ending the process; the step loop
/// polls it between steps, finishes what it writes and ends the run as "interrupted". A
/// second signal while the flag is set ends the process at once (the default action): the
/// atomic files stay complete. The previous handlers are restored on destruction.
class InterruptGuard {
 public:
  InterruptGuard();
  ~InterruptGuard();
  InterruptGuard(const InterruptGuard&) = delete;
  InterruptGuard& operator=(const InterruptGuard&) = delete;

  /// The signal received (SIGINT, SIGTERM), or 0.
  static int signal_received();
  /// Forgets a received signal (a new run starts clean).
  static void reset();

 private:
  struct sigaction old_int_, old_term_;
};

/// The files a run writes into its folder: summary.json, steps.csv, particles.pvd,
/// checkpoint.cbor and frames/frame_*.vtu (plus leftover temp files of them). Removes those
/// that exist and are regular files (nothing else in the folder is touched; frames/ is
/// removed if it is left empty) and returns the names removed, relative to the folder.
std::vector<std::string> clear_run_outputs(const std::filesystem::path& folder);

/// The process's peak resident memory so far in MiB (getrusage: the largest resident set since
/// it started, whatever ran before the run in the same process included).
double peak_memory_mib();

}  // namespace ipsph
