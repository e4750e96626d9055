#pragma once
// The iterative Newton step for large systems (docs/performance.md, "Iterative path"): the reduced
// system of the Schur step (optim/schur_system.hpp), S lambda = R_a B^{-1} rhs, solved by CG
// preconditioned with BoomerAMG (optim/amg_pcg.hpp), then p = B^{-1} (rhs - R_a^T lambda).
//
// Inexact Newton: CG stops at |r|_2 <= row_tolerance sqrt(m), an RMS residual per row with a
// weight (m counts those; the identity rows of weight 0 have no residual of their own).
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

/// The preconditioner drop (AmgPcgSettings::preconditioner_drop) for S of a `dimension`-D
/// particle system, as measured on the dam-break scaling states (one thread). A 3D S has about
/// 270 entries per row, most of them weak: dropping below 0.1 sqrt(a_ii a_jj) took the 3D state
/// at 27 648 particles from 13.1-14.1 s to 7.5 s over 2 steps (1 610 CG iterations against 908,
/// each much cheaper) and at 9 826 from 3.75 to 2.74 s; 0.05, 0.12, 0.2 and 0.3 took 8.8-9.3,
/// 7.5, 8.1 and 8.5 s at 27 648. In 2D (31 entries per row) 0.03 and 0.1 were slower (0.85 and
/// 0.95 s against 0.65 s over 10 steps at 9 870 particles). docs/performance.md, "The
/// preconditioner's drop in 3D".
inline double pcg_preconditioner_drop(int dimension) { return dimension == 3 ? 0.1 : 0.01; }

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
