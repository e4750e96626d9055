#include "optim/projected_newton.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "optim/stopwatch.hpp"

namespace ipsph {

namespace {
using Clock = StopwatchClock;
}  // namespace

double ProjectedNewton::line_search(Problem& problem, const Eigen::VectorXd& p, double energy,
                                    Eigen::VectorXd& x, NewtonIteration& it, NewtonReport& report) {
  // Feasibility-filtered backtracking: accept only a strict decrease of E.
  const auto start = Clock::now();
  it.feasible_alpha = settings_.feasible_fraction * problem.max_step(x, p);
  double alpha = std::min(1.0, it.feasible_alpha);
  if (settings_.curvature_step) {
    const double jump = parabola_minimizer(problem, x, p, energy, settings_.curvature_probe * alpha);
    it.curvature_jump = jump > 0 && jump < settings_.curvature_jump_below * alpha;
    if (it.curvature_jump) alpha = jump;
  }
  if ((settings_.reversal_step || settings_.extrapolation_step) && !it.stop_accepted &&
      !it.curvature_jump) {
    const Secant secant = secant_step(p);
    it.reversal_step = secant.reversal && secant.length < alpha;
    it.extrapolation_step = !secant.reversal && secant.length > alpha && alpha < it.feasible_alpha;
    if (it.reversal_step) alpha = secant.length;
    if (it.extrapolation_step) alpha = std::min(secant.length, it.feasible_alpha);
  }
  Eigen::VectorXd trial;
  double trial_energy = energy;
  bool accepted = false;
  for (int k = 0; k <= settings_.max_backtracks; ++k) {
    trial = x + alpha * p;
    trial_energy = problem.value(trial);
    if (trial_energy < energy) {
      accepted = true;
      break;
    }
    ++it.backtracks;
    alpha *= 0.5;
  }
  if (it.curvature_jump) ++report.curvature_jumps;
  if (it.reversal_step) ++report.reversal_steps;
  if (it.extrapolation_step) ++report.extrapolation_steps;
  report.backtracks += it.backtracks;
  report.line_search_s += seconds_since(start);
  if (!accepted) return energy;
  it.alpha = alpha;
  if (settings_.reversal_step || settings_.extrapolation_step) {  // a copy only where used
    last_direction_ = p;
    last_alpha_ = alpha;
  }
  x.swap(trial);
  return trial_energy;
}

ProjectedNewton::Secant ProjectedNewton::secant_step(const Eigen::VectorXd& p) const {
  // In one dimension the last step alpha_0 p_0 leaves p = q p_0 with q = 1 - alpha_0 K / k (model
  // curvature k, E's K), so E's minimizer along p is at t = k / K = alpha_0 / (1 - q): shorter
  // than alpha_0 after an overshoot (q < 0), longer after a step the model held short (0 < q < 1).
  if (last_direction_.size() != p.size()) return {};
  const double pp = last_direction_.squaredNorm(), pq = p.dot(last_direction_);
  if (!(pp > 0)) return {};
  const double q = pq / pp, cosine = pq / (std::sqrt(pp) * p.norm());
  if (settings_.reversal_step && cosine < -settings_.reversal_cosine)
    return {last_alpha_ / (1.0 - q), true};
  if (settings_.extrapolation_step && cosine > settings_.extrapolation_cosine && q < 1)
    return {std::min(last_alpha_ / (1.0 - q), settings_.max_extrapolation), false};
  return {};
}

double ProjectedNewton::parabola_minimizer(Problem& problem, const Eigen::VectorXd& x,
                                           const Eigen::VectorXd& p, double energy,
                                           double tau) const {
  // E(x + t p) ~ E + t g.p + t^2 C / 2 near t = 0: C from E at t = tau, the slope exact.
  const double slope = gradient_.dot(p);
  if (!(slope < 0) || !(tau > 0)) return 0.0;
  const double at_tau = problem.value_near(x + tau * p);
  const double second_order = at_tau - energy - tau * slope;
  // Near the minimizer the second-order part sinks into E's rounding: no estimate there.
  const double rounding = 64 * std::numeric_limits<double>::epsilon() * std::abs(energy);
  if (!std::isfinite(second_order) || second_order <= rounding) return 0.0;
  return -slope * tau * tau / (2 * second_order);
}

Eigen::VectorXd ProjectedNewton::direction(Problem& problem, const Eigen::VectorXd& x,
                                           NewtonReport& report) {
  const auto start = Clock::now();
  problem.gradient_and_hessian(x, gradient_, hessian_);
  report.hessian_s += seconds_since(start);
  Eigen::VectorXd p = linear_->solve(hessian_, -gradient_, &report.multipliers, report.linear);
  if (settings_.predict_activations) {
    const ActivationOutcome a = switch_rows_on(problem, x, hessian_, gradient_, *linear_, settings_.activation, p,
                                               &report.multipliers, report.linear);
    report.activated_directions += a.rows > 0;
    report.activated_rows += a.rows;
    report.activation_fallbacks += a.fallback;
  }
  ++report.iterations;
  report.final_step_norm = p.lpNorm<Eigen::Infinity>();
  if (!p.allFinite()) throw std::runtime_error("Newton: non-finite search direction");
  return p;
}

StopTest ProjectedNewton::judge(Problem& problem, const Eigen::VectorXd& x,
                                const Eigen::VectorXd& p) const {
  StopTest test;
  test.step_norm = p.lpNorm<Eigen::Infinity>();
  test.decrement = -0.5 * gradient_.dot(p);
  test.small = test.step_norm < settings_.step_tolerance &&
               (settings_.decrement_tolerance <= 0 || test.decrement <= settings_.decrement_tolerance);
  test.accepted = test.small && problem.accept_stop(x, p);
  return test;
}

StopTest ProjectedNewton::stop_test(Problem& problem, const Eigen::VectorXd& x,
                                    NewtonReport& report) {
  if (!std::isfinite(problem.value(x)))
    throw std::invalid_argument("Newton: the tested point is infeasible");
  linear_->begin_minimization(settings_.step_tolerance);
  return judge(problem, x, direction(problem, x, report));
}

NewtonReport ProjectedNewton::minimize(Problem& problem, Eigen::VectorXd& x) {
  NewtonReport report;
  last_direction_.resize(0);
  linear_->begin_minimization(settings_.step_tolerance);
  double energy = problem.value(x);
  if (!std::isfinite(energy)) throw std::invalid_argument("Newton: the start point is infeasible");
  if (settings_.record_energies) report.energies.push_back(energy);
  while (true) {
    if (report.iterations >= settings_.max_iterations) {
      report.hit_cap = true;
      break;
    }
    const Eigen::VectorXd p = direction(problem, x, report);
    const StopTest test = judge(problem, x, p);
    NewtonIteration it;
    it.iteration = report.iterations;
    it.energy_before = energy;
    it.step_norm = test.step_norm;
    it.small = test.small;
    it.stop_accepted = test.accepted;
    energy = line_search(problem, p, energy, x, it, report);
    it.energy_after = energy;
    if (settings_.on_iteration) settings_.on_iteration(it);
    if (it.alpha == 0) {
      // No decrease along a descent direction: E is at its minimum to round-off here.
      ++report.line_search_failures;
      report.converged = it.small;
      break;
    }
    if (settings_.record_energies) report.energies.push_back(energy);
    if (it.stop_accepted) {
      report.converged = true;
      break;
    }
  }
  report.final_energy = energy;
  return report;
}

}  // namespace ipsph
