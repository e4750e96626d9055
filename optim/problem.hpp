#pragma once
// What the minimizer needs of an objective: value, gradient, a PSD Hessian and the largest
// feasible step. optim/ knows nothing else about the problem (here: a fluid).

#include <Eigen/Core>
#include <Eigen/Sparse>
#include <limits>
#include <vector>

#include "common/structured_hessian.hpp"

namespace ipsph {

class Problem {
 public:
  virtual ~Problem() = default;
  /// E(x); +inf where x is infeasible.
  virtual double value(const Eigen::VectorXd& x) = 0;
  /// E at a point within a hair of the last one whose gradient was evaluated, for estimates
  /// that never decide acceptance (the line search's curvature probe): a problem may reuse
  /// that point's data (neighbour lists) to make it cheap. Default: value(x).
  virtual double value_near(const Eigen::VectorXd& x) { return value(x); }
  virtual void gradient(const Eigen::VectorXd& x, Eigen::VectorXd& gradient) = 0;
  virtual void hessian(const Eigen::VectorXd& x, StructuredHessian& hessian) = 0;
  /// Both at one point (Newton's direction): a problem may form the gradient from the Hessian's
  /// parts. Default: gradient, then hessian.
  virtual void gradient_and_hessian(const Eigen::VectorXd& x, Eigen::VectorXd& g, StructuredHessian& h) {
    gradient(x, g);
    hessian(x, h);
  }
  /// Largest alpha such that x + s p is feasible for all s in [0, alpha).
  virtual double max_step(const Eigen::VectorXd& /*x*/, const Eigen::VectorXd& /*p*/) {
    return std::numeric_limits<double>::infinity();
  }
  /// The rows of the Hessian last evaluated at x (`hessian`) whose constraints are inactive at
  /// x but which the model step p would carry past their bound: the minimizer may solve again
  /// with them switched on (NewtonSettings::predict_activations). Appends to `out`; default
  /// none.
  virtual void activations(const Eigen::VectorXd& /*x*/, const StructuredHessian& /*hessian*/,
                           const Eigen::VectorXd& /*p*/, std::vector<RowActivation>& /*out*/) {}
  /// A problem-specific condition that must also hold before the minimizer stops on a small
  /// step p at x (e.g. that p changes the solution's derived quantities little).
  virtual bool accept_stop(const Eigen::VectorXd& /*x*/, const Eigen::VectorXd& /*p*/) {
    return true;
  }
};

}  // namespace ipsph
