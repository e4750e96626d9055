#pragma once
// What the minimizer needs of an objective: value, gradient, a PSD Hessian and the largest
// feasible step. optim/ knows nothing else about the problem (here: a fluid).

#include <Eigen/Core>
#include <Eigen/Sparse>
#include <limits>

namespace ipsph {

/// A PSD Hessian in the structured form H = blockdiag(B_i) + R^T diag(w) R + extra
/// (DESIGN §2b): B_i dense block_size^2 blocks on the diagonal, R an m by n sparse matrix of
/// rows with weights w >= 0, `extra` an optional symmetric sparse part (empty: 0 by 0).
struct StructuredHessian {
  int block_size = 1;
  Eigen::MatrixXd blocks;                             // block_size by n: block i = columns of i
  Eigen::SparseMatrix<double, Eigen::RowMajor> rows;  // m by n
  Eigen::VectorXd weights;                            // m
  Eigen::SparseMatrix<double> extra;                  // n by n or empty

  int size() const { return static_cast<int>(blocks.cols()); }
  bool has_extra() const { return extra.rows() > 0 && extra.nonZeros() > 0; }
};

class Problem {
 public:
  virtual ~Problem() = default;
  /// E(x); +inf where x is infeasible.
  virtual double value(const Eigen::VectorXd& x) = 0;
  virtual void gradient(const Eigen::VectorXd& x, Eigen::VectorXd& gradient) = 0;
  virtual void hessian(const Eigen::VectorXd& x, StructuredHessian& hessian) = 0;
  /// Largest alpha such that x + s p is feasible for all s in [0, alpha).
  virtual double max_step(const Eigen::VectorXd& /*x*/, const Eigen::VectorXd& /*p*/) {
    return std::numeric_limits<double>::infinity();
  }
  /// A problem-specific condition that must also hold before the minimizer stops on a small
  /// step p at x (e.g. that p changes the solution's derived quantities little).
  virtual bool accept_stop(const Eigen::VectorXd& /*x*/, const Eigen::VectorXd& /*p*/) {
    return true;
  }
};

}  // namespace ipsph
