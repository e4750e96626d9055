#pragma once
// Projected Newton with a feasibility-filtered backtracking line search (docs/design.md §2):
//   1. H = the problem's PSD Hessian, g = grad E;  2. solve H p = -g;
//   3. alpha = min(1, fraction * largest feasible step); halve alpha until E(x + alpha p) < E(x);
//   4. stop when |p|_inf < step_tolerance and the problem accepts the stop; an iteration cap
//      that is reported, never silent.
// Invariants (tested): E decreases at every accepted iteration; no iterate is infeasible.

#include <memory>
#include <string>
#include <vector>

#include "optim/linear_solver.hpp"
#include "optim/problem.hpp"

namespace ipsph {

struct NewtonSettings {
  double step_tolerance = 1e-6;   // on |p|_inf, in the units of x
  int max_iterations = 100;
  double feasible_fraction = 0.9;  // of the largest feasible step
  int max_backtracks = 60;
  bool record_energies = false;
};

struct NewtonReport {
  int iterations = 0;              // Newton directions computed (one factorization each)
  int backtracks = 0;              // halvings in all line searches
  int line_search_failures = 0;    // line searches that found no decrease
  bool converged = false;
  bool hit_cap = false;
  double final_step_norm = 0;      // |p|_inf of the last direction
  double final_energy = 0;
  std::vector<double> energies;    // E at the start and after each accepted iteration
  Eigen::VectorXd multipliers;     // of the last linear solve (rows of R), if the method has them
  double hessian_s = 0, line_search_s = 0;
  LinearSolveTimings linear;
};

class ProjectedNewton {
 public:
  ProjectedNewton(const NewtonSettings& settings, std::unique_ptr<NewtonStepSolver> linear)
      : settings_(settings), linear_(std::move(linear)) {}

  NewtonSettings& settings() { return settings_; }
  const NewtonStepSolver& linear_solver() const { return *linear_; }

  /// Minimizes from a feasible x (E(x) finite); x is overwritten with the result.
  NewtonReport minimize(Problem& problem, Eigen::VectorXd& x);

 private:
  NewtonSettings settings_;
  std::unique_ptr<NewtonStepSolver> linear_;
};

}  // namespace ipsph
