// The matrix BoomerAMG is set up on and smooths with (preconditioner_matrix, optim/amg_pcg.hpp):
//  (a) it is A without its weak off-diagonal entries, each dropped entry's magnitude added to
//      both of its diagonals, so that F - A is positive semidefinite (F is SPD with A);
//  (b) CG still iterates on A: with F as the preconditioner's matrix, the answer is A's to the
//      tolerance, not F's, and agrees with a direct solve.

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <Eigen/SparseCholesky>
#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include "optim/amg_pcg.hpp"

namespace ipsph {
namespace {

/// An SPD matrix on a side x side grid, each row coupled to the rows within three cells, with
/// off-diagonal magnitudes spread over five decades (as the Schur complement's pairs near
/// 2 r_s are far weaker than close ones) and both signs; diagonally dominant. Full storage.
Eigen::SparseMatrix<double> spread_matrix(int side, unsigned seed) {
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> decade(-5.0, 0.0), sign(-1.0, 1.0);
  const int n = side * side;
  std::vector<Eigen::Triplet<double>> entries;
  Eigen::VectorXd diagonal = Eigen::VectorXd::Constant(n, 0.01);
  for (int i = 0; i < side; ++i)
    for (int j = 0; j < side; ++j)
      for (int di = 0; di <= 3; ++di)
        for (int dj = -3; dj <= 3; ++dj) {
          if (di == 0 && dj <= 0) continue;
          const int k = i + di, l = j + dj;
          if (k >= side || l < 0 || l >= side) continue;
          const double w = std::pow(10.0, decade(random)) * (sign(random) < 0.8 ? -1.0 : 1.0);
          const int a = i * side + j, b = k * side + l;
          entries.emplace_back(a, b, w);
          entries.emplace_back(b, a, w);
          diagonal[a] += std::abs(w), diagonal[b] += std::abs(w);
        }
  for (int a = 0; a < n; ++a) entries.emplace_back(a, a, diagonal[a]);
  Eigen::SparseMatrix<double> A(n, n);
  A.setFromTriplets(entries.begin(), entries.end());
  return A;
}

TEST(PreconditionerMatrix, DropsWeakEntriesOntoTheDiagonalAndStaysAboveA) {
  const Eigen::SparseMatrix<double> A = spread_matrix(12, 3);
  const double drop = 0.01;
  const Eigen::SparseMatrix<double> F = preconditioner_matrix(A, drop);
  const Eigen::MatrixXd a = Eigen::MatrixXd(A), f = Eigen::MatrixXd(F);
  Eigen::VectorXd dropped = Eigen::VectorXd::Zero(a.rows());
  int kept = 0, gone = 0;
  for (int i = 0; i < a.rows(); ++i)
    for (int j = 0; j < a.cols(); ++j) {
      if (i == j) continue;
      if (a(i, j) == 0) {
        EXPECT_EQ(f(i, j), 0.0);
        continue;
      }
      if (std::abs(a(i, j)) >= drop * std::sqrt(a(i, i) * a(j, j))) {
        EXPECT_EQ(f(i, j), a(i, j)) << i << "," << j;
        ++kept;
      } else {
        EXPECT_EQ(f(i, j), 0.0) << i << "," << j;
        dropped[i] += std::abs(a(i, j));
        ++gone;
      }
    }
  EXPECT_GT(kept, 0);
  EXPECT_GT(gone, kept / 4);  // the matrix has weak entries to drop
  for (int i = 0; i < a.rows(); ++i) EXPECT_NEAR(f(i, i), a(i, i) + dropped[i], 1e-14 * a(i, i));
  EXPECT_EQ(F.nonZeros(), a.rows() + kept);
  EXPECT_LT((f - f.transpose()).norm(), 1e-15 * f.norm());
  // F - A is a sum of positive semidefinite pair terms (without the diagonal's share of the
  // dropped entries it would not be: a dropped entry alone is indefinite).
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> difference(f - a);
  EXPECT_GT(difference.eigenvalues().minCoeff(), -1e-12 * a.diagonal().maxCoeff());
  // Nothing to drop at 0.
  EXPECT_EQ((Eigen::MatrixXd(preconditioner_matrix(A, 0.0)) - a).norm(), 0.0);
  // Compressed, each column's rows ascending (fill() copies the arrays as they are).
  ASSERT_TRUE(F.isCompressed());
  for (int k = 0; k < F.outerSize(); ++k)
    for (int p = F.outerIndexPtr()[k] + 1; p < F.outerIndexPtr()[k + 1]; ++p)
      EXPECT_LT(F.innerIndexPtr()[p - 1], F.innerIndexPtr()[p]) << k;
}

// A column without a stored diagonal gets one, in its place among the rows: its threshold
// drop sqrt(a_ii a_jj) is then 0, so nothing is dropped from it and the new diagonal is 0 (fill()
// takes the matrix; an SPD one has every diagonal). The other columns drop as ever.
TEST(PreconditionerMatrix, AColumnWithoutADiagonalGetsOneInItsPlace) {
  const int n = 5;
  std::vector<Eigen::Triplet<double>> entries = {{0, 0, 4.0},  {4, 4, 4.0},  {1, 1, 1.0},   {3, 3, 1.0},
                                                 {2, 0, 1e-4}, {0, 2, 1e-4}, {2, 4, -2e-4}, {4, 2, -2e-4},
                                                 {1, 3, 1e-3}, {3, 1, 1e-3}};
  Eigen::SparseMatrix<double> A(n, n);
  A.setFromTriplets(entries.begin(), entries.end());  // no (2, 2)
  A.makeCompressed();
  const Eigen::SparseMatrix<double> F = preconditioner_matrix(A, 0.01);
  EXPECT_EQ(F.nonZeros(), A.nonZeros() + 1 - 2);  // (2, 2) in, (1, 3) and (3, 1) out
  EXPECT_EQ(F.coeff(2, 2), 0.0);
  EXPECT_EQ(F.coeff(0, 2), 1e-4);
  EXPECT_EQ(F.coeff(4, 2), -2e-4);
  EXPECT_EQ(F.coeff(1, 1), 1.0 + 1e-3);
  EXPECT_EQ(F.coeff(1, 3), 0.0);
  for (int k = 0; k < n; ++k)
    for (int p = F.outerIndexPtr()[k] + 1; p < F.outerIndexPtr()[k + 1]; ++p)
      EXPECT_LT(F.innerIndexPtr()[p - 1], F.innerIndexPtr()[p]) << k;
}

TEST(PreconditionerMatrix, CgStillSolvesTheUnfilteredMatrix) {
  const Eigen::SparseMatrix<double> A = spread_matrix(40, 7);
  const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(A.rows(), -1.0, 2.0);
  const Eigen::VectorXd exact = Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>>(A).solve(b);
  AmgPcgSettings settings;
  settings.absolute_tolerance = 1e-10 * std::sqrt(static_cast<double>(A.rows()));
  ASSERT_GT(settings.preconditioner_drop, 0.0);  // the defaults filter and split the sweeps
  ASSERT_TRUE(settings.split_sweeps);
  const double default_drop = settings.preconditioner_drop;
  for (const bool split : {true, false}) {
    settings.split_sweeps = split;
    double unfiltered_residual = -1;
    for (const double drop : {0.0, default_drop, 0.1}) {
      settings.preconditioner_drop = drop;
      Eigen::VectorXd x = Eigen::VectorXd::Zero(A.rows());
      const AmgPcgReport report = solve_amg_pcg(A, b, x, settings);
      EXPECT_TRUE(report.converged) << drop << " " << split;
      EXPECT_LE((A * x - b).norm(), settings.absolute_tolerance) << drop << " " << split;
      EXPECT_LT((x - exact).lpNorm<Eigen::Infinity>(), 1e-8 * exact.lpNorm<Eigen::Infinity>())
          << drop << " " << split;
      if (drop == 0) {
        unfiltered_residual = report.residual_norm;
        continue;
      }
      // The filtered matrix's own answer is another one: CG did not solve it ...
      const Eigen::SparseMatrix<double> F = preconditioner_matrix(A, drop);
      EXPECT_GT((F * x - b).norm(), 1e3 * settings.absolute_tolerance) << drop << " " << split;
      // ... but the V-cycles ran on it: another preconditioner, other CG iterates.
      EXPECT_NE(report.residual_norm, unfiltered_residual) << drop << " " << split;
    }
  }
}

// hypre's smoothers divide by each row's first entry, which the direct ParCSR copy makes the
// diagonal: a row without one is refused before any V-cycle, not smoothed by another entry.
TEST(PreconditionerMatrix, ARowWithoutADiagonalIsRefused) {
  Eigen::SparseMatrix<double> A = spread_matrix(6, 5);
  A.coeffRef(7, 7) = 0;
  A.prune([](Eigen::Index i, Eigen::Index j, double) { return !(i == 7 && j == 7); });
  A.makeCompressed();
  AmgPcgSettings settings;
  settings.absolute_tolerance = 1e-8;
  settings.preconditioner_drop = 0;  // (the filtered copy would put a diagonal back)
  Eigen::VectorXd x = Eigen::VectorXd::Zero(A.rows());
  EXPECT_THROW(solve_amg_pcg(A, Eigen::VectorXd::Ones(A.rows()), x, settings), std::logic_error);
  // The same matrix with its diagonal solves.
  Eigen::SparseMatrix<double> B = spread_matrix(6, 5);
  x.setZero();
  EXPECT_TRUE(solve_amg_pcg(B, Eigen::VectorXd::Ones(B.rows()), x, settings).converged);
}

}  // namespace
}  // namespace ipsph
