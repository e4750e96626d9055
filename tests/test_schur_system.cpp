// The Schur system formed directly from the rows (optim/schur_system.hpp):
//  (a) S equals W_a^{-1} + R_a B^{-1} R_a^T of the generic sparse products (to round-off),
//      at the potential's block sizes (2, 3) and at the others (1, 4, partial node blocks);
//  (b) fixed rows (every particle's row carried, the inactive ones with weight 0) give bitwise
//      the values of a freshly formed S on the fresh pattern's entries and identity rows
//      whose couplings are exact zeros for the others; the step and the multipliers agree,
//      those of the identity rows exactly 0; S's structure does not depend on the weights (a
//      row entering or leaving the active set keeps the pattern);
//  (c) refilling the values on an unchanged structure reuses the pattern (and the Cholesky's
//      symbolic analysis) and gives bitwise what a fresh formation gives.

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <random>
#include <string>
#include <vector>

#include "energy/incremental_potential.hpp"
#include "optim/linear_solver.hpp"
#include "optim/schur_system.hpp"
#include "tests/tank_world.hpp"

namespace ipsph {
namespace {

/// S is stored as its lower triangle, each column sorted with its diagonal first.
void expect_lower_triangle(const Eigen::SparseMatrix<double>& S) {
  for (int l = 0; l < S.cols(); ++l) {
    const int first = S.outerIndexPtr()[l], end = S.outerIndexPtr()[l + 1];
    ASSERT_LT(first, end) << "column " << l << " has no diagonal";
    EXPECT_EQ(S.innerIndexPtr()[first], l) << "column " << l << " does not start at its diagonal";
    for (int p = first + 1; p < end; ++p) EXPECT_GT(S.innerIndexPtr()[p], S.innerIndexPtr()[p - 1]);
  }
}

/// Entry (k, l) of the symmetric S stored as its lower triangle.
double lower_entry(const Eigen::SparseMatrix<double>& S, int k, int l) {
  return S.coeff(std::max(k, l), std::min(k, l));
}

template <class T>
class Schur : public testing_support::SingleThreadTest {};
TYPED_TEST_SUITE(Schur, testing_support::Dimensions, testing_support::DimensionName);

/// A compressed, jittered block in a tank corner: most rows active, the free-surface ones not.
template <int Dim>
struct SchurCase {
  World<Dim> world;
  Points<Dim> x;
  StructuredHessian fresh;  // the energy's rows: active particles, then active samples
  Eigen::VectorXd rhs;

  SchurCase() : world(testing_support::tank_world<Dim>(0.01, 8, 1e6)) {
    const std::vector<int> counts = Dim == 2 ? std::vector<int>{6, 5} : std::vector<int>{4, 3, 3};
    int n = 1;
    for (int c : counts) n *= c;
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> u(-0.08, 0.08);
    x.resize(Dim, n);
    for (int k = 0; k < n; ++k)
      for (int d = 0, rest = k; d < Dim; rest /= counts[d], ++d)
        x(d, k) = 0.01 * std::max(0.3, 0.95 * (rest % counts[d] + 0.5) + u(rng));
    world.fluid.position = x;
    world.fluid.velocity = Points<Dim>::Zero(Dim, n);
    PotentialSettings settings;
    settings.bulk.bulk_modulus = 1e6;
    IncrementalPotential<Dim> potential(world, settings);
    potential.begin_step(x, world.fluid.velocity, 0.005, 0.005);
    potential.hessian(x, fresh);
    Eigen::VectorXd g;
    potential.gradient(x, g);
    rhs = -g;
    state = std::make_unique<ParticleState<Dim>>(world);
    state->update(x);
  }
  std::unique_ptr<ParticleState<Dim>> state;

