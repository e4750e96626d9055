#include "optim/pcg_step.hpp"

#include <chrono>
#include <cmath>
#include <stdexcept>

#include "optim/stopwatch.hpp"

namespace ipsph {

PcgStep::PcgStep(double row_tolerance, int max_iterations, bool reuse_preconditioner)
    : row_tolerance_(row_tolerance), max_iterations_(max_iterations), reuse_preconditioner_(reuse_preconditioner) {
  if (!(row_tolerance > 0) || !std::isfinite(row_tolerance))
    throw std::invalid_argument("the PCG step needs a row tolerance > 0");
}

Eigen::VectorXd PcgStep::warm_start(long rows) const {
  const int m = system_.size();
  Eigen::VectorXd lambda = Eigen::VectorXd::Zero(m);
  // Rows keep their index while the row count stays (one row per particle and sample).
  if (previous_.size() != rows) return lambda;
  for (int k = 0; k < m; ++k) lambda[k] = previous_[system_.active[k]];
  return lambda;
}

namespace {

/// The multiple c lambda of the earlier multipliers closest to the solution in S's norm,
/// c = lambda^T b / lambda^T S lambda: never a worse start than 0 in that norm.
void scale_warm_start(const Eigen::SparseMatrix<double>& S, const Eigen::VectorXd& b,
                      Eigen::VectorXd& lambda) {
  if (lambda.size() == 0 || !lambda.any()) return;
  const double curvature = lambda.dot(S * lambda);
  const double c = curvature > 0 ? lambda.dot(b) / curvature : 0.0;
  if (std::isfinite(c) && c != 0.0)
    lambda *= c;
  else
    lambda.setZero();  // (a non-finite lambda stays NaN times 0)
}

}  // namespace

Eigen::VectorXd PcgStep::reduced_solve(const Eigen::VectorXd& rhs, long rows,
                                       LinearSolveTimings& timings) {
  const int m = system_.size();
  AmgPcgSettings settings;
  settings.absolute_tolerance = row_tolerance_ * std::sqrt(static_cast<double>(m));
  settings.max_iterations = max_iterations_;
  settings.reuse_hierarchy = reuse_preconditioner_;
  const auto expanding = StopwatchClock::now();
  const Eigen::SparseMatrix<double> whole = whole_schur_matrix(system_);  // hypre reads whole rows
  timings.factorization_s += seconds_since(expanding);
  const Eigen::VectorXd b = schur_rhs(system_, rhs);
  Eigen::VectorXd lambda = warm_start(rows);
  scale_warm_start(whole, b, lambda);
  const AmgPcgReport report = amg_.solve(whole, tags_, b, lambda, settings);
  timings.factorization_s += report.setup_s;
  ++(report.reused_hierarchy ? timings.amg_reused_solves : timings.amg_setups);
  timings.solve_s += report.solve_s;
  timings.last_size = m;
  timings.last_nonzeros = system_.S.nonZeros();
  timings.cg_iterations += report.iterations;
  ++timings.cg_solves;
  if (!report.converged) ++timings.cg_unconverged;
  return lambda;
}

Eigen::VectorXd PcgStep::solve(const StructuredHessian& h, const Eigen::VectorXd& rhs,
                               Eigen::VectorXd* multipliers, LinearSolveTimings& timings) {
  const auto forming = StopwatchClock::now();
  form_schur_system(h, system_);
  schur_row_names(h, system_, tags_);
  timings.factorization_s += seconds_since(forming);
  const long rows = h.weights.size();
  const Eigen::VectorXd lambda = system_.size() > 0 ? reduced_solve(rhs, rows, timings) : Eigen::VectorXd();

  const auto start = StopwatchClock::now();
  Eigen::VectorXd p = schur_back_substitute(system_, rhs, lambda);
  previous_.setZero(rows);
  for (int k = 0; k < system_.size(); ++k) previous_[system_.active[k]] = lambda[k];
  if (multipliers) *multipliers = previous_;
  timings.solve_s += seconds_since(start);
  return p;
}

}  // namespace ipsph
