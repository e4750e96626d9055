#pragma once
// Rows switched on along a Newton step. A Newton step on the incremental potential can carry
// a particle that is free at the linearization point (J >= 1: no bulk energy, only a model row
// of small weight or the pattern's row of weight 0) into compression; the next iteration then has to come back, and the
// density stop (no density change above eps_rho) holds the step open for it. Here the model
// is made one-sided instead: each such row enters with the term its energy would have,
// ½ w (offset + R_k p)², and the rows are found as a primal-dual active-set method finds them
// (switch on the rows the step carries past their bound, switch off those it leaves on the
// free side, until the set repeats). Each round is solved on the factorization already made,
// by the Woodbury identity: one back-solve per row named (NewtonStepSolver::resolve), no new
// factorization (docs/solver.md, "Rows switched on along the step"). A method without a
// factorization (the pcg path) solves each round's model afresh instead
// (NewtonStepSolver::solve_switched: one more CG solve per round). Only rows the Hessian has
// can be switched on: for the bulk energy, those within the active margin, the row pattern's
// margin, or held by the monotone active set.

#include <Eigen/Core>
#include <vector>

#include "common/structured_hessian.hpp"
#include "optim/linear_solver.hpp"
#include "optim/problem.hpp"

namespace ipsph {

struct ActivationSettings {
  int max_rounds = 3;  // active-set rounds per Newton direction
  int max_rows = 64;   // more rows than this: the plain step (the back-solves would cost more)
};

struct ActivationOutcome {
  int rows = 0;           // rows switched on in the step returned (0: the plain step)
  int rounds = 0;         // active-set rounds solved
  bool fallback = false;  // rows were named but the plain step was kept (no descent, too many)
};

/// Replaces p, the solution of H p = -gradient that `linear` has just computed for `h`, by
/// the step of the model with the rows problem.activations names switched on. Keeps p where
/// the problem names none, where the linear solve can solve neither way, or where the
/// switched-on step is no descent direction (g.p >= 0). With `multipliers` (one per row of R),
/// writes the switched-on model's lambda = W R p (weight (offset + R_k p) on the rows on).
ActivationOutcome switch_rows_on(Problem& problem, const Eigen::VectorXd& x, const StructuredHessian& h,
                                 const Eigen::VectorXd& gradient, NewtonStepSolver& linear,
                                 const ActivationSettings& settings, Eigen::VectorXd& p,
                                 Eigen::VectorXd* multipliers, LinearSolveTimings& timings);

/// The step of h's model with `rows` switched on, from the plain step (H^-1 of the right side)
/// and Z = H^-1 U, U the rows as columns: (H + U D U^T)^-1 (rhs - U c) by the Woodbury identity,
/// D = diag(weight_k - w_k) (each weight_k above the row's w_k), c_k = weight_k offset_k.
Eigen::VectorXd switched_on_step(const StructuredHessian& h, const Eigen::VectorXd& plain,
                                 const std::vector<RowActivation>& rows, const Eigen::MatrixXd& Z);

}  // namespace ipsph
