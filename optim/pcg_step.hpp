#pragma once
// The iterative Newton step for large systems (docs/performance.md, "Iterative path"): the reduced
// system of the Schur step (optim/schur_system.hpp), S lambda = R_a B^{-1} rhs, solved by CG
// preconditioned with BoomerAMG (optim/amg_pcg.hpp), then p = B^{-1} (rhs - R_a^T lambda).
//
// Inexact Newton: CG stops at |r|_2 <= row_tolerance sqrt(m), an RMS residual per active row.
// A row of R is dJ_i/dx, so the residual is an error in the predicted volume ratio of the
// step: the IP solver ties row_tolerance to the density tolerance (docs/scenes.md).
// Start: the point closest to the solution in S's norm in the span of -sigma (the row slopes of
// the Hessian: the part R^T sigma of the gradient that its rows carry, which the multipliers
// cancel) and the previous solve's multipliers on the rows active in both.
// The AMG hierarchy is kept from solve to solve, across Newton iterations and time steps, while
// S's rows are those it was set up for, named by their owners (optim/amg_pcg.hpp:
// AmgPcgSolver; `reuse_preconditioner`).

#include <string>
#include <vector>

#include "optim/amg_pcg.hpp"
#include "optim/linear_solver.hpp"
#include "optim/schur_system.hpp"

namespace ipsph {

class PcgStep : public NewtonStepSolver {
 public:
  /// row_tolerance > 0: RMS residual per active row of S lambda = R_a B^{-1} rhs.
  /// preconditioner_drop: AmgPcgSettings::preconditioner_drop.
  explicit PcgStep(double row_tolerance, int max_iterations = 500, bool reuse_preconditioner = true,
                   double preconditioner_drop = 0.01);
  std::string name() const override { return "pcg"; }
  Eigen::VectorXd solve(const StructuredHessian& hessian, const Eigen::VectorXd& rhs,
                        Eigen::VectorXd* multipliers, LinearSolveTimings& timings) override;
  double row_error() const override { return 10 * row_tolerance_; }
  /// The last solve's model with `rows` switched on: S changes on those rows' diagonals (1 / w_k
  /// becomes 1 / weight_k) and, for a row of weight 0 (decoupled in S until then), in its row and
  /// column; the right side by the rows' offsets. CG runs again on the same AMG hierarchy, from
  /// the last multipliers. False where CG misses its stop.
  bool solve_switched(const StructuredHessian& hessian, const Eigen::VectorXd& rhs,
                      const std::vector<RowActivation>& rows, Eigen::VectorXd& p,
                      LinearSolveTimings& timings) override;
  /// The rows' owners changed meaning (renumbered particles): the kept hierarchy goes.
  void forget_ordering() override { amg_.forget(); }

 private:
  /// -sigma on the active rows, sigma the row slopes of the Hessian (0 where it has none): the
  /// multipliers that cancel the pressure already in rhs = -g (docs/performance.md).
  Eigen::VectorXd slope_start(const StructuredHessian& h) const;
  /// The previous multipliers on the active rows (0 where none, or if the rows changed).
  Eigen::VectorXd warm_start(long rows) const;
  /// lambda of S lambda = R_a B^{-1} rhs for the formed system (at least one active row).
  Eigen::VectorXd reduced_solve(const StructuredHessian& h, const Eigen::VectorXd& rhs,
                                LinearSolveTimings& timings);
  struct Restore;  // entries of whole_ changed, put back (pcg_step.cpp)
  /// CG's settings, its stop at the row tolerance over `carried` rows (those with a weight).
  AmgPcgSettings cg_settings(long carried) const;
  /// whole_ and the right side `shifted` with `rows` switched on (solve_switched); `decoupled`:
  /// per row, switched on with weight 0 before. The changed entries go into `restore`.
  std::vector<Eigen::SparseVector<double>> switch_rows(const StructuredHessian& h,
                                                       const std::vector<RowActivation>& rows,
                                                       const std::vector<char>& decoupled,
                                                       Eigen::VectorXd& shifted, Restore& restore);

  double row_tolerance_;
  int max_iterations_;
  bool reuse_preconditioner_;
  double preconditioner_drop_;
  AmgPcgSolver amg_;
  std::vector<int> tags_;  // the owners of S's rows (empty: the Hessian names none)
  SchurSystem system_;
  Eigen::SparseMatrix<double> whole_;  // S of the last solve in full storage (hypre reads whole rows)
  Eigen::VectorXd previous_;  // multipliers of every row of the last solve (0: inactive)
};

}  // namespace ipsph
