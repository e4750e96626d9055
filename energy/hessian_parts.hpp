#pragma once
// The Hessian of the incremental potential in the structured form of DESIGN §2b:
//   H = blockdiag(B_1 .. B_N) + R^T diag(w) R + extra,
// B_i one Dim x Dim block per particle (mass and barriers), R the rows of constraint
// gradients (here dJ_i/dx of the compressed particles) with weights w >= 0, and `extra` an
// optional symmetric sparse part (projected pair blocks), given as triplets of both triangles.

#include <Eigen/Sparse>
#include <vector>

#include "sph/types.hpp"

namespace ipsph {

template <int Dim>
struct HessianParts {
  std::vector<Mat<Dim>> blocks;                       // N blocks
  Eigen::SparseMatrix<double, Eigen::RowMajor> rows;  // m by Dim N
  Eigen::VectorXd weights;                            // m
  std::vector<int> row_particle;                      // m: particle of each row; -1 - b: sample b
  std::vector<Eigen::Triplet<double>> extra;          // Dim N square, symmetric

  void reset(int particles) {
    blocks.assign(particles, Mat<Dim>::Zero());
    rows.resize(0, Dim * particles);
    weights.resize(0);
    row_particle.clear();
    extra.clear();
  }
};

}  // namespace ipsph
