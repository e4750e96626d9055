#pragma once
// Local-to-global assembly shared by every energy term: dense Dim x Dim blocks of a stencil
// scattered into global triplets (thread-local lists gathered in thread order, so the result
// does not depend on scheduling for a fixed thread count), and rows appended to the
// structured Hessian's R.

#include <Eigen/Sparse>
#include <omp.h>

#include <vector>

#include "common/structured_hessian.hpp"
#include "sph/types.hpp"

namespace ipsph {

/// One triplet list per OpenMP thread; add() from inside a parallel loop, gather() after it.
class ThreadTriplets {
 public:
  ThreadTriplets() : local_(omp_get_max_threads()) {}

  /// Adds block at (Dim a .. Dim a + Dim, Dim b .. Dim b + Dim) to the calling thread's list.
  template <int Dim>
  void add(int a, int b, const Mat<Dim>& block) {
    auto& out = local_[omp_get_thread_num()];
    for (int r = 0; r < Dim; ++r)
      for (int c = 0; c < Dim; ++c) out.emplace_back(Dim * a + r, Dim * b + c, block(r, c));
  }

  /// Appends every thread's triplets, in thread order, to `all`.
  void gather(std::vector<Eigen::Triplet<double>>& all) {
    for (auto& v : local_) all.insert(all.end(), v.begin(), v.end());
  }

 private:
  std::vector<std::vector<Eigen::Triplet<double>>> local_;
};

/// Appends rows R (with weights w, owner tags and row slopes; slopes of another size: none, 0)
/// below the rows already in `hessian`.
inline void append_rows(StructuredHessian& hessian, Eigen::SparseMatrix<double, Eigen::RowMajor>&& R,
                        Eigen::VectorXd&& w, std::vector<int>&& owners, Eigen::VectorXd slopes = {}) {
  if (slopes.size() != w.size()) slopes.setZero(w.size());
  using RowMatrix = Eigen::SparseMatrix<double, Eigen::RowMajor>;
  // Eigen 3.4's SparseMatrix has no move assignment (= std::move copies every entry): swap.
  if (hessian.rows.rows() == 0) {
    hessian.rows.swap(R);
    hessian.weights = std::move(w);
    hessian.row_owner = std::move(owners);
    hessian.row_slopes = std::move(slopes);
    return;
  }
  const int before = static_cast<int>(hessian.rows.rows());
  RowMatrix stacked(before + R.rows(), hessian.rows.cols());
  stacked.reserve(hessian.rows.nonZeros() + R.nonZeros());
  for (const RowMatrix* part : {&hessian.rows, &R}) {
    const int offset = part == &R ? before : 0;
    for (int r = 0; r < part->rows(); ++r) {
      stacked.startVec(offset + r);
      for (RowMatrix::InnerIterator it(*part, r); it; ++it) stacked.insertBack(offset + r, it.col()) = it.value();
    }
  }
  stacked.finalize();
  hessian.rows.swap(stacked);
  Eigen::VectorXd all(hessian.weights.size() + w.size());
  all << hessian.weights, w;
  hessian.weights = std::move(all);
  Eigen::VectorXd all_slopes(hessian.row_slopes.size() + slopes.size());
  all_slopes << hessian.row_slopes, slopes;
  hessian.row_slopes = std::move(all_slopes);
  hessian.row_owner.insert(hessian.row_owner.end(), owners.begin(), owners.end());
}

}  // namespace ipsph
