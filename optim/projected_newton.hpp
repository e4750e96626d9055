#pragma once
// Projected Newton with a feasibility-filtered backtracking line search (docs/design.md §2):
//   1. H = the problem's PSD Hessian, g = grad E;  2. solve H p = -g;
//   3. alpha = min(1, fraction * largest feasible step); halve alpha until E(x + alpha p) < E(x);
//   4. stop when |p|_inf < step_tolerance, the model decrease -g.p/2 is at most
//      decrement_tolerance (when set) and the problem accepts the stop; an iteration cap that
//      is reported, never silent.
// Invariants (tested): E decreases at every accepted iteration; no iterate is infeasible.

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "optim/linear_solver.hpp"
#include "optim/problem.hpp"
#include "optim/row_activation.hpp"

namespace ipsph {

/// What one iteration did, for diagnostics (NewtonSettings::on_iteration).
struct NewtonIteration {
  int iteration = 0;              // 1-based
  double energy_before = 0, energy_after = 0;
  double step_norm = 0;           // |p|_inf
  double feasible_alpha = 0;      // fraction * largest feasible step (may exceed 1)
  double alpha = 0;               // accepted step length (0: no decrease found)
  int backtracks = 0;
  bool curvature_jump = false;    // the line search jumped to the probed parabola's minimizer
  bool reversal_step = false;     // ... started at the secant step of a reversal (reversal_step)
  bool extrapolation_step = false;  // ... started beyond it, at the secant step of a repeat
  bool small = false;             // |p|_inf < step_tolerance, the decrement within its own
  bool stop_accepted = false;     // ... and the problem accepted the stop
};

struct NewtonSettings {
  double step_tolerance = 1e-6;   // on |p|_inf, in the units of x
  /// The stop also needs the model's decrease -g.p / 2 at or below this (0: not tested).
  double decrement_tolerance = 0;
  int max_iterations = 100;
  double feasible_fraction = 0.9;  // of the largest feasible step
  int max_backtracks = 60;
  bool record_energies = false;
  /// Before the first trial of a line search, measure E's curvature C along p with one probe
  /// at t = curvature_probe * alpha (Problem::value_near) and start from the minimizer of that
  /// parabola, t* = -g.p / C, when t* < curvature_jump_below * alpha. The PSD model can miss
  /// most of E's curvature along p (docs/solver.md, "The curvature along Newton's direction"):
  /// halving then needs 5-7 evaluations per iteration and stops at a power of two below t*.
  /// Off here: the IP solver turns it on per step where the pressure curvature is large
  /// (solvers.ip.curvature_step = "auto", docs/solver.md), as it can slow a step whose
  /// model adds curvature elsewhere.
  bool curvature_step = false;
  double curvature_probe = 1.0 / 128;
  /// Jump only to t* below this fraction of the first trial. Just under 1: a t* within a
  /// millionth of the trial is the trial itself up to the probe's round-off (an exact model's
  /// parabola puts t* at 1 - 1e-15 or 1 + 1e-15 by the rounding of its solve).
  double curvature_jump_below = 1.0 - 1e-6;
  /// When p points back along the last accepted direction p0 (cos(p, p0) < -reversal_cosine),
  /// the last step alpha0 p0 overshot: in one dimension, a model of curvature k against E's K
  /// turns p0 into p = (1 - alpha0 K / k) p0, so with q = p.p0 / |p0|^2 < 0 E's minimizer
  /// along p is at t = alpha0 / (1 - q). The line search starts there when it is shorter than
  /// its first trial (no evaluation spent), except on the direction whose stop is accepted
  /// (taken as the stop test judged it) and where the curvature step already jumped (its probe
  /// measured E along p itself). It ends the two-cycles of single particles at the kink of the
  /// compression-only energy (docs/solver.md, "The reversal step").
  bool reversal_step = false;
  double reversal_cosine = 0.7;
  /// The same secant step where p repeats the last accepted direction, shorter by a steady
  /// ratio: cos(p, p0) > extrapolation_cosine and 0 < q < 1. Then the model has 1 / (1 - q)
  /// times E's curvature along p and Newton converges linearly with ratio q at full steps; the
  /// line search starts at alpha0 / (1 - q) (beyond 1), at most max_extrapolation (a bound on
  /// alpha itself, so that extrapolations do not compound) and within the feasible-step bound;
  /// it halves from there if E does not fall (falling back to the Newton step instead took
  /// the sloshing tank from 4.14 to 4.54 iterations per step). Same exceptions
  /// as the reversal step. It ends the linear convergence of 3D columns at real stiffness, where
  /// directions repeat with q = 0.73-0.75 (docs/solver.md, "The extrapolation step").
  bool extrapolation_step = false;
  double extrapolation_cosine = 0.8;
  double max_extrapolation = 8;
  /// After each Newton solve, switch on the bulk rows the step carries past their bound and
  /// solve the model again on the same factorization (optim/row_activation.hpp).
  bool predict_activations = false;
  ActivationSettings activation;
  /// Called after every iteration's line search (empty: not called).
  std::function<void(const NewtonIteration&)> on_iteration;
};

struct NewtonReport {
  int iterations = 0;              // Newton directions computed (one factorization each)
  int backtracks = 0;              // rejected trials in all line searches
  int curvature_jumps = 0;         // line searches that jumped to t* (curvature_step)
  int reversal_steps = 0;          // line searches started at a reversal's secant step
  int extrapolation_steps = 0;     // ... at a repeat's secant step, beyond the full step
  int line_search_failures = 0;    // line searches that found no decrease
  bool converged = false;
  bool hit_cap = false;
  double final_step_norm = 0;      // |p|_inf of the last direction
  double final_energy = 0;
  std::vector<double> energies;    // E at the start and after each accepted iteration
  Eigen::VectorXd multipliers;     // of the last linear solve (rows of R), if the method has them
  // predict_activations: directions that switched rows on, the rows switched on over all of
  // them, and directions whose switched-on step was not taken (no descent direction of E, or
  // more than ActivationSettings::max_rows rows): the plain Newton step kept.
  int activated_directions = 0;
  long activated_rows = 0;
  int activation_fallbacks = 0;
  double hessian_s = 0, line_search_s = 0;
  LinearSolveTimings linear;
};

/// Newton's stop test at a point, evaluated without moving from it: one Newton direction p
/// (one Hessian, one linear solve). It is how a step solved by another minimizer is judged.
struct StopTest {
  double step_norm = 0;   // |p|_inf
  double decrement = 0;   // -g.p / 2, the model's decrease along p
  bool small = false;     // |p|_inf < step_tolerance, the decrement within its own
  bool accepted = false;  // ... and the problem accepted the stop
};

class ProjectedNewton {
 public:
  ProjectedNewton(const NewtonSettings& settings, std::unique_ptr<NewtonStepSolver> linear)
      : settings_(settings), linear_(std::move(linear)) {}

