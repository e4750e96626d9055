#pragma once
// The progress of an `ipsph compare` sweep on stderr: which run of how many is going, how far
// it is, and the ETA of the whole sweep. On a terminal one line redrawn in place; otherwise a
// plain line every few seconds (a log stays readable); always one line per finished run.

#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "app/compare_plan.hpp"

namespace ipsph {

/// The time a sweep has left: each run's expected work (PlannedRun::work) times the seconds
/// per unit of work measured on the finished runs of the same registry solver (else the
/// running run's own rate so far, if of that solver, else the finished runs' of any solver),
/// each run capped by the budget.
class SweepEta {
 public:
  SweepEta(const std::vector<PlannedRun>& plan, double budget);
  /// Run `run` took `seconds`.
  void finished(int run, double seconds);
  /// Seconds left for the runs from `run` on, `fraction` of it done in `seconds`; NaN while
  /// nothing has been measured yet.
  double remaining(int run, double fraction, double seconds) const;

 private:
  /// Seconds per unit of work of `solver`'s runs: measured on its finished runs, else the
  /// running run's rate if it is of that solver, else the finished runs' of any solver, else
  /// the running run's; NaN if unknown.
  double rate(const std::string& solver, double running_rate,
              const std::string& running_solver) const;
  std::vector<double> work_;
  std::vector<std::string> solver_;
  std::vector<double> seconds_;  // < 0: not finished
  double budget_;
};

/// "42 s", "3 min 05 s", "1 h 02 min"; "?" for NaN.
std::string duration_for_people(double seconds);

class SweepProgress {
 public:
  using Clock = std::chrono::steady_clock;
  /// enabled = false prints nothing; terminal chooses the redrawn line over plain lines.
  SweepProgress(const std::vector<PlannedRun>& plan, double budget, bool enabled, bool terminal,
                std::FILE* out = stderr);
  void start_run(int index);
  void step(double t, double end_time);
  /// A line for the run that just ended (its status, wall time, steps).
  void finish_run(const std::string& text);
  void done();
  /// "run 3 of 26: n20_ip_h0.002_tol0.001 (45%), elapsed 12 s, ETA 3 min 05 s".
  std::string line() const;

 private:
  double since(Clock::time_point t) const;
  void show(bool force);
  std::vector<std::string> names_;
  SweepEta eta_;
  bool enabled_, terminal_;
  std::FILE* out_;
  int index_ = 0;
  double fraction_ = 0;
  Clock::time_point start_, run_start_;
  double last_shown_ = -1e9;
};

}  // namespace ipsph
