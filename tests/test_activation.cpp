// Rows switched on along a Newton step (optim/row_activation.hpp, BulkEnergy::activations):
//  (a) the Woodbury step on the kept factorization is the solution of the switched-on system,
//      on the Schur and the full paths, rows of weight 0 (the pattern's) and of model weight;
//      and so is the pcg path's step solved afresh (PcgStep::solve_switched), to CG's tolerance;
//  (b) the bulk energy names exactly the free rows (J >= 1) that the step compresses past the
//      threshold, to first order (checked against the densities at x + t p);
//  (c) on a state whose plain Newton step compresses free particles, the switched-on step
//      leaves none but the rows it switched on compressed past the threshold (to first order),
//      those rows push and never pull (on the pcg path: by at most their weight times CG's
//      row error), and the step descends; cut one round short of the set repeating, the
//      plain step is kept; on the direct and the pcg paths;
//  (d) the pcg path's pattern, its rows only (BulkSettings::pattern_rows), gives the matrix of
//      the whole pattern without the whole pattern's pairs beyond r_s.

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "energy/incremental_potential.hpp"
#include "optim/linear_solver.hpp"
#include "optim/row_activation.hpp"
#include "tests/tank_world.hpp"

namespace ipsph {
namespace {

using testing_support::as_points;
using testing_support::flat;

constexpr double threshold = 0.3e-3;  // the IP solver's: 0.3 of its density tolerance 1e-3

/// The potential as an optim Problem, with the bulk rows it names along a step.
template <int Dim>
class SwitchingProblem : public Problem {
 public:
  explicit SwitchingProblem(IncrementalPotential<Dim>& potential) : potential_(potential) {}
  double value(const Eigen::VectorXd& x) override { return potential_.value(as_points<Dim>(x)); }
  void gradient(const Eigen::VectorXd& x, Eigen::VectorXd& g) override { potential_.gradient(as_points<Dim>(x), g); }
  void hessian(const Eigen::VectorXd& x, StructuredHessian& h) override { potential_.hessian(as_points<Dim>(x), h); }
  void activations(const Eigen::VectorXd& x, const StructuredHessian& h, const Eigen::VectorXd& p,
                   std::vector<RowActivation>& out) override {
    potential_.activations(as_points<Dim>(x), h, p, threshold, out);
  }

 private:
  IncrementalPotential<Dim>& potential_;
};

/// One implicit step's start: a jittered block at 0.99 of the lattice spacing in the corner of a
/// box tank, random velocities toward the floor, gravity, h = 5 ms, the solver's row pattern on
/// (so that free particles near the active margin carry weight-0 rows).
template <int Dim>
struct SwitchingCase {
  explicit SwitchingCase(double bulk_modulus) : world(testing_support::tank_world<Dim>(s, 10, bulk_modulus)) {
    testing_support::drop_corner_block(world, s, 12);
    x_n = world.fluid.position;
    v_n = world.fluid.velocity;
    settings.bulk.bulk_modulus = bulk_modulus;
    settings.bulk.pattern_skin = 0.02;
    settings.bulk.pattern_margin = 0.01;
    potential = std::make_unique<IncrementalPotential<Dim>>(world, settings);
    potential->begin_step(x_n, v_n, dt, dt);
    x = flat<Dim>(x_n);
    potential->hessian(x_n, h);
    potential->gradient(x_n, g);
  }

  /// Per row of h: J - 1 at x (the row's particle or sample).
  std::vector<double> strains() {
    const ParticleState<Dim>& state = potential->state_at(x_n);
    std::vector<double> e;
    for (int owner : h.row_owner) {
      const double rho = owner >= 0 ? state.density[owner] : state.sample_density[-1 - owner];
      e.push_back(world.rest_density / rho - 1.0);
    }
    return e;
  }

