#include "optim/schur_system.hpp"

#include <Eigen/Dense>
#include <stdexcept>

namespace ipsph {

namespace {

/// Inverse of every diagonal block, as a sparse block-diagonal matrix.
Eigen::SparseMatrix<double> block_diagonal_inverse(const Eigen::MatrixXd& blocks, int block_size) {
  const int n = static_cast<int>(blocks.cols());
  Eigen::SparseMatrix<double> B(n, n);
  B.reserve(Eigen::VectorXi::Constant(n, block_size));
  for (int b = 0; b < n / block_size; ++b) {
    const Eigen::MatrixXd inverse = blocks.middleCols(b * block_size, block_size).inverse();
    for (int c = 0; c < block_size; ++c)
      for (int r = 0; r < block_size; ++r)
        B.insert(b * block_size + r, b * block_size + c) = inverse(r, c);
  }
  B.makeCompressed();
  return B;
}

Eigen::SparseMatrix<double, Eigen::RowMajor> active_rows(const StructuredHessian& h,
                                                         const std::vector<int>& active) {
  const int m = static_cast<int>(active.size());
  Eigen::SparseMatrix<double, Eigen::RowMajor> Ra(m, h.size());
  long nnz = 0;
  for (int r : active) nnz += h.rows.outerIndexPtr()[r + 1] - h.rows.outerIndexPtr()[r];
  Ra.reserve(nnz);
  for (int k = 0; k < m; ++k) {
    Ra.startVec(k);
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(h.rows, active[k]); it; ++it)
      Ra.insertBack(k, it.col()) = it.value();
  }
  Ra.finalize();
  return Ra;
}

}  // namespace

void form_schur_system(const StructuredHessian& h, SchurSystem& system) {
  if (h.has_extra())
    throw std::invalid_argument("the Schur step needs H = B + R^T W R (no extra part): use the full solve");
  system.B_inverse = block_diagonal_inverse(h.blocks, h.block_size);
  system.active.clear();
  for (int r = 0; r < h.weights.size(); ++r)
    if (h.weights[r] > 0) system.active.push_back(r);
  const int m = system.size();
  system.Ra = active_rows(h, system.active);
  system.RB = system.Ra * system.B_inverse;
  if (m == 0) {
    system.S.resize(0, 0);
    return;
  }
  system.S = Eigen::SparseMatrix<double>(system.RB * Eigen::SparseMatrix<double>(system.Ra.transpose()));
  for (int k = 0; k < m; ++k) system.S.coeffRef(k, k) += 1.0 / h.weights[system.active[k]];
  system.S.makeCompressed();
}

Eigen::VectorXd schur_rhs(const SchurSystem& system, const Eigen::VectorXd& rhs) {
  return system.RB * rhs;
}

Eigen::VectorXd schur_back_substitute(const SchurSystem& system, const Eigen::VectorXd& rhs,
                                      const Eigen::VectorXd& lambda) {
  if (system.size() == 0) return system.B_inverse * rhs;
  return system.B_inverse * (rhs - Eigen::SparseMatrix<double>(system.Ra.transpose()) * lambda);
}

}  // namespace ipsph
