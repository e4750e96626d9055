#pragma once
// L-BFGS through NLopt (Liu & Nocedal 1989; NLopt's NLOPT_LD_LBFGS, Luksan's implementation)
// on the same E and grad E as projected Newton: the comparison minimizer of docs/design.md §2.
// It has no feasible-step filter: an infeasible trial point returns E = +inf (HUGE_VAL) and
// NLopt must backtrack from it, which is why projected Newton is the production minimizer.
// An exception thrown by the problem inside NLopt's C callback never unwinds through C: it is
// caught there, NLopt is stopped (nlopt_force_stop) and the report carries the message.
//
// NLopt's own stops (|dx| < xtol_abs, and Luksan's fixed max|g| <= 1e-8) know nothing of the
// problem's scale: at water stiffness they fire at the start point (docs/solver.md, "The L-BFGS
// comparison minimizer"). So NLopt runs in rounds on a scaled problem, and the caller's stop test
// (`accept`, the one projected Newton stops on) decides between rounds whether the minimum is
// reached.

#include <functional>
#include <string>

#include "optim/problem.hpp"

namespace ipsph {

struct LbfgsSettings {
  double step_tolerance = 1e-6;  // xtol_abs of NLopt, in the units of x (see `accept`)
  int max_evaluations = 10000;   // over all rounds
  int memory = 10;               // stored correction pairs
  /// Variables scaled by the square root of the Hessian's diagonal at each round's start
  /// (Jacobi). Off by default: on the real-water dam break it took 3 times the evaluations
  /// per step for a worse result (docs/solver.md, "The L-BFGS comparison minimizer"): the stiffness
  /// is that of the compressive modes, which a diagonal does not separate from the soft ones.
  bool precondition = false;
  /// Evaluations of one NLopt round (with `accept` only). A round restarts L-BFGS without its
  /// memory; 100, 200 and 400 were measured (docs/solver.md, "The L-BFGS comparison minimizer").
  int round_evaluations = 400;
  /// The caller's stop test at an iterate (empty: NLopt's own stop is final, one round). With
  /// it, NLopt's xtol is a fraction of step_tolerance and a step converges only if it holds.
  /// What it throws propagates to the caller.
  std::function<bool(const Eigen::VectorXd& x)> accept;
};

struct LbfgsReport {
  int evaluations = 0;
  int rounds = 0;
  double final_energy = 0;
  double start_gradient = 0, final_gradient = 0;  // max |grad E| at the start and the result
  bool converged = false;
  std::string result;           // NLopt's result code (of the last round) as text
  std::string error;            // what the problem threw inside a callback ("" if nothing)
};

/// Minimizes E from a feasible x, overwritten with the lowest feasible point NLopt evaluated
/// (never an infeasible one). A failure of the problem after the start's E (in NLopt's
/// callback or between rounds) is not thrown but reported: LbfgsReport::error. It throws for
/// an infeasible start and passes on what `accept` throws.
LbfgsReport minimize_lbfgs(Problem& problem, Eigen::VectorXd& x, const LbfgsSettings& settings);

}  // namespace ipsph