  /// The same Hessian with a row for every particle (weight 0 where the energy has none) and
  /// the same sample rows; padded_of[k]: the padded index of fresh row k.
  StructuredHessian padded(std::vector<int>& padded_of) const {
    std::vector<int> particles(x.cols()), samples;
    for (int i = 0; i < x.cols(); ++i) particles[i] = i;
    std::vector<double> weight(x.cols(), 0.0), sample_weight;
    padded_of.clear();
    for (size_t k = 0; k < fresh.row_owner.size(); ++k) {
      const int owner = fresh.row_owner[k];
      if (owner >= 0) {
        weight[owner] = fresh.weights[k];
        padded_of.push_back(owner);
      } else {
        samples.push_back(-1 - owner);
        sample_weight.push_back(fresh.weights[k]);
        padded_of.push_back(static_cast<int>(x.cols() + samples.size() - 1));
      }
    }
    StructuredHessian h = fresh;
    h.rows = BulkEnergy<Dim>::volume_ratio_rows(*state, particles, samples);
    h.weights.resize(h.rows.rows());
    for (int i = 0; i < x.cols(); ++i) h.weights[i] = weight[i];
    for (size_t b = 0; b < samples.size(); ++b) h.weights[x.cols() + b] = sample_weight[b];
    return h;
  }
};

TYPED_TEST(Schur, MatchesTheSparseProducts) {
  constexpr int Dim = TypeParam::value;
  const SchurCase<Dim> c;
  const StructuredHessian& h = c.fresh;
  ASSERT_GT(h.rows.rows(), 5);
  SchurSystem system;
  form_schur_system(h, system);
  ASSERT_EQ(system.size(), h.rows.rows());
  EXPECT_TRUE(system.pattern.whole_blocks) << "the potential's rows hold whole node blocks";
  // The reference: generic products on dense copies.
  Eigen::MatrixXd Binv = Eigen::MatrixXd::Zero(h.size(), h.size());
  for (int i = 0; i < h.nodes(); ++i)
    Binv.block<Dim, Dim>(Dim * i, Dim * i) =
        Eigen::Matrix<double, Dim, Dim>(h.block<Dim>(i)).inverse();
  const Eigen::MatrixXd R = Eigen::MatrixXd(h.rows);
  Eigen::MatrixXd S = R * Binv * R.transpose();
  S.diagonal() += h.weights.cwiseInverse();
  expect_lower_triangle(system.S);
  const Eigen::MatrixXd formed = Eigen::MatrixXd(whole_schur_matrix(system));
  EXPECT_LT((formed - S).lpNorm<Eigen::Infinity>(), 1e-13 * S.lpNorm<Eigen::Infinity>());
  EXPECT_LT((Eigen::MatrixXd(system.RB) - R * Binv).lpNorm<Eigen::Infinity>(),
            1e-13 * (R * Binv).lpNorm<Eigen::Infinity>());
}

TYPED_TEST(Schur, StepFixedPatternGivesTheFreshValues) {
  constexpr int Dim = TypeParam::value;
  const SchurCase<Dim> c;
  std::vector<int> padded_of;
  const StructuredHessian padded = c.padded(padded_of);
  const int m = static_cast<int>(c.fresh.rows.rows());
  const int mp = static_cast<int>(padded.rows.rows());
  ASSERT_GT(mp, m) << "the case needs inactive particles";
  SchurSystem fresh, fixed;
  form_schur_system(c.fresh, fresh);
  form_schur_system(padded, fixed);
  ASSERT_EQ(fixed.size(), mp);
  std::vector<int> fresh_of(mp, -1);
  for (int k = 0; k < m; ++k) fresh_of[padded_of[k]] = k;
  for (int l = 0; l < mp; ++l)
    for (Eigen::SparseMatrix<double>::InnerIterator it(fixed.S, l); it; ++it) {
      const int k = static_cast<int>(it.row());
      if (fresh_of[k] >= 0 && fresh_of[l] >= 0) {
        EXPECT_EQ(it.value(), lower_entry(fresh.S, fresh_of[k], fresh_of[l])) << k << " " << l;
      } else {
        EXPECT_EQ(it.value(), k == l ? 1.0 : 0.0) << "an identity row's couplings are zeros";
      }
    }
  EXPECT_GT(fixed.S.nonZeros(), fresh.S.nonZeros() + (mp - m)) << "the zero couplings are kept";
  // Every entry of the fresh S is in the fixed pattern.
  for (int l = 0; l < m; ++l)
    for (Eigen::SparseMatrix<double>::InnerIterator it(fresh.S, l); it; ++it)
      EXPECT_EQ(lower_entry(fixed.S, padded_of[it.row()], padded_of[l]), it.value());

  // The steps agree; the identity rows' multipliers are exactly 0.
  SchurCholeskyStep a, b;
  LinearSolveTimings timings;
  Eigen::VectorXd lambda_fresh, lambda_fixed;
  const Eigen::VectorXd p_fresh = a.solve(c.fresh, c.rhs, &lambda_fresh, timings);
  const Eigen::VectorXd p_fixed = b.solve(padded, c.rhs, &lambda_fixed, timings);
  EXPECT_LT((p_fresh - p_fixed).lpNorm<Eigen::Infinity>(),
            1e-12 * p_fresh.lpNorm<Eigen::Infinity>());
  for (int k = 0; k < mp; ++k) {
    if (fresh_of[k] < 0)
      EXPECT_EQ(lambda_fixed[k], 0.0);
    else
      EXPECT_NEAR(lambda_fixed[k], lambda_fresh[fresh_of[k]],
                  1e-12 * lambda_fresh.lpNorm<Eigen::Infinity>());
  }
}

TYPED_TEST(Schur, TheStructureDoesNotDependOnTheWeights) {
  constexpr int Dim = TypeParam::value;
  const SchurCase<Dim> c;
  std::vector<int> padded_of;
  const StructuredHessian padded = c.padded(padded_of);
  // Rows swap roles: every other active row leaves, every inactive one enters.
  StructuredHessian swapped = padded;
  int entered = 0, left = 0;
  for (int k = 0; k < swapped.weights.size(); ++k) {
    if (swapped.weights[k] == 0) swapped.weights[k] = 1e-3 * (1 + k), ++entered;
    else if (k % 2 == 0) swapped.weights[k] = 0, ++left;
  }
  ASSERT_GT(entered, 0);
  ASSERT_GT(left, 0);
  SchurSystem kept, fresh;
  form_schur_system(padded, kept);
  form_schur_system(swapped, kept);
  form_schur_system(swapped, fresh);
  EXPECT_EQ(kept.pattern_builds, 1) << "a change of weights rebuilt the pattern";
  ASSERT_EQ(kept.S.nonZeros(), fresh.S.nonZeros());
  for (long p = 0; p < fresh.S.nonZeros(); ++p) {
    EXPECT_EQ(kept.S.innerIndexPtr()[p], fresh.S.innerIndexPtr()[p]);
    EXPECT_EQ(kept.S.valuePtr()[p], fresh.S.valuePtr()[p]) << p;
  }
}

/// The potential's Hessian at x with the rows' pattern on (pattern_skin > 0) or off.
template <int Dim>
struct PatternedPotential {
  IncrementalPotential<Dim> potential;
  PatternedPotential(const World<Dim>& world, const Points<Dim>& x, double skin,
                     HessianMode mode = HessianMode::gauss_newton)
      : potential(world, [&] {
          PotentialSettings settings;
          settings.hessian_mode = mode;
          settings.bulk.bulk_modulus = 1e6;
          settings.bulk.pattern_skin = skin;
          settings.bulk.pattern_margin = 0.01;
          return settings;
        }()) {
    potential.begin_step(x, Points<Dim>::Zero(Dim, x.cols()), 0.005, 0.005);
  }
  StructuredHessian hessian(const Points<Dim>& x) {
    StructuredHessian h;
    potential.hessian(x, h);
    return h;
  }
};

/// |H_a - H_b|_inf <= 1e-14 |H_b|_inf for the assembled Hessians.
void expect_same_matrix(const StructuredHessian& a, const StructuredHessian& b, const std::string& what) {
  const Eigen::MatrixXd A = Eigen::MatrixXd(assemble_hessian(a)), B = Eigen::MatrixXd(assemble_hessian(b));
  EXPECT_LT((A - B).lpNorm<Eigen::Infinity>(), 1e-14 * B.lpNorm<Eigen::Infinity>()) << what;
}

/// The rows' structure of two Hessians (their R's outer and inner indices) is the same.
bool same_structure(const StructuredHessian& a, const StructuredHessian& b) {
  return a.rows.rows() == b.rows.rows() && a.rows.nonZeros() == b.rows.nonZeros() &&
         std::equal(a.rows.outerIndexPtr(), a.rows.outerIndexPtr() + a.rows.rows() + 1, b.rows.outerIndexPtr()) &&
         std::equal(a.rows.innerIndexPtr(), a.rows.innerIndexPtr() + a.rows.nonZeros(), b.rows.innerIndexPtr());
}

TYPED_TEST(Schur, TheBulkRowsKeepTheirStructureWithinAStep) {
  constexpr int Dim = TypeParam::value;
  const SchurCase<Dim> c;
  PatternedPotential<Dim> patterned(c.world, c.x, 0.1), plain(c.world, c.x, 0.0);
  // Moves within the pattern's skin: pairs and rows change, the patterned structure does not.
  std::mt19937 rng(5);
  std::normal_distribution<double> jitter(0.0, 0.002 * c.world.support_radius());
  Points<Dim> y = c.x;
  StructuredHessian first = patterned.hessian(y), plain_first = plain.hessian(y);
  int plain_changes = 0;
  for (int move = 0; move < 4; ++move) {
    for (int k = 0; k < y.size(); ++k) y.data()[k] += jitter(rng);
    const StructuredHessian h = patterned.hessian(y), reference = plain.hessian(y);
    EXPECT_TRUE(same_structure(h, first)) << "move " << move;
    plain_changes += !same_structure(reference, plain_first);
    plain_first = reference;
    // The same matrix: the pattern's extra entries and rows are zeros.
    expect_same_matrix(h, reference, "move " + std::to_string(move));
    EXPECT_GE(h.rows.rows(), reference.rows.rows());
  }
  EXPECT_GT(plain_changes, 0) << "the moves changed no pair or row: the case tests nothing";
  EXPECT_EQ(patterned.potential.bulk().pattern_growths(), 1);
  // A move beyond the skin grows the pattern, which still gives the same matrix.
  for (int k = 0; k < y.size(); ++k) y.data()[k] += 100 * jitter(rng);
  const StructuredHessian h = patterned.hessian(y), reference = plain.hessian(y);
  EXPECT_EQ(patterned.potential.bulk().pattern_growths(), 2);
  expect_same_matrix(h, reference, "after the pattern grew");
  // The models with pair blocks (the full path's) on the pattern: the same matrix too.
  for (HessianMode mode : {HessianMode::projected, HessianMode::lumped}) {
    PatternedPotential<Dim> patterned_mode(c.world, y, 0.1, mode), plain_mode(c.world, y, 0.0, mode);
    expect_same_matrix(patterned_mode.hessian(y), plain_mode.hessian(y), "pair-block model");
  }
  // A new step starts a new pattern.
  patterned.potential.begin_step(y, Points<Dim>::Zero(Dim, y.cols()), 0.005, 0.005);
  patterned.hessian(y);
  EXPECT_EQ(patterned.potential.bulk().pattern_growths(), 3);
}

TYPED_TEST(Schur, RefillReusesThePattern) {
  constexpr int Dim = TypeParam::value;
  const SchurCase<Dim> c;
  StructuredHessian changed = c.fresh;  // new values, same structure
  changed.rows.coeffs() *= 1.5;
  changed.weights *= 0.7;
  changed.blocks *= 1.2;
  SchurSystem reused, fresh;
  form_schur_system(c.fresh, reused);
  form_schur_system(changed, reused);
  form_schur_system(changed, fresh);
  EXPECT_EQ(reused.pattern_builds, 1);
  ASSERT_EQ(reused.S.nonZeros(), fresh.S.nonZeros());
  for (long p = 0; p < fresh.S.nonZeros(); ++p)
    EXPECT_EQ(reused.S.valuePtr()[p], fresh.S.valuePtr()[p]);

  SchurCholeskyStep step;
  LinearSolveTimings timings;
  step.solve(c.fresh, c.rhs, nullptr, timings);
  step.solve(changed, c.rhs, nullptr, timings);
  EXPECT_EQ(timings.factorizations, 2);
  EXPECT_EQ(timings.analyses, 1);
}

/// Random SPD node blocks (a a^T + I, entries of a uniform in [-1, 1]) for h's nodes.
void random_spd_blocks(StructuredHessian& h, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int size = h.block_size;
  for (int i = 0; i < h.nodes(); ++i) {
    const Eigen::MatrixXd a = Eigen::MatrixXd::NullaryExpr(size, size, [&] { return u(rng); });
    h.blocks.middleCols(size * i, size) = a * a.transpose() + Eigen::MatrixXd::Identity(size, size);
  }
}

// Every path of the formation: the block sizes the IP potential does not use take the run-time
// path (block size 1, and 4 with its general block inverse) and the general fill; 2 and 3 the
// fixed-size one, where rows with whole node blocks (as the potential's) take the direct fill
// and rows that touch only some components of a node (a node's block in R not always full) the
// general one.
TEST(SchurBlockSizes, MatchTheSparseProductsAtAnyBlockSize) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int size : {1, 2, 3, 4})
  for (bool whole : {false, true}) {
    SCOPED_TRACE("block size " + std::to_string(size) + (whole ? ", whole blocks" : ", partial blocks"));
    const int nodes = 30, n = size * nodes, m = 12;
    StructuredHessian h;
    h.reset(size, nodes);
    random_spd_blocks(h, rng);
    std::vector<Eigen::Triplet<double>> entries;
    for (int k = 0; k < m; ++k)
      for (int i = 0; i < nodes; ++i) {
        const bool node_in = whole && u(rng) > 0.4;
        for (int d = 0; d < size; ++d)
          if (whole ? node_in : u(rng) > 0.6) entries.emplace_back(k, size * i + d, u(rng));
      }
    Eigen::SparseMatrix<double, Eigen::RowMajor> R(m, n);
    R.setFromTriplets(entries.begin(), entries.end());
    h.rows = R;
    h.weights = Eigen::VectorXd::NullaryExpr(m, [&] { return 2.0 + u(rng); });
    SchurSystem system;
    form_schur_system(h, system);
    EXPECT_EQ(system.pattern.whole_blocks, whole || size == 1);
    Eigen::MatrixXd Binv = Eigen::MatrixXd::Zero(n, n);
    for (int i = 0; i < nodes; ++i)
      Binv.block(size * i, size * i, size, size) = h.blocks.middleCols(size * i, size).inverse();
    const Eigen::MatrixXd dense = Eigen::MatrixXd(R);
    Eigen::MatrixXd S = dense * Binv * dense.transpose();
    S.diagonal() += h.weights.cwiseInverse();
    expect_lower_triangle(system.S);
    const Eigen::MatrixXd formed = Eigen::MatrixXd(whole_schur_matrix(system));
    EXPECT_LT((formed - S).lpNorm<Eigen::Infinity>(), 1e-13 * S.lpNorm<Eigen::Infinity>());
  }
}

