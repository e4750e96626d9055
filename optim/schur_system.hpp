#pragma once
// The reduced system of the Schur (Woodbury) step, shared by the direct (CHOLMOD) and the
// iterative (preconditioned CG) paths. For H = B + R^T W R with the active rows a (w > 0):
//   S = W_a^{-1} + R_a B^{-1} R_a^T,   S lambda = R_a B^{-1} rhs,
//   p = B^{-1} (rhs - R_a^T lambda),
// one unknown per active row. Requires extra = 0.

#include <Eigen/Sparse>
#include <vector>

#include "optim/problem.hpp"

namespace ipsph {

struct SchurSystem {
  std::vector<int> active;                                  // rows of R with w > 0
  Eigen::SparseMatrix<double> B_inverse;                    // n by n, block diagonal
  Eigen::SparseMatrix<double, Eigen::RowMajor> RB;          // R_a B^{-1}, m by n
  Eigen::SparseMatrix<double, Eigen::RowMajor> Ra;          // R_a, m by n
  Eigen::SparseMatrix<double> S;                            // m by m, both triangles

  int size() const { return static_cast<int>(active.size()); }
};

/// Forms every part of `system` for `hessian` (throws std::invalid_argument if it has an
/// extra part). With no active row, S is empty and only B_inverse is set.
void form_schur_system(const StructuredHessian& hessian, SchurSystem& system);

/// The right-hand side of the reduced system, R_a B^{-1} rhs.
Eigen::VectorXd schur_rhs(const SchurSystem& system, const Eigen::VectorXd& rhs);

/// The step p = B^{-1} (rhs - R_a^T lambda) from the multipliers of the active rows.
Eigen::VectorXd schur_back_substitute(const SchurSystem& system, const Eigen::VectorXd& rhs,
                                      const Eigen::VectorXd& lambda);

}  // namespace ipsph
