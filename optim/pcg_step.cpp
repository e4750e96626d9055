#include "optim/pcg_step.hpp"

#include <chrono>
#include <cmath>
#include <stdexcept>

namespace ipsph {

namespace {
using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}
}  // namespace

PcgStep::PcgStep(double row_tolerance, int max_iterations)
    : row_tolerance_(row_tolerance), max_iterations_(max_iterations) {
  if (!(row_tolerance > 0) || !std::isfinite(row_tolerance))
    throw std::invalid_argument("the PCG step needs a row tolerance > 0");
}

Eigen::VectorXd PcgStep::warm_start() const {
  const int m = system_.size();
  Eigen::VectorXd lambda = Eigen::VectorXd::Zero(m);
  // Rows keep their index while the row count stays (one row per particle and sample).
  if (previous_.size() == 0) return lambda;
  for (int k = 0; k < m; ++k) {
    const int r = system_.active[k];
    if (r < previous_.size()) lambda[k] = previous_[r];
  }
  return lambda;
}

Eigen::VectorXd PcgStep::solve(const StructuredHessian& h, const Eigen::VectorXd& rhs,
                               Eigen::VectorXd* multipliers, LinearSolveTimings& timings) {
  auto start = Clock::now();
  form_schur_system(h, system_);
  const int m = system_.size();
  if (multipliers) multipliers->setZero(h.weights.size());
  if (m == 0) {
    previous_.resize(0);
    timings.factorization_s += seconds_since(start);
    return schur_back_substitute(system_, rhs, Eigen::VectorXd());
  }
  const double forming_s = seconds_since(start);

  AmgPcgSettings settings;
  settings.absolute_tolerance = row_tolerance_ * std::sqrt(static_cast<double>(m));
  settings.max_iterations = max_iterations_;
  Eigen::VectorXd lambda = previous_.size() == h.weights.size() ? warm_start() : Eigen::VectorXd::Zero(m);
  const AmgPcgReport report = solve_amg_pcg(system_.S, schur_rhs(system_, rhs), lambda, settings);
  timings.factorization_s += forming_s + report.setup_s;
  timings.last_size = m;
  timings.last_nonzeros = (system_.S.nonZeros() + m) / 2;
  timings.cg_iterations += report.iterations;
  ++timings.cg_solves;
  if (!report.converged) ++timings.cg_unconverged;

  start = Clock::now();
  Eigen::VectorXd p = schur_back_substitute(system_, rhs, lambda);
  previous_.setZero(h.weights.size());
  for (int k = 0; k < m; ++k) previous_[system_.active[k]] = lambda[k];
  if (multipliers) *multipliers = previous_;
  timings.solve_s += report.solve_s + seconds_since(start);
  return p;
}

}  // namespace ipsph