  /// The largest first-order compression past the threshold of a free row (J >= 1) under p,
  /// over the rows not in `on` (empty: all).
  double worst_overshoot(const Eigen::VectorXd& p, const std::vector<char>& on = {}) {
    const std::vector<double> e = strains();
    const Eigen::VectorXd change = h.rows * p;
    double worst = -threshold;
    for (size_t k = 0; k < e.size(); ++k)
      if (e[k] >= 0 && (on.empty() || !on[k])) worst = std::max(worst, -(e[k] + change[static_cast<long>(k)]) - threshold);
    return worst;
  }

  static constexpr double s = 0.01, dt = 0.005;
  World<Dim> world;
  Points<Dim> x_n, v_n;
  PotentialSettings settings;
  std::unique_ptr<IncrementalPotential<Dim>> potential;
  Eigen::VectorXd x, g;
  StructuredHessian h;
};

template <class T>
class RowActivationTest : public testing_support::SingleThreadTest {};
TYPED_TEST_SUITE(RowActivationTest, testing_support::Dimensions, testing_support::DimensionName);

// (a)
TYPED_TEST(RowActivationTest, TheWoodburyStepSolvesTheSwitchedOnSystem) {
  constexpr int Dim = TypeParam::value;
  SwitchingCase<Dim> c(1e6);
  const StructuredHessian& h = c.h;
  // Rows of both kinds: of weight 0 (held by the pattern) and of positive weight. Among those of
  // weight 0, two that share a particle (their coupling in S is set once, from one of them); and
  // one more of weight 0 kept out of the set, for the first round below.
  const double full = h.weights.maxCoeff();
  ASSERT_GT(full, 0.0);
  std::vector<int> zeros, positives;
  for (int k = 0; k < h.rows.rows(); ++k) (h.weights[k] == 0 ? zeros : positives).push_back(k);
  ASSERT_GE(zeros.size(), 3u);
  ASSERT_GE(positives.size(), 2u);
  const auto couple = [&](int a, int b) {
    return Eigen::RowVectorXd(h.rows.row(a)).cwiseAbs().dot(Eigen::RowVectorXd(h.rows.row(b)).cwiseAbs()) > 0;
  };
  int first = -1, second = -1;
  for (size_t i = 0; i < zeros.size() && first < 0; ++i)
    for (size_t j = i + 1; j < zeros.size() && first < 0; ++j)
      if (couple(zeros[i], zeros[j])) first = zeros[i], second = zeros[j];
  ASSERT_GE(first, 0) << "no two rows of weight 0 couple";
  // `extra` couples to a row with a weight, so that left coupled in S it would change the step.
  const auto couples_to_weighted = [&](int k) {
    return std::any_of(positives.begin(), positives.end(), [&](int l) { return couple(k, l); });
  };
  const auto found = std::find_if(zeros.begin(), zeros.end(),
                                  [&](int k) { return k != first && k != second && couples_to_weighted(k); });
  ASSERT_NE(found, zeros.end()) << "no other row of weight 0 couples to a row with a weight";
  const int extra = *found;
  std::vector<int> chosen{first, second};
  for (size_t i = 0; i < positives.size() && i < 4; ++i) chosen.push_back(positives[i]);
  std::vector<RowActivation> rows;
  for (int k : chosen)
    rows.push_back({k, full * (1.5 + 0.25 * static_cast<double>(rows.size())), 2e-4 * static_cast<double>(rows.size() % 3)});

  // The switched-on system, dense: H + sum (weight - w_k) r_k r_k^T, rhs - sum weight offset r_k.
  Eigen::MatrixXd H = testing_support::dense_hessian<Dim>(h);
  Eigen::VectorXd rhs = -c.g;
  for (const RowActivation& r : rows) {
    const Eigen::VectorXd u = Eigen::RowVectorXd(h.rows.row(r.row)).transpose();
    H += (r.weight - h.weights[r.row]) * u * u.transpose();
    rhs -= r.weight * r.offset * u;
  }
  const Eigen::VectorXd expected = H.ldlt().solve(rhs);

  Eigen::SparseMatrix<double> U(h.size(), static_cast<long>(rows.size()));
  std::vector<Eigen::Triplet<double>> entries;
  for (size_t a = 0; a < rows.size(); ++a)
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator e(h.rows, rows[a].row); e; ++e)
      entries.emplace_back(static_cast<int>(e.index()), static_cast<int>(a), e.value());
  U.setFromTriplets(entries.begin(), entries.end());
  for (const std::string name : {"schur", "full"}) {
    SCOPED_TRACE(name);
    const auto linear = make_newton_step_solver(name);
    LinearSolveTimings timings;
    const Eigen::VectorXd plain = linear->solve(h, -c.g, nullptr, timings);
    Eigen::MatrixXd Z;
    ASSERT_TRUE(linear->resolve(U, Z, timings));
    const Eigen::VectorXd p = switched_on_step(h, plain, rows, Z);
    EXPECT_LT((p - expected).norm(), 1e-8 * expected.norm());
    EXPECT_GT((p - plain).norm(), 1e-3 * plain.norm());  // the rows do change the step
  }
  // The iterative path keeps no factorization to solve on: it solves the switched-on model
  // afresh, on S with the rows' diagonals (weight > 0) or columns (weight 0) changed, to CG's
  // tolerance. CG stops at |r|_2 <= t sqrt(m) on S's rows, each a dJ/dx, so the step's
  // predicted volume ratios R p are within about that of the exact step's.
  for (const double t : {1e-6, 1e-10}) {
    SCOPED_TRACE("pcg row tolerance " + std::to_string(t));
    LinearSolveSettings settings;
    settings.pcg_row_tolerance = t;
    const auto pcg = make_newton_step_solver("pcg", settings);
    LinearSolveTimings timings;
    Eigen::MatrixXd Z;
    const Eigen::VectorXd plain = pcg->solve(h, -c.g, nullptr, timings);
    EXPECT_FALSE(pcg->resolve(U, Z, timings));
    // A round on other rows first, as switch_rows_on's rounds go: each round's system is the
    // plain solve's with its own rows changed, not the last round's. That round has a row of
    // positive weight of the final set (its diagonal changed twice if not put back) and a row
    // of weight 0 outside it (left coupled if not put back).
    const std::vector<RowActivation> some{{extra, full * 1.3, 1e-4}, *std::find_if(rows.begin(), rows.end(), [&](const RowActivation& r) { return h.weights[r.row] > 0; })};
    Eigen::VectorXd p = plain;
    ASSERT_TRUE(pcg->solve_switched(h, -c.g, some, p, timings));
    ASSERT_TRUE(pcg->solve_switched(h, -c.g, rows, p, timings));
    EXPECT_EQ(timings.switched_solves, 2);
    EXPECT_GT(timings.switched_cg_iterations, 0);
    const double bound = 10 * t * std::sqrt(static_cast<double>(h.rows.rows()));
    EXPECT_LT((h.rows * (p - expected)).lpNorm<Eigen::Infinity>(), bound);
    EXPECT_LT((p - expected).norm(), std::max(1e-7, 1e4 * t) * expected.norm());
    EXPECT_GT((p - plain).norm(), 1e-3 * plain.norm());
  }
}

// (b)
TYPED_TEST(RowActivationTest, TheBulkEnergyNamesTheFreeRowsTheStepCompresses) {
  constexpr int Dim = TypeParam::value;
  SwitchingCase<Dim> c(1e6);
  const auto linear = make_newton_step_solver("schur");
  LinearSolveTimings timings;
  const Eigen::VectorXd p = linear->solve(c.h, -c.g, nullptr, timings);

  // Per row: J at x, and J + dJ.p by densities at x + t p: (J(x + t p) - J(x)) / t -> dJ.p.
  const double t = 1e-6;
  const ParticleState<Dim> at_x = c.potential->state_at(c.x_n);
  const Points<Dim> moved = c.x_n + t * as_points<Dim>(p);
  const ParticleState<Dim> at_t = c.potential->state_at(moved);
  const double rho0 = c.world.rest_density;
  std::vector<double> J, predicted, free_compressions;
  for (int k = 0; k < c.h.rows.rows(); ++k) {
    const int owner = c.h.row_owner[k];
    const double rho = owner >= 0 ? at_x.density[owner] : at_x.sample_density[-1 - owner];
    const double rho_t = owner >= 0 ? at_t.density[owner] : at_t.sample_density[-1 - owner];
    J.push_back(rho0 / rho);
    predicted.push_back(J.back() - 1.0 + (rho0 / rho_t - J.back()) / t);
    if (J.back() >= 1.0 && predicted.back() < 0) free_compressions.push_back(-predicted.back());
  }
  ASSERT_GE(free_compressions.size(), 4u) << "the step compresses too few free rows: no case";
  std::sort(free_compressions.begin(), free_compressions.end());
  // The solver's threshold, and one with free rows compressed on both sides of it.
  for (const double bound : {threshold, free_compressions[free_compressions.size() / 2] * 0.999}) {
    SCOPED_TRACE("threshold " + std::to_string(bound));
    std::vector<RowActivation> named;
    c.potential->activations(c.x_n, c.h, p, bound, named);
    std::vector<char> is_named(static_cast<size_t>(c.h.rows.rows()), 0);
    for (const RowActivation& a : named) is_named[a.row] = 1;
    int expected = 0, borderline = 0;
    for (size_t k = 0; k < J.size(); ++k) {
      const double past = -predicted[k] - bound;  // > 0: compressed past the threshold
      if (std::abs(past) < 1e-4 * bound) {
        ++borderline;
        continue;
      }
      const bool should = J[k] >= 1.0 && past > 0;
      expected += should;
      EXPECT_EQ(static_cast<bool>(is_named[k]), should) << "row " << k << " J " << J[k] << " predicted " << predicted[k];
    }
    EXPECT_GT(expected, 0) << "the case names no row";
    EXPECT_LE(borderline, 1);
    // Each named row enters with its compressed energy's weight h^2 V kappa and its strain.
    for (const RowActivation& a : named) {
      const int owner = c.h.row_owner[a.row];
      const double volume = owner >= 0 ? c.world.fluid.rest_volume : c.world.boundary.volume[-1 - owner];
      EXPECT_DOUBLE_EQ(a.weight, c.dt * c.dt * volume * 1e6);
      EXPECT_DOUBLE_EQ(a.offset, J[static_cast<size_t>(a.row)] - 1.0);
    }
  }
}

// (c)
TYPED_TEST(RowActivationTest, TheSwitchedOnStepLeavesNoFreeRowCompressed) {
  constexpr int Dim = TypeParam::value;
  for (const double kappa : {1e6, 2.2e9})
  for (const std::string name : {"schur", "pcg"}) {
    SCOPED_TRACE("kappa " + std::to_string(kappa) + ", " + name);
    SwitchingCase<Dim> c(kappa);
    SwitchingProblem<Dim> problem(*c.potential);
    const auto linear = make_newton_step_solver(name);
    LinearSolveTimings timings;
    Eigen::VectorXd multipliers;
    const Eigen::VectorXd plain = linear->solve(c.h, -c.g, &multipliers, timings);
    ASSERT_GT(c.worst_overshoot(plain), 0.0) << "the plain step compresses no free row: no case";
    Eigen::VectorXd p = plain;
    const ActivationOutcome outcome =
        switch_rows_on(problem, c.x, c.h, c.g, *linear, ActivationSettings{}, p, &multipliers, timings);
    EXPECT_GT(outcome.rows, 0);
    EXPECT_FALSE(outcome.fallback) << "the set did not settle";
    // Stopped one round before the set repeats, the step is not taken: the plain one is. (On
    // the pcg path in 3D the set settles at once here: no case for it.)
    if (name == "schur") {
      ASSERT_GE(outcome.rounds, 2) << "the set settles at once: no case for the cut-short rounds";
    }
    if (outcome.rounds >= 2) {
      ActivationSettings cut;
      cut.max_rounds = outcome.rounds - 1;
      Eigen::VectorXd q = plain, unused;
      const ActivationOutcome short_of_it = switch_rows_on(problem, c.x, c.h, c.g, *linear, cut, q, &unused, timings);
      EXPECT_TRUE(short_of_it.fallback);
      EXPECT_EQ(short_of_it.rows, 0);
      EXPECT_EQ(q, plain);
    }
    EXPECT_LT(c.g.dot(p), 0.0);
    if (name == "pcg") {  // each round one more CG solve, on the plain solve's hierarchy
      EXPECT_EQ(timings.switched_solves, outcome.rounds + (outcome.rounds >= 2 ? outcome.rounds - 1 : 0));
    }
    // The rows switched on are those whose multipliers are not W R p: the switched-on model's
    // weight (offset + R_k p), a push (lambda <= 0), never a pull. They carry their compressed
    // energy, so they may compress; no other free row is compressed past the threshold. An
    // inexact solve (pcg) keeps a row on while offset + R_k p stays below its row error, so
    // there a row may pull by up to its weight times that error.
    const Eigen::VectorXd lambda = c.h.weights.cwiseProduct(c.h.rows * p);
    const std::vector<double> e = c.strains();
    std::vector<char> on(static_cast<size_t>(c.h.rows.rows()), 0);
    int switched = 0;
    for (int k = 0; k < c.h.rows.rows(); ++k) {
      if (multipliers[k] == lambda[k]) continue;
      on[static_cast<size_t>(k)] = 1;
      ++switched;
      EXPECT_GE(e[static_cast<size_t>(k)], 0.0) << "row " << k << " was compressed already";
      const int owner = c.h.row_owner[k];
      const double volume = owner >= 0 ? c.world.fluid.rest_volume : c.world.boundary.volume[-1 - owner];
      EXPECT_LE(multipliers[k], c.dt * c.dt * volume * kappa * linear->row_error()) << "row " << k;
    }
    EXPECT_EQ(switched, outcome.rows);
    EXPECT_LE(c.worst_overshoot(p, on), linear->row_error());

  }
}

// (d)
TYPED_TEST(RowActivationTest, ThePatternsRowsAloneGiveTheWholePatternsMatrix) {
  constexpr int Dim = TypeParam::value;
  SwitchingCase<Dim> whole(2.2e9);  // the whole pattern: pattern_skin 0.02
  auto hessian_with = [&](double skin, bool rows_only) {
    PotentialSettings settings = whole.settings;
    settings.bulk.pattern_skin = skin;
    settings.bulk.pattern_rows = rows_only;
    IncrementalPotential<Dim> potential(whole.world, settings);
    potential.begin_step(whole.x_n, whole.v_n, whole.dt, whole.dt);
    StructuredHessian h;
    potential.hessian(whole.x_n, h);
    return h;
  };
  const StructuredHessian rows_only = hessian_with(0.0, true), none = hessian_with(0.0, false);
  EXPECT_EQ(rows_only.row_owner, whole.h.row_owner);
  EXPECT_EQ(rows_only.weights, whole.h.weights);
  EXPECT_GT((rows_only.weights.array() == 0).count(), 0) << "no row of weight 0: no case";
  const Eigen::MatrixXd R = Eigen::MatrixXd(rows_only.rows), R_whole = Eigen::MatrixXd(whole.h.rows);
  EXPECT_LE((R - R_whole).norm(), 1e-13 * R_whole.norm());
  // The whole pattern's extra pairs are exact zeros that the rows alone do not carry.
  EXPECT_LT(rows_only.rows.nonZeros(), whole.h.rows.nonZeros());
  // Without the pattern, only the rows with a weight.
  EXPECT_EQ((none.weights.array() == 0).count(), 0);
  EXPECT_EQ(none.weights.size(), (whole.h.weights.array() > 0).count());
}

}  // namespace
}  // namespace ipsph
