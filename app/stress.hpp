#pragma once
// `ipsph stress`: the stability suite (docs/stability.md). Every registered solver runs
//  - a matrix: the dam break at bulk modulus kappa in {1e5, 1e7, 2.2e9, 1e12} Pa and step
//    h in {1e-4, 1e-3, 1e-2, 4e-2} s (the IP step; for the CFL-stepping solvers a cap,
//    solvers.wcsph.max_dt), the output interval raised to h where it is shorter;
//  - the extreme scenes of scenes/extreme/ with their own settings.
// Each case is a child process (`ipsph run`) under a wall-time budget and a kill timeout, so
// that a crash or a hang is a result, not the end of the suite. Per case: status, finite,
// penetrations, compression, the largest step-to-step total-energy increase, Newton
// iterations and cap hits, wall time; written to stability.csv, stability.md, stability.png.

#include <string>
#include <vector>

namespace ipsph {

struct StressOptions {
  std::string out_dir;
  bool quick = false;  // coarser scenes, shorter runs, smaller budgets: under 2 minutes
  int threads = 0;     // of each run (0: OpenMP default)
  bool quiet = false;
  bool plot = true;
  std::vector<std::string> solvers;  // empty: solver_names()
  /// The ipsph program each case runs (the test binary passes the real one).
  std::string executable = "/proc/self/exe";
  /// Only cases whose name contains this (empty: all); for tests.
  std::string only;
};

/// One case: a solver on a scene with extra arguments of `ipsph run`.
struct StressCase {
  std::string solver, name, group;    // group: "matrix" or "extreme"
  std::string scene;                  // path of the scene file
  double bulk_modulus = 0, step = 0;  // the matrix cell (0 for extreme scenes)
  bool moving_collider = false;       // the energy increase is then not measured
  std::vector<std::string> arguments;
  double budget = 0;  // wall seconds (--budget)
};

struct StressResult {
  StressCase c;
  std::string status;  // the run's, or "crashed" / "hung" / "no_summary"
  int exit_code = 0;
  std::string message;
  bool finite = false;
  long penetrations = 0;
  double max_compression = 0, mean_compression = 0;
  double energy_increase = 0;      // largest E_k - E_{k-1} over the rows of steps.csv, J
  double energy_increase_rel = 0;  // / max(largest kinetic energy, E range)
  double energy_margin = 0;        // the IP energy inequality's worst margin (NaN if absent)
  long energy_violations = -1;     // steps breaking it, as the solver counts them (-1: absent)
  double newton_mean = 0, newton_max = 0;
  long cap_hits = 0, steps = 0;
  double simulated_time = 0, end_time = 0, wall_time = 0;
  std::string violation;  // the contract this case breaks; empty if none
};

/// The cases of the suite, in run order.
std::vector<StressCase> plan_stress(const StressOptions& options);

/// What the contract of docs/stability.md says of a result ("" when it holds). Every solver:
/// no crash, no hang, a summary. The IP solver also: finite, no penetration, status ok,
/// degraded or over_budget, a cap hit never reported as "ok", and no step breaking the energy
/// inequality (summary energy_check.violations, when the solver reports it).
std::string contract_violation(const StressResult& result);

/// The whole command. Returns 0 when every case keeps the contract, 3 otherwise (the files
/// are written either way), 2 on bad input.
int run_stress(const StressOptions& options, std::vector<StressResult>* results_out = nullptr);

}  // namespace ipsph