  NewtonSettings& settings() { return settings_; }
  const NewtonSettings& settings() const { return settings_; }
  const NewtonStepSolver& linear_solver() const { return *linear_; }
  NewtonStepSolver& linear_solver() { return *linear_; }

  /// Minimizes from a feasible x (E(x) finite); x is overwritten with the result.
  NewtonReport minimize(Problem& problem, Eigen::VectorXd& x);

  /// The test minimize() stops on, at x (finite E), with its work added to `report`.
  StopTest stop_test(Problem& problem, const Eigen::VectorXd& x, NewtonReport& report);

 private:
  /// The Newton direction at x: -H^-1 g, counted as one iteration of `report`.
  Eigen::VectorXd direction(Problem& problem, const Eigen::VectorXd& x, NewtonReport& report);
  /// Whether p is small enough to stop on at x (the problem's own condition included).
  StopTest judge(Problem& problem, const Eigen::VectorXd& x, const Eigen::VectorXd& p) const;

  /// Backtracks from min(1, feasible_alpha) until E decreases; on success moves x and returns
  /// the new E (it.alpha > 0), else leaves x and returns `energy` (it.alpha == 0). The
  /// gradient_ member must be E's gradient at x.
  double line_search(Problem& problem, const Eigen::VectorXd& p, double energy, Eigen::VectorXd& x,
                     NewtonIteration& it, NewtonReport& report);

  /// t* from one probe of E along p at t = tau (curvature_step); 0 where no positive curvature.
  double parabola_minimizer(Problem& problem, const Eigen::VectorXd& x, const Eigen::VectorXd& p,
                            double energy, double tau) const;

  /// E's minimizer along p in the one-dimensional model of the last accepted step alpha0 p0,
  /// alpha0 / (1 - q), where p reverses p0 (reversal_step) or repeats it shorter
  /// (extrapolation_step, capped at max_extrapolation); length 0 where neither applies.
  struct Secant {
    double length = 0;
    bool reversal = false;
  };
  Secant secant_step(const Eigen::VectorXd& p) const;

  NewtonSettings settings_;
  std::unique_ptr<NewtonStepSolver> linear_;
  Eigen::VectorXd gradient_;
  // The last accepted iteration of this minimize(): its direction (empty: none) and step length.
  Eigen::VectorXd last_direction_;
  double last_alpha_ = 0;
  StructuredHessian hessian_;
};

}  // namespace ipsph
