// Tests of sph/neighbor_search.hpp: the cell grid against the brute-force definition on random
// and degenerate point sets, on the dense and the sorted (sparse) cell index, independence
// of the thread count, and the Morton (Z-order) reordering.

#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <stdexcept>
#include <vector>

#include "sph/neighbor_search.hpp"
#include "tests/tank_world.hpp"

namespace ipsph {
namespace {

template <int Dim>
Points<Dim> random_points(int n, double lo, double hi, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uniform(lo, hi);
  Points<Dim> x(Dim, n);
  for (int i = 0; i < n; ++i)
    for (int d = 0; d < Dim; ++d) x(d, i) = uniform(rng);
  return x;
}

using testing_support::lattice;

void expect_same_lists(const NeighborList& got, const NeighborList& expected) {
  ASSERT_EQ(got.size(), expected.size());
  ASSERT_EQ(got.offset, expected.offset);
  EXPECT_EQ(got.index, expected.index);
}

/// Grid query against brute force; returns the total neighbour count (so that callers can
/// check that the case is not trivially empty).
template <int Dim>
long check_against_brute_force(const Points<Dim>& queries, const Points<Dim>& sources,
                               double radius, bool exclude_self) {
  CellGrid<Dim> grid;
  grid.build(sources, radius);
  const NeighborList got = grid.query(queries, exclude_self);
  const NeighborList expected = brute_force_neighbors<Dim>(queries, sources, radius, exclude_self);
  expect_same_lists(got, expected);
  return static_cast<long>(expected.index.size());
}

template <int Dim>
void check_random_sets() {
  // About 20 (2D) and 30 (3D) neighbours per point.
  const double radius = Dim == 2 ? 0.056 : 0.15;
  const Points<Dim> x = random_points<Dim>(2000, 0.0, 1.0, 3);
  const long with_self = check_against_brute_force<Dim>(x, x, radius, false);
  const long without_self = check_against_brute_force<Dim>(x, x, radius, true);
  EXPECT_EQ(with_self - without_self, 2000);
  EXPECT_GT(without_self, 2000L * 10);
  // Queries from another set, some outside the sources' bounding box (and far outside).
  Points<Dim> q = random_points<Dim>(500, -0.2, 1.2, 5);
  q.col(0).setConstant(-50.0);
  q.col(1).setConstant(1e6);
  EXPECT_GT(check_against_brute_force<Dim>(q, x, radius, false), 500L * 5);
  // for_each_near reports exactly the sources within the radius.
  CellGrid<Dim> grid;
  grid.build(x, radius);
  for (int i = 2; i < 50; ++i) {
    std::vector<int> near;
    grid.for_each_near(q.col(i), [&](int j) { near.push_back(j); });
    std::sort(near.begin(), near.end());
    std::vector<int> expected;
    for (int j = 0; j < x.cols(); ++j)
      if ((x.col(j) - q.col(i)).norm() < radius) expected.push_back(j);
    EXPECT_EQ(near, expected);
  }
}

TEST(NeighborSearch, RandomSetMatchesBruteForce2D) { check_random_sets<2>(); }
TEST(NeighborSearch, RandomSetMatchesBruteForce3D) { check_random_sets<3>(); }

TEST(NeighborSearch, EmptyAndSingleParticle) {
  const Points<2> none(2, 0);
  const Points<2> one = Points<2>::Constant(2, 1, 0.3);
  CellGrid<2> grid;
  grid.build(none, 0.1);
  const NeighborList empty_sources = grid.query(one, false);
  ASSERT_EQ(empty_sources.size(), 1);
  EXPECT_EQ(empty_sources.count(0), 0);
  int calls = 0;
  grid.for_each_near(Vec<2>::Zero(), [&](int) { ++calls; });
  EXPECT_EQ(calls, 0);
  EXPECT_EQ(grid.query(none, true).size(), 0);

  grid.build(one, 0.1);
  EXPECT_EQ(grid.query(none, false).size(), 0);
  const NeighborList itself = grid.query(one, false);
  ASSERT_EQ(itself.count(0), 1);
  EXPECT_EQ(itself.index[0], 0);
  EXPECT_EQ(grid.query(one, true).count(0), 0);
  check_against_brute_force<2>(random_points<2>(100, 0.1, 0.5, 1), one, 0.1, false);
  check_against_brute_force<3>(random_points<3>(100, 0.1, 0.5, 1), Points<3>::Constant(3, 1, 0.3),
                               0.1, false);
}

TEST(NeighborSearch, IdenticalPointsAndOneCell) {
  // 50 copies of one point: everyone neighbours everyone (distance 0 < radius).
  const Points<3> same = Points<3>::Constant(3, 50, 0.7);
  EXPECT_EQ(check_against_brute_force<3>(same, same, 0.1, true), 50L * 49);
  // 200 points in a box of side radius / 2, so all in one or a few cells and all pairs
  // closer than the radius (the diagonal is 0.87 radius in 3D).
  const Points<3> cluster = random_points<3>(200, 1.0, 1.05, 9);
  EXPECT_EQ(check_against_brute_force<3>(cluster, cluster, 0.1, true), 200L * 199);
  const Points<2> cluster2 = random_points<2>(200, 1.0, 1.05, 9);
  EXPECT_EQ(check_against_brute_force<2>(cluster2, cluster2, 0.1, true), 200L * 199);
}

template <int Dim>
void check_points_on_cell_faces() {
  // Lattice spacing = radius, exactly representable (0.25): every point lies on a cell face
  // and its nearest neighbours are at exactly the radius, which the strict < excludes.
  const Points<Dim> exact = lattice<Dim>(8, 0.25, 0.0);
  EXPECT_EQ(check_against_brute_force<Dim>(exact, exact, 0.25, true), 0);
  // Spacing radius / 2: faces again, neighbours at s and s sqrt(2) (and not 2 s = radius).
  const Points<Dim> half = lattice<Dim>(9, 0.125, 0.0);
  const long pairs = check_against_brute_force<Dim>(half, half, 0.25, true);
  EXPECT_GT(pairs, 0);
  const Points<Dim> mid = Points<Dim>::Constant(Dim, 1, 0.5);  // an interior node
  EXPECT_EQ(brute_force_neighbors<Dim>(mid, half, 0.25, false).index.size(), Dim == 2 ? 9u : 27u);
  // Spacings that are not representable (0.1 and 0.1 / 2 from an origin 0.3), where the
  // rounding of x / radius decides the cell of a point on a face.
  const Points<Dim> inexact = lattice<Dim>(10, 0.1, 0.3);
  check_against_brute_force<Dim>(inexact, inexact, 0.1, true);
  const Points<Dim> inexact_half = lattice<Dim>(15, 0.05, 0.3);
  EXPECT_GT(check_against_brute_force<Dim>(inexact_half, inexact_half, 0.1, true), 0);
}

TEST(NeighborSearch, PointsOnCellFaces2D) { check_points_on_cell_faces<2>(); }
TEST(NeighborSearch, PointsOnCellFaces3D) { check_points_on_cell_faces<3>(); }

// DISABLED: fails with sph/neighbor_search.hpp as written (reported with a patch). Two
// sources on a vertical line at y0 + 5 s and y0 + 6 s, with the radius = s: their distance
// rounds to s (1 - 4e-16) < s, so the brute force counts them, but (y - y0) / s rounds to
// 4.9999999999999991 and 6, cells 4 and 6, and the query of one never visits the other's
// cell. for_each_near must reach a little beyond one cell each way. Enable with the fix.
TEST(NeighborSearch, PairAtTheRadiusTwoRoundedCellsApart) {
  const double s = 0.1799626913523836, x0 = 0.17831229995317277, y0 = 0.7 * x0;
  Points<2> x(2, 3);
  x.col(0) = Vec<2>(x0, y0);
  x.col(1) = Vec<2>(x0, y0 + 5 * s);
  x.col(2) = Vec<2>(x0, y0 + 6 * s);
  ASSERT_LT((x.col(2) - x.col(1)).squaredNorm(), s * s);
  EXPECT_EQ(check_against_brute_force<2>(x, x, s, true), 2);
}

template <int Dim>
void check_sparse_bounding_box() {
  // Two clusters 1e4 apart with a radius of 0.05: 2e5 cells per axis, far more cells than
  // points, so the grid takes the sorted (non-dense) index.
  Points<Dim> x = random_points<Dim>(2000, 0.0, 0.5, 21);
  for (int i = 1000; i < 2000; ++i) x.col(i).array() += 1e4;
  const long pairs = check_against_brute_force<Dim>(x, x, 0.05, true);
  EXPECT_GT(pairs, 2000);
  Points<Dim> q = random_points<Dim>(300, -0.1, 0.6, 22);
  for (int i = 150; i < 300; ++i) q.col(i).array() += 1e4;
  check_against_brute_force<Dim>(q, x, 0.05, false);
}

TEST(NeighborSearch, HugeSparseBoundingBox2D) { check_sparse_bounding_box<2>(); }
TEST(NeighborSearch, HugeSparseBoundingBox3D) { check_sparse_bounding_box<3>(); }

TEST(NeighborSearch, RejectsBadInput) {
  CellGrid<3> grid;
  const Points<3> x = random_points<3>(10, 0.0, 1.0, 1);
  EXPECT_THROW(grid.build(x, 0.0), std::invalid_argument);
  EXPECT_THROW(grid.build(x, -1.0), std::invalid_argument);
  Points<3> bad = x;
  bad(1, 4) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(grid.build(bad, 0.1), std::runtime_error);
  // A cloud whose cell count overflows the 64-bit cell key is refused, not wrapped around.
  Points<3> wide = x;
  wide.col(9).setConstant(1e7);
  EXPECT_THROW(grid.build(wide, 1e-3), std::runtime_error);
}

/// Restores the OpenMP thread count on scope exit.
struct ThreadCountGuard {
  int saved = omp_get_max_threads();
  ~ThreadCountGuard() { omp_set_num_threads(saved); }
};

template <int Dim>
void check_thread_independence() {
  ThreadCountGuard guard;
  const double radius = Dim == 2 ? 0.056 : 0.15;
  const Points<Dim> x = random_points<Dim>(2000, 0.0, 1.0, 31);
  NeighborList lists[2];
  for (int threads : {1, 2}) {
    omp_set_num_threads(threads);
    CellGrid<Dim> grid;
    grid.build(x, radius);
    lists[threads - 1] = grid.query(x, true);
  }
  expect_same_lists(lists[1], lists[0]);
  EXPECT_GT(lists[0].index.size(), 2000u * 10);
}

TEST(NeighborSearch, SameResultWithOneAndTwoThreads2D) { check_thread_independence<2>(); }
TEST(NeighborSearch, SameResultWithOneAndTwoThreads3D) { check_thread_independence<3>(); }

bool is_permutation_of_iota(std::vector<int> perm, int n) {
  if (static_cast<int>(perm.size()) != n) return false;
  std::sort(perm.begin(), perm.end());
  for (int i = 0; i < n; ++i)
    if (perm[i] != i) return false;
  return true;
}

template <int Dim>
void check_morton_locality() {
  // 2000 random points, about 8 (2D, cells of 1/16) and 4 (3D, cells of 1/8) per cell.
  const double cell = Dim == 2 ? 1.0 / 16 : 1.0 / 8;
  const int n = 2000;
  const Points<Dim> x = random_points<Dim>(n, 0.0, 1.0, 41);
  const std::vector<int> perm = morton_order<Dim>(x, cell);
  ASSERT_TRUE(is_permutation_of_iota(perm, n));
  // Consecutive points of the curve are mostly within 2 cells of each other (per axis);
  // the Z curve jumps only where it crosses into the next quadrant of some level. In the
  // input (random) order almost no consecutive pair is that close.
  auto close_fraction = [&](const std::vector<int>& order) {
    int close = 0;
    for (int k = 1; k < n; ++k) {
      const Vec<Dim> gap = x.col(order[k]) - x.col(order[k - 1]);
      close += gap.cwiseAbs().maxCoeff() <= 2 * cell;
    }
    return static_cast<double>(close) / (n - 1);
  };
  std::vector<int> identity(n);
  std::iota(identity.begin(), identity.end(), 0);
  const double morton = close_fraction(perm), random = close_fraction(identity);
  // Measured: 0.984 (2D and 3D) against 0.05 and 0.08 in the input order.
  EXPECT_GT(morton, 0.9) << "random order: " << random;
  EXPECT_LT(random, 0.3);
}

TEST(MortonOrder, PermutationWithLocality2D) { check_morton_locality<2>(); }
TEST(MortonOrder, PermutationWithLocality3D) { check_morton_locality<3>(); }

TEST(MortonOrder, ZCurveOnALattice) {
  // Cell centres of a 4 x 4 lattice, listed row by row: the Z curve visits the 2 x 2 quadrant
  // blocks in turn, x being the fastest bit: (0,0) (1,0) (0,1) (1,1) (2,0) (3,0) (2,1) ...
  Points<2> x(2, 16);
  for (int i = 0; i < 16; ++i) x.col(i) = Vec<2>((i % 4) + 0.5, (i / 4) + 0.5);
  const std::vector<int> perm = morton_order<2>(x, 1.0);
  const std::vector<int> expected = {0, 1, 4, 5, 2, 3, 6, 7, 8, 9, 12, 13, 10, 11, 14, 15};
  EXPECT_EQ(perm, expected);
  // Points in one cell keep their order (stable), and an empty set gives an empty order.
  const std::vector<int> one_cell = morton_order<3>(Points<3>::Constant(3, 5, 2.0), 1.0);
  EXPECT_EQ(one_cell, (std::vector<int>{0, 1, 2, 3, 4}));
  EXPECT_TRUE(morton_order<2>(Points<2>(2, 0), 1.0).empty());
}

}  // namespace
}  // namespace ipsph
