#pragma once
// L-BFGS through NLopt (Liu & Nocedal 1989; NLopt's NLOPT_LD_LBFGS, Luksan's implementation)
// on the same E and grad E as projected Newton: the comparison minimizer of docs/design.md §2.
// It has no feasible-step filter: an infeasible trial point returns E = +inf (HUGE_VAL) and
// NLopt must backtrack from it, which is why projected Newton is the production minimizer.
// An exception thrown by the problem inside NLopt's C callback never unwinds through C: it is
// caught there, NLopt is stopped (nlopt_force_stop) and the report carries the message.

#include <string>

#include "optim/problem.hpp"

namespace ipsph {

struct LbfgsSettings {
  double step_tolerance = 1e-6;  // absolute tolerance on every coordinate of x (xtol_abs)
  int max_evaluations = 10000;
  int memory = 10;               // stored correction pairs
};

struct LbfgsReport {
  int evaluations = 0;
  double final_energy = 0;
  bool converged = false;
  std::string result;           // NLopt's result code as text
  std::string error;            // what the problem threw inside a callback ("" if nothing)
};

/// Minimizes E from a feasible x (overwritten with the best point NLopt returned). Never
/// throws for a failure inside the objective: see LbfgsReport::error.
LbfgsReport minimize_lbfgs(Problem& problem, Eigen::VectorXd& x, const LbfgsSettings& settings);

}  // namespace ipsph
