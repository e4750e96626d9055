#pragma once
// The Hessian of a minimization problem in the structured form of docs/design.md §2b:
//   H = blockdiag(B_1 .. B_N) + R^T diag(w) R + extra,
// B_i one block_size x block_size block per node (for the IP potential: mass and barriers
// of one particle), R the sparse rows of constraint gradients with weights w >= 0 (the bulk
// energy's dJ_i/dx; optionally with the slopes of those terms' gradient along them), and
// `extra` an optional symmetric sparse part given as triplets of both triangles (projected
// pair blocks). energy/ writes it, optim/ solves with it: one type, no
// conversion between the two. Depends on Eigen only, so both modules may include it.

#include <Eigen/Core>
#include <Eigen/Sparse>
#include <vector>

namespace ipsph {

struct StructuredHessian {
  int block_size = 1;
  Eigen::MatrixXd blocks;                             // block_size by n: block i = columns of i
  Eigen::SparseMatrix<double, Eigen::RowMajor> rows;  // m by n
  Eigen::VectorXd weights;                            // m
  /// m: the writer's tag of each row, ignored by optim/ (the IP potential: the particle of
  /// the row, or -1 - b for boundary sample b).
  std::vector<int> row_owner;
  std::vector<Eigen::Triplet<double>> extra;          // n by n, symmetric, both triangles
  /// m, or empty: the row slopes sigma of the terms that wrote the rows, their gradient being
  /// R^T sigma (the IP potential: h^2 V kappa (J - 1) of the bulk energy; 0 where a term gives
  /// none). A start for solvers of rhs = -g: lambda = -sigma cancels that part (optim/pcg_step.hpp).
  Eigen::VectorXd row_slopes;

  /// Empties every part for `nodes` blocks of size `size` (n = size * nodes unknowns).
  void reset(int size, int nodes) {
    block_size = size;
    blocks.setZero(size, size * nodes);
    rows.resize(0, size * nodes);
    weights.resize(0);
    row_slopes.resize(0);
    row_owner.clear();
    extra.clear();
  }

  int size() const { return static_cast<int>(blocks.cols()); }
  int nodes() const { return size() / block_size; }
  bool has_extra() const { return !extra.empty(); }

  /// Block i as a fixed-size view (Size must equal block_size).
  template <int Size>
  auto block(int i) {
    return blocks.template block<Size, Size>(0, Size * i);
  }
  template <int Size>
  auto block(int i) const {
    return blocks.template block<Size, Size>(0, Size * i);
  }
};

/// A row of R that a model switches on along a step: its term ½ w_k (R_k p)² in the quadratic
/// model becomes ½ weight (offset + R_k p)² (a constraint that is inactive at the point, with
/// value `offset` there, which the step p would carry past its bound).
struct RowActivation {
  int row = 0;
  double weight = 0;
  double offset = 0;
};

}  // namespace ipsph