// The direct fill (whole node blocks) is the general one, bit for bit: the same rows, once alone
// (direct) and once with one more row holding a partial block (which sends every row down the
// general fill), give the same entries of S and of R B^-1 on the rows they share.
TEST(SchurBlockSizes, TheDirectFillIsTheGeneralOneBitForBit) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int size : {2, 3}) {
    SCOPED_TRACE("block size " + std::to_string(size));
    const int nodes = 40, n = size * nodes, m = 15;
    StructuredHessian whole, partial;
    whole.reset(size, nodes);
    random_spd_blocks(whole, rng);
    partial = whole;
    std::vector<Eigen::Triplet<double>> entries;
    for (int k = 0; k < m; ++k)
      for (int i = 0; i < nodes; ++i)
        if (u(rng) > 0.3)
          for (int d = 0; d < size; ++d) entries.emplace_back(k, size * i + d, u(rng));
    Eigen::SparseMatrix<double, Eigen::RowMajor> R(m, n), Rp(m + 1, n);
    R.setFromTriplets(entries.begin(), entries.end());
    entries.emplace_back(m, size * 7, 0.5);  // the extra row: one component of node 7 only
    Rp.setFromTriplets(entries.begin(), entries.end());
    whole.rows = R;
    partial.rows = Rp;
    whole.weights = Eigen::VectorXd::NullaryExpr(m, [&] { return 2.0 + u(rng); });
    whole.weights[3] = 0;  // a row of weight 0 too
    partial.weights.resize(m + 1);
    partial.weights << whole.weights, 1.5;
    SchurSystem direct, general;
    form_schur_system(whole, direct);
    form_schur_system(partial, general);
    ASSERT_TRUE(direct.pattern.whole_blocks);
    ASSERT_FALSE(general.pattern.whole_blocks);
    int compared = 0;
    for (int l = 0; l < m; ++l)
      for (Eigen::SparseMatrix<double>::InnerIterator it(direct.S, l); it; ++it, ++compared)
        EXPECT_EQ(it.value(), lower_entry(general.S, static_cast<int>(it.row()), l)) << it.row() << " " << l;
    EXPECT_GT(compared, 3 * m);
    const Eigen::MatrixXd rb = Eigen::MatrixXd(direct.RB), rb_general = Eigen::MatrixXd(general.RB);
    EXPECT_EQ(rb, rb_general.topRows(m));
  }
}

}  // namespace
}  // namespace ipsph
