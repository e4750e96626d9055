// Tests of SparseCholesky's ordering carried across a change of size (optim/linear_solver.hpp):
// rows named by tags keep their place in the previous ordering and new rows are placed after
// their last-ordered kept neighbour, without a fresh AMD ordering; the factorization stays
// exact, whatever order the rows come in. Rows of the same count but other tags are carried
// too (across time steps the rows change, not always their count), and an ordering restored
// into a fresh solver (a resumed run) factorizes bit for bit as the solver it came from. A
// fresh ordering of a large 3D factor is METIS's nested dissection, where it takes fewer flops
// than AMD's; a small 2D one stays AMD's. A matrix given as its lower triangle alone (the Schur
// step's S) is ordered, carried and factorized as the whole one. CHOLMOD's statistics timers
// read ipsph's coarse-clock SuiteSparse_time (optim/linear_solver.cpp), not the library's.

#include <dlfcn.h>
#include <gtest/gtest.h>

#include <Eigen/Sparse>
#include <chrono>
#include <thread>
#include <limits>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "optim/linear_solver.hpp"

extern "C" double SuiteSparse_time(void);

namespace ipsph {
namespace {

TEST(SparseCholesky, CholmodsTimersReadTheCoarseClockOfIpsph) {
  // The dynamic linker resolves CHOLMOD's calls in the global scope, where the executable's
  // definition comes first: the one dlsym finds there is the one CHOLMOD calls.
  void* found = dlsym(RTLD_DEFAULT, "SuiteSparse_time");
  ASSERT_NE(found, nullptr);
  Dl_info where{};
  ASSERT_NE(dladdr(found, &where), 0);
  ASSERT_NE(where.dli_fname, nullptr);
  EXPECT_EQ(std::string(where.dli_fname).find("suitesparseconfig"), std::string::npos)
      << "CHOLMOD would read the library's clock, in " << where.dli_fname;
  // Still seconds of a monotonic clock, to the coarse clock's tick (a few milliseconds).
  using Clock = std::chrono::steady_clock;
  const double t0 = SuiteSparse_time();
  const auto start = Clock::now();
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  const double elapsed = SuiteSparse_time() - t0;
  const double measured = std::chrono::duration<double>(Clock::now() - start).count();
  EXPECT_NEAR(elapsed, measured, 0.05);  // a tick of the coarse clock is 1-10 ms
  EXPECT_GT(elapsed, 0.03);
}

/// An SPD matrix over the points `ids` of a random 2D cloud: 1 + (neighbour count) on the
/// diagonal, -1 between points closer than `radius`; row k is point ids[k].
Eigen::SparseMatrix<double> cloud_matrix(const std::vector<Eigen::Vector2d>& points,
                                         const std::vector<int>& ids, double radius) {
  const int n = static_cast<int>(ids.size());
  std::vector<Eigen::Triplet<double>> entries;
  for (int a = 0; a < n; ++a) {
    double degree = 1;
    for (int b = 0; b < n; ++b) {
      if (a == b || (points[ids[a]] - points[ids[b]]).norm() >= radius) continue;
      entries.emplace_back(a, b, -1.0);
      degree += 1;
    }
    entries.emplace_back(a, a, degree);
  }
  Eigen::SparseMatrix<double> A(n, n);
  A.setFromTriplets(entries.begin(), entries.end());
  return A;
}

struct Cloud {
  std::vector<Eigen::Vector2d> points;
  std::vector<int> first, second;  // the rows of the two matrices (point ids)
};

/// 400 points; the first matrix has 380 of them, the second all 400 in another order.
Cloud make_cloud() {
  Cloud cloud;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  for (int i = 0; i < 400; ++i) cloud.points.emplace_back(uniform(rng), uniform(rng));
  for (int i = 0; i < 400; ++i)
    if (i % 20 != 7) cloud.first.push_back(i);
  for (int i = 399; i >= 0; --i) cloud.second.push_back(i);
  return cloud;
}

void expect_solves(const SparseCholesky& cholesky, const Eigen::SparseMatrix<double>& A) {
  const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(A.rows(), 1.0, 2.0);
  EXPECT_LT((A * cholesky.solve(b) - b).norm(), 1e-10 * b.norm());
}

TEST(SparseCholesky, TagsCarryTheOrderingAcrossAChangeOfSize) {
  const Cloud cloud = make_cloud();
  const Eigen::SparseMatrix<double> A1 = cloud_matrix(cloud.points, cloud.first, 0.08);
  const Eigen::SparseMatrix<double> A2 = cloud_matrix(cloud.points, cloud.second, 0.08);
  ASSERT_GT(A2.nonZeros(), 8 * A2.rows());  // neighbours enough to need an ordering
  SparseCholesky cholesky;
  LinearSolveTimings timings;
  ASSERT_TRUE(cholesky.factorize(A1, timings, &cloud.first));
  expect_solves(cholesky, A1);
  ASSERT_TRUE(cholesky.factorize(A2, timings, &cloud.second));
  expect_solves(cholesky, A2);
  EXPECT_EQ(timings.analyses, 2);
  EXPECT_EQ(timings.orderings, 1);
  EXPECT_EQ(timings.carried_orderings, 1);
  // And back to the smaller set: the 20 rows that leave drop out of the carried ordering.
  ASSERT_TRUE(cholesky.factorize(A1, timings, &cloud.first));
  expect_solves(cholesky, A1);
  EXPECT_EQ(timings.orderings + timings.carried_orderings, 3);
}

/// The carried ordering's contract, checked on the whole matrix A: a new row (a tag the previous
/// ordering lacks) comes right after its kept neighbour of the latest old position, before the
/// kept row that followed that one. Returns how many new rows it checked.
int expect_new_rows_after_their_last_neighbour(const Eigen::SparseMatrix<double>& A,
                                                const std::vector<int>& tags,
                                                const CholeskyOrdering& before,
                                                const std::vector<int>& position) {
  std::map<int, int> old_position;  // tag -> position in the previous ordering
  for (size_t k = 0; k < before.tags.size(); ++k) old_position[before.tags[k]] = before.inverse[k];
  std::map<int, int> row_at_old;    // old position -> row of A (kept rows only)
  for (int k = 0; k < A.rows(); ++k)
    if (old_position.count(tags[k])) row_at_old[old_position[tags[k]]] = k;
  int checked = 0;
  for (int k = 0; k < A.rows(); ++k) {
    if (old_position.count(tags[k])) continue;
    int last = -1;  // the kept neighbour of the latest old position
    for (Eigen::SparseMatrix<double>::InnerIterator it(A, k); it; ++it) {
      const int j = static_cast<int>(it.row());
      if (j != k && old_position.count(tags[j]) && (last < 0 || old_position[tags[j]] > old_position[tags[last]]))
        last = j;
    }
    if (last < 0) continue;
    EXPECT_GT(position[k], position[last]) << "new row " << k;
    const auto next = row_at_old.upper_bound(old_position[tags[last]]);
    if (next != row_at_old.end()) {
      EXPECT_LT(position[k], position[next->second]) << "new row " << k;
    }
    ++checked;
  }
  return checked;
}

TEST(SparseCholesky, ItsLowerTriangleAloneFactorizesAsTheWholeMatrix) {
  // The Schur step hands over S's lower triangle only: the fresh ordering, the carried one
  // (a new row goes after its last-ordered kept neighbour, whichever triangle holds the
  // coupling) and the solves must be those of the whole matrix, bit for bit.
  const Cloud cloud = make_cloud();
  std::vector<int> ascending(400);  // all points, in ascending order this time
  for (int i = 0; i < 400; ++i) ascending[i] = i;
  // Fresh, carried to the new rows in descending order, back, and carried in ascending order.
  const std::vector<const std::vector<int>*> rounds{&cloud.first, &cloud.second, &cloud.first, &ascending};
  SparseCholesky whole, lower;
  LinearSolveTimings whole_timings, lower_timings;
  for (size_t round = 0; round < rounds.size(); ++round) {
    const std::vector<int>& tags = *rounds[round];
    const Eigen::SparseMatrix<double> A = cloud_matrix(cloud.points, tags, 0.08);
    const Eigen::SparseMatrix<double> L = A.triangularView<Eigen::Lower>();
    ASSERT_LT(L.nonZeros(), A.nonZeros());
    const CholeskyOrdering before = lower.ordering();
    ASSERT_TRUE(whole.factorize(A, whole_timings, &tags));
    ASSERT_TRUE(lower.factorize(L, lower_timings, &tags));
    const std::vector<int>& position = lower.ordering().inverse;
    EXPECT_EQ(position, whole.ordering().inverse) << "round " << round;
    const int checked = round > 0 ? expect_new_rows_after_their_last_neighbour(A, tags, before, position) : 0;
    if (round % 2 == 1) {
      EXPECT_GT(checked, 10) << "round " << round << " has new rows to place";
    }
    const Eigen::VectorXd rhs = Eigen::VectorXd::LinSpaced(A.rows(), 1.0, 2.0);
    const Eigen::VectorXd x = lower.solve(rhs);
    EXPECT_EQ(x, whole.solve(rhs)) << "round " << round;
    EXPECT_LT((A * x - rhs).norm(), 1e-10 * rhs.norm());
    EXPECT_EQ(lower_timings.last_nonzeros, L.nonZeros());
  }
  EXPECT_EQ(lower_timings.carried_orderings, 3);
  EXPECT_EQ(lower_timings.orderings, whole_timings.orderings);
}

TEST(SparseCholesky, OtherRowsOfTheSameCountAreCarriedByTheirTags) {
  const Cloud cloud = make_cloud();
  std::vector<int> other;  // 380 rows again, 20 of them other points
  for (int i = 0; i < 400; ++i)
    if (i % 20 != 11) other.push_back(i);
  ASSERT_EQ(other.size(), cloud.first.size());
  const Eigen::SparseMatrix<double> A1 = cloud_matrix(cloud.points, cloud.first, 0.08);
  const Eigen::SparseMatrix<double> A3 = cloud_matrix(cloud.points, other, 0.08);
  SparseCholesky cholesky;
  LinearSolveTimings timings;
  ASSERT_TRUE(cholesky.factorize(A1, timings, &cloud.first));
  ASSERT_TRUE(cholesky.factorize(A3, timings, &other));
  expect_solves(cholesky, A3);
  EXPECT_EQ(timings.carried_orderings, 1) << "the old positions were reused for other rows";
  EXPECT_EQ(cholesky.ordering().tags, other);
}

TEST(SparseCholesky, TagsSpreadFarBeyondTheRowsAreCarriedAsCompactOnes) {
  // The carry looks old positions up in a table over the tags' range, or by binary search where
  // the tags spread wider (a few active rows among many owners): the same tags scaled by 1000
  // and shifted negative give the compact tags' ordering, position for position.
  const Cloud cloud = make_cloud();
  std::vector<int> other;  // 380 rows again, 20 of them other points (as in the test above)
  for (int i = 0; i < 400; ++i)
    if (i % 20 != 11) other.push_back(i);
  const Eigen::SparseMatrix<double> A1 = cloud_matrix(cloud.points, cloud.first, 0.08);
  const Eigen::SparseMatrix<double> A3 = cloud_matrix(cloud.points, other, 0.08);
  std::vector<int> first_tags = cloud.first, other_tags = other;
  for (int& t : first_tags) t = 1000 * t - 150000;
  for (int& t : other_tags) t = 1000 * t - 150000;
  SparseCholesky compact, spread;
  LinearSolveTimings compact_timings, spread_timings;
  ASSERT_TRUE(compact.factorize(A1, compact_timings, &cloud.first));
  ASSERT_TRUE(compact.factorize(A3, compact_timings, &other));
  ASSERT_TRUE(spread.factorize(A1, spread_timings, &first_tags));
  ASSERT_TRUE(spread.factorize(A3, spread_timings, &other_tags));
  expect_solves(spread, A3);
  EXPECT_EQ(compact_timings.carried_orderings, 1);
  EXPECT_EQ(spread_timings.carried_orderings, 1);
  EXPECT_EQ(spread.ordering().inverse, compact.ordering().inverse);
  EXPECT_EQ(spread.ordering().tags, other_tags);
}

TEST(SparseCholesky, ARestoredOrderingFactorizesAsTheSolverItCameFrom) {
  const Cloud cloud = make_cloud();
  const Eigen::SparseMatrix<double> A1 = cloud_matrix(cloud.points, cloud.first, 0.08);
  const Eigen::SparseMatrix<double> A2 = cloud_matrix(cloud.points, cloud.second, 0.08);
  const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(A2.rows(), 1.0, 2.0);
  SparseCholesky original, restored, fresh;
  LinearSolveTimings timings, restored_timings, fresh_timings;
  ASSERT_TRUE(original.factorize(A1, timings, &cloud.first));
  restored.restore_ordering(original.ordering());
  ASSERT_TRUE(original.factorize(A2, timings, &cloud.second));
  ASSERT_TRUE(restored.factorize(A2, restored_timings, &cloud.second));
  ASSERT_TRUE(fresh.factorize(A2, fresh_timings, &cloud.second));
  EXPECT_EQ(restored_timings.carried_orderings, 1);
  EXPECT_EQ(restored.ordering().inverse, original.ordering().inverse);
  const Eigen::VectorXd x = original.solve(b), y = restored.solve(b);
  for (int i = 0; i < b.size(); ++i) EXPECT_EQ(x[i], y[i]) << i;
  // Without it the ordering is AMD's own: another permutation, another round-off.
  EXPECT_EQ(fresh_timings.orderings, 1);
  EXPECT_NE(fresh.ordering().inverse, original.ordering().inverse);
}

TEST(SparseCholesky, ARestoredSolverRepeatsTheAnalysisOfAnUnchangedPatternUncounted) {
  // A resume at a step whose first matrix has the last one's pattern: the saved solver reuses
  // its analysis, the restored one must analyse, and counts it as the saved solver did (none).
  const Cloud cloud = make_cloud();
  const Eigen::SparseMatrix<double> A = cloud_matrix(cloud.points, cloud.first, 0.08);
  Eigen::SparseMatrix<double> B = A;  // new values, same pattern
  B.diagonal() *= 1.5;
  SparseCholesky original, restored;
  LinearSolveTimings timings, restored_timings;
  ASSERT_TRUE(original.factorize(A, timings, &cloud.first));
  const CholeskyOrdering saved = original.ordering();
  EXPECT_TRUE(saved.consistent());
  EXPECT_NE(saved.pattern, 0u);
  restored.restore_ordering(saved);
  ASSERT_TRUE(original.factorize(B, timings, &cloud.first));
  ASSERT_TRUE(restored.factorize(B, restored_timings, &cloud.first));
  EXPECT_EQ(timings.analyses, 1);
  EXPECT_EQ(restored_timings.analyses, 0) << "the repeated analysis was counted";
  EXPECT_EQ(restored_timings.orderings + restored_timings.carried_orderings, 0);
  const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(B.rows(), 1.0, 2.0);
  const Eigen::VectorXd x = original.solve(b), y = restored.solve(b);
  for (int i = 0; i < b.size(); ++i) EXPECT_EQ(x[i], y[i]) << i;
  // Another pattern after a restore is a new analysis.
  SparseCholesky other;
  LinearSolveTimings other_timings;
  other.restore_ordering(saved);
  const Eigen::SparseMatrix<double> C = cloud_matrix(cloud.points, cloud.first, 0.09);
  ASSERT_TRUE(other.factorize(C, other_timings, &cloud.first));
  EXPECT_EQ(other_timings.analyses, 1);
  // A broken ordering is not consistent.
  CholeskyOrdering broken = saved;
  broken.inverse[0] = broken.inverse[1];
  EXPECT_FALSE(broken.consistent());
  // ... and is not taken: the next factorization orders afresh (and carries nothing).
  SparseCholesky refused;
  LinearSolveTimings refused_timings;
  refused.restore_ordering(broken);
  ASSERT_TRUE(refused.factorize(B, refused_timings, &cloud.first));
  EXPECT_EQ(refused_timings.orderings, 1);
  EXPECT_EQ(refused_timings.carried_orderings, 0);
  // An ordering without tags (a solver given none, the full solve) is consistent.
  CholeskyOrdering by_position = saved;
  by_position.tags.clear();
  EXPECT_TRUE(by_position.consistent());
}

TEST(SparseCholesky, WithoutTagsAChangeOfSizeOrdersAfresh) {
  const Cloud cloud = make_cloud();
  const Eigen::SparseMatrix<double> A1 = cloud_matrix(cloud.points, cloud.first, 0.08);
  const Eigen::SparseMatrix<double> A2 = cloud_matrix(cloud.points, cloud.second, 0.08);
  SparseCholesky cholesky;
  LinearSolveTimings timings;
  ASSERT_TRUE(cholesky.factorize(A1, timings));
  ASSERT_TRUE(cholesky.factorize(A2, timings));
  expect_solves(cholesky, A2);
  EXPECT_EQ(timings.orderings, 2);
  EXPECT_EQ(timings.carried_orderings, 0);
}

/// An SPD matrix on the points of an nx by ny by nz lattice: -1 between points closer than
/// `radius` lattice spacings, 1 + (neighbour count) on the diagonal. Like a 3D Schur system,
/// wide couplings in three dimensions make a factor whose columns are long (fl / nnz(L) large).
Eigen::SparseMatrix<double> lattice_matrix(int nx, int ny, int nz, double radius) {
  const int n = nx * ny * nz;
  const int reach = static_cast<int>(radius);
  std::vector<Eigen::Triplet<double>> entries;
  for (int a = 0; a < n; ++a) {
    const int x = a % nx, y = (a / nx) % ny, z = a / (nx * ny);
    double degree = 1;
    for (int dz = -reach; dz <= reach; ++dz)
      for (int dy = -reach; dy <= reach; ++dy)
        for (int dx = -reach; dx <= reach; ++dx) {
          const int u = x + dx, v = y + dy, w = z + dz;
          if ((dx == 0 && dy == 0 && dz == 0) || u < 0 || v < 0 || w < 0 || u >= nx ||
              v >= ny || w >= nz || dx * dx + dy * dy + dz * dz >= radius * radius)
            continue;
          entries.emplace_back(a, u + nx * (v + ny * w), -1.0);
          degree += 1;
        }
    entries.emplace_back(a, a, degree);
  }
  Eigen::SparseMatrix<double> A(n, n);
  A.setFromTriplets(entries.begin(), entries.end());
  return A;
}

TEST(SparseCholesky, ALongColumnedFactorIsOrderedByNestedDissectionAboveTheBound) {
  // AMD's factor of this lattice has fl / nnz(L) = 515: the default bound (1000, measured on
  // the 3D scaling state) keeps AMD, CHOLMOD's own (500) tries METIS, whose factor is cheaper.
  const Eigen::SparseMatrix<double> A = lattice_matrix(14, 14, 14, 2.5);
  SparseCholesky by_default;
  LinearSolveTimings default_timings;
  ASSERT_TRUE(by_default.factorize(A, default_timings));
  EXPECT_EQ(default_timings.nested_dissection_orderings, 0);

  SparseCholesky cholesky;
  cholesky.nested_dissection_above = 500;
  LinearSolveTimings timings;
  ASSERT_TRUE(cholesky.factorize(A, timings));
  expect_solves(cholesky, A);
  EXPECT_EQ(timings.orderings, 1);
  EXPECT_EQ(timings.nested_dissection_orderings, 1) << "METIS's factor takes fewer flops here";
  EXPECT_NE(cholesky.ordering().inverse, by_default.ordering().inverse);

  // METIS is seeded: a second solver orders and solves the same, bit for bit.
  SparseCholesky again;
  again.nested_dissection_above = 500;
  LinearSolveTimings again_timings;
  ASSERT_TRUE(again.factorize(A, again_timings));
  const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(A.rows(), 1.0, 2.0);
  EXPECT_EQ(again.ordering().inverse, cholesky.ordering().inverse);
  EXPECT_EQ(again.solve(b), cholesky.solve(b));
}

TEST(SparseCholesky, AnOrderingMetisLosesStaysAmds) {
  // A flat lattice (fl / nnz(L) = 181, nnz(L) = 5.1 nnz of the lower triangle): with the bound
  // at 0 METIS is tried, and its factor takes more flops than AMD's (67 against 61 Mflop), so
  // AMD's ordering, analysis and factor stay.
  const Eigen::SparseMatrix<double> A = lattice_matrix(24, 24, 4, 2.5);
  SparseCholesky amd;
  amd.nested_dissection_above = std::numeric_limits<double>::infinity();
  SparseCholesky tried;
  tried.nested_dissection_above = 0;
  LinearSolveTimings amd_timings, tried_timings;
  ASSERT_TRUE(amd.factorize(A, amd_timings));
  ASSERT_TRUE(tried.factorize(A, tried_timings));
  expect_solves(tried, A);
  EXPECT_EQ(tried_timings.orderings, 1);
  EXPECT_EQ(tried_timings.nested_dissection_orderings, 0);
  EXPECT_EQ(tried.ordering().inverse, amd.ordering().inverse);
  const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(A.rows(), 1.0, 2.0);
  EXPECT_EQ(tried.solve(b), amd.solve(b));
}

TEST(SparseCholesky, ASmall2DFactorKeepsAmd) {
  const Cloud cloud = make_cloud();
  const Eigen::SparseMatrix<double> A = cloud_matrix(cloud.points, cloud.second, 0.08);
  SparseCholesky cholesky;
  LinearSolveTimings timings;
  ASSERT_TRUE(cholesky.factorize(A, timings));
  expect_solves(cholesky, A);
  EXPECT_EQ(timings.orderings, 1);
  EXPECT_EQ(timings.nested_dissection_orderings, 0);
}

}  // namespace
}  // namespace ipsph
