// Solves on an earlier factorization (SchurCholeskyStep, LinearSolveSettings::reuse_factorization):
//  (a) on the same rows, the Newton step at a later iterate solved by CG on the earlier
//      factorization is the freshly factorized step to the accuracy asked, and it factorized
//      once for both solves;
//  (b) rows that joined since the factorization (weight 0 then) are solved as accurately, a row
//      that left (weight 0 now) makes it factorize;
//  (c) a new minimization, a budget too small for the accuracy asked, and the option off each
//      factorize, and then the step is the fresh one bit for bit;
//  (d) a resolve() after a reused solve works on the current matrix;
//  (e) the default budget does not try where a factorization costs less than two CG
//      iterations, and Newton starts every minimization and stop test afresh.

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <memory>
#include <random>

#include "energy/incremental_potential.hpp"
#include "optim/linear_solver.hpp"
#include "optim/projected_newton.hpp"
#include "solvers/ip/potential_problem.hpp"
#include "tests/tank_world.hpp"

namespace ipsph {
namespace {

using testing_support::as_points;
using testing_support::flat;

/// Two Newton iterates of one implicit step: a jittered block at 0.99 of the lattice spacing in
/// the corner of a box tank, random velocities toward the floor, real-water stiffness, h = 2 ms;
/// the second iterate is the first plus half its Newton step.
template <int Dim>
struct TwoIterates {
  TwoIterates() : world(testing_support::tank_world<Dim>(s, 10, 2.2e9)) {
    testing_support::drop_corner_block(world, s, 5);
    x_n = world.fluid.position;
    v_n = world.fluid.velocity;
    settings.bulk.bulk_modulus = 2.2e9;
    settings.bulk.pattern_skin = 0.02;  // the solver's: rows kept within the step, weight 0 when free
    settings.bulk.pattern_margin = 0.01;
    potential = std::make_unique<IncrementalPotential<Dim>>(world, settings);
    potential->begin_step(x_n, v_n, dt, dt);
    potential->hessian(x_n, h0);
    potential->gradient(x_n, g0);
    const auto fresh = make_newton_step_solver("schur", off());
    LinearSolveTimings timings;
    const Eigen::VectorXd p0 = fresh->solve(h0, -g0, nullptr, timings);
    x1 = x_n + 0.5 * as_points<Dim>(p0);
    potential->hessian(x1, h1);
    // The step's pattern grew at x1 (rows and pairs that entered): both Hessians on it, as two
    // iterates of a step have them.
    potential->hessian(x_n, h0);
    potential->hessian(x1, h1);
    potential->gradient(x1, g1);
  }

  static LinearSolveSettings off() {
    LinearSolveSettings settings;
    settings.reuse_factorization = false;
    return settings;
  }
  /// The budget opened wide: these systems are too small for the default to try.
  static LinearSolveSettings forced(double accuracy = 1e-3) {
    LinearSolveSettings settings;
    settings.reuse_budget = 1e6;
    settings.reuse_accuracy = accuracy;
    return settings;
  }

  static constexpr double s = 0.01, dt = 0.002, step_tolerance = 1e-9;
  World<Dim> world;
  Points<Dim> x_n, v_n, x1;
  PotentialSettings settings;
  std::unique_ptr<IncrementalPotential<Dim>> potential;
  StructuredHessian h0, h1;
  Eigen::VectorXd g0, g1;
};

/// The step of (h, g) factorized afresh, with its multipliers.
Eigen::VectorXd fresh_step(const StructuredHessian& h, const Eigen::VectorXd& g, Eigen::VectorXd* multipliers = nullptr) {
  LinearSolveSettings settings;
  settings.reuse_factorization = false;
  LinearSolveTimings timings;
  return make_newton_step_solver("schur", settings)->solve(h, -g, multipliers, timings);
}

double relative_error(const Eigen::VectorXd& p, const Eigen::VectorXd& exact) {
  return (p - exact).lpNorm<Eigen::Infinity>() / exact.lpNorm<Eigen::Infinity>();
}

template <class T>
class FactorReuseTest : public testing_support::SingleThreadTest {};
TYPED_TEST_SUITE(FactorReuseTest, testing_support::Dimensions, testing_support::DimensionName);

// (a)
TYPED_TEST(FactorReuseTest, ALaterIteratesStepOnTheEarlierFactorIsTheFreshStep) {
  constexpr int Dim = TypeParam::value;
  TwoIterates<Dim> c;
  ASSERT_EQ(c.h0.row_owner, c.h1.row_owner) << "the iterates' rows differ: no case";
  Eigen::VectorXd exact_multipliers;
  const Eigen::VectorXd exact = fresh_step(c.h1, c.g1, &exact_multipliers);
  ASSERT_GT(relative_error(fresh_step(c.h0, c.g1), exact), 0.1) << "the earlier matrix alone gives the step: no case";
  for (const double accuracy : {1e-3, 1e-6}) {
    SCOPED_TRACE("accuracy " + std::to_string(accuracy));
    const auto linear = make_newton_step_solver("schur", TwoIterates<Dim>::forced(accuracy));
    linear->begin_minimization(TwoIterates<Dim>::step_tolerance);
    LinearSolveTimings timings;
    linear->solve(c.h0, -c.g0, nullptr, timings);
    Eigen::VectorXd multipliers;
    const Eigen::VectorXd p = linear->solve(c.h1, -c.g1, &multipliers, timings);
    EXPECT_EQ(timings.factorizations, 1);
    EXPECT_EQ(timings.reused_solves, 1);
    EXPECT_EQ(timings.reuse_fallbacks, 0);
    EXPECT_GT(timings.reuse_cg_iterations, 1);

    // The CG's error estimate is the preconditioned residual's: within a few times the bound.
    EXPECT_LT(relative_error(p, exact), 3 * accuracy);
    EXPECT_LT(relative_error(multipliers, exact_multipliers), 3 * accuracy);
  }
  // A step tolerance so loose that any step passes: the multipliers (the pressures written
  // out) still meet the accuracy.
  const auto linear = make_newton_step_solver("schur", TwoIterates<Dim>::forced());
  linear->begin_minimization(1.0);
  LinearSolveTimings timings;
  linear->solve(c.h0, -c.g0, nullptr, timings);
  Eigen::VectorXd multipliers;
  linear->solve(c.h1, -c.g1, &multipliers, timings);
  EXPECT_EQ(timings.reused_solves, 1);
  EXPECT_LT(relative_error(multipliers, exact_multipliers), 3e-3);
}

// (b)
TYPED_TEST(FactorReuseTest, RowsThatJoinedAreSolvedRowsThatLeftFactorize) {
  constexpr int Dim = TypeParam::value;
  TwoIterates<Dim> c;
  // Rows of weight 0 at the factorization that carry weight at the later iterate: the pattern
  // rows of free particles, as Newton switches them on.
  std::vector<int> carried;
  for (int k = 0; k < c.h0.weights.size(); ++k)
    if (c.h0.weights[k] > 0 && c.h1.weights[k] > 0) carried.push_back(k);
  ASSERT_GE(carried.size(), 8u);
  StructuredHessian early = c.h0;
  for (size_t a = 0; a < 6; ++a) early.weights[carried[a * carried.size() / 6]] = 0;
  const Eigen::VectorXd exact = fresh_step(c.h1, c.g1);
  {
    const auto linear = make_newton_step_solver("schur", TwoIterates<Dim>::forced());
    linear->begin_minimization(TwoIterates<Dim>::step_tolerance);
    LinearSolveTimings timings;
    linear->solve(early, -c.g0, nullptr, timings);
    const Eigen::VectorXd p = linear->solve(c.h1, -c.g1, nullptr, timings);
    EXPECT_EQ(timings.reused_solves, 1);
    EXPECT_EQ(timings.factorizations, 1);
    EXPECT_LT(relative_error(p, exact), 3e-3);

  }
  {
    // The other way round: a row the factor carried is an identity row now.
    StructuredHessian late = c.h1;
    late.weights[carried[carried.size() / 2]] = 0;
    const auto linear = make_newton_step_solver("schur", TwoIterates<Dim>::forced());
    linear->begin_minimization(TwoIterates<Dim>::step_tolerance);
    LinearSolveTimings timings;
    linear->solve(c.h0, -c.g0, nullptr, timings);
    const Eigen::VectorXd p = linear->solve(late, -c.g1, nullptr, timings);
    EXPECT_EQ(timings.reused_solves, 0);
    EXPECT_EQ(timings.factorizations, 2);
    EXPECT_EQ(p, fresh_step(late, c.g1));
  }
}

// (c)
TYPED_TEST(FactorReuseTest, ANewMinimizationATightBudgetAndTheOptionOffFactorizeAfresh) {
  constexpr int Dim = TypeParam::value;
  TwoIterates<Dim> c;
  // The fresh solves as the options-off solver makes them, one after the other (its ordering is
  // carried from the first to the second).
  Eigen::VectorXd exact;
  {
    const auto off = make_newton_step_solver("schur", TwoIterates<Dim>::off());
    LinearSolveTimings timings;
    off->solve(c.h0, -c.g0, nullptr, timings);
    exact = off->solve(c.h1, -c.g1, nullptr, timings);
  }
  // An accuracy CG cannot reach (with a step tolerance of 0 there is no floor either): it runs
  // out of iterations.
  const LinearSolveSettings tight = TwoIterates<Dim>::forced(1e-300);
  struct Case {
    const char* name;
    LinearSolveSettings settings;
    bool new_minimization;
    int fallbacks;
  };
  for (const Case& k : {Case{"new minimization", TwoIterates<Dim>::forced(), true, 0},
                        Case{"tight budget", tight, false, 1}, Case{"option off", TwoIterates<Dim>::off(), false, 0}}) {
    SCOPED_TRACE(k.name);
    const auto linear = make_newton_step_solver("schur", k.settings);
    linear->begin_minimization(k.fallbacks ? 0.0 : TwoIterates<Dim>::step_tolerance);
    LinearSolveTimings timings;
    linear->solve(c.h0, -c.g0, nullptr, timings);
    if (k.new_minimization) linear->begin_minimization(TwoIterates<Dim>::step_tolerance);
    const Eigen::VectorXd p = linear->solve(c.h1, -c.g1, nullptr, timings);
    EXPECT_EQ(timings.factorizations, 2);
    EXPECT_EQ(timings.reused_solves, 0);
    EXPECT_EQ(timings.reuse_fallbacks, k.fallbacks);
    if (k.fallbacks) {
      EXPECT_EQ(timings.reuse_cg_iterations, SchurCholeskyStep::reuse_max_iterations);
    }
    EXPECT_EQ(p, exact);  // bit for bit: the same factorizations of the same matrices
    if (k.new_minimization) {
      EXPECT_EQ(p, fresh_step(c.h1, c.g1)) << "the first solve's ordering was carried";
    }
  }
}

// (d)
TYPED_TEST(FactorReuseTest, AResolveAfterAReusedSolveIsOnTheCurrentMatrix) {
  constexpr int Dim = TypeParam::value;
  TwoIterates<Dim> c;
  // Right-hand sides: three rows of R as columns (what the rows switched on solve for).
  Eigen::SparseMatrix<double> U(c.h1.size(), 3);
  std::vector<Eigen::Triplet<double>> entries;
  for (int a = 0; a < 3; ++a) {
    const int row = a * static_cast<int>(c.h1.rows.rows()) / 3;
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator e(c.h1.rows, row); e; ++e)
      entries.emplace_back(static_cast<int>(e.index()), a, e.value());
  }
  U.setFromTriplets(entries.begin(), entries.end());
  LinearSolveTimings unused;
  const auto fresh = make_newton_step_solver("schur", TwoIterates<Dim>::off());
  fresh->solve(c.h1, -c.g1, nullptr, unused);
  Eigen::MatrixXd expected;
  ASSERT_TRUE(fresh->resolve(U, expected, unused));

  const auto linear = make_newton_step_solver("schur", TwoIterates<Dim>::forced());
  linear->begin_minimization(TwoIterates<Dim>::step_tolerance);
  LinearSolveTimings timings;
  linear->solve(c.h0, -c.g0, nullptr, timings);
  linear->solve(c.h1, -c.g1, nullptr, timings);
  ASSERT_EQ(timings.reused_solves, 1);
  Eigen::MatrixXd Z;
  ASSERT_TRUE(linear->resolve(U, Z, timings));
  EXPECT_EQ(timings.factorizations, 2);  // the current S, factorized for the resolve
  EXPECT_LT((Z - expected).norm(), 1e-12 * expected.norm());
}

// (e)
TYPED_TEST(FactorReuseTest, TheDefaultBudgetDoesNotTryWhereAFactorizationIsCheap) {
  constexpr int Dim = TypeParam::value;
  TwoIterates<Dim> c;
  const auto linear = make_newton_step_solver("schur");  // the defaults
  linear->begin_minimization(TwoIterates<Dim>::step_tolerance);
  LinearSolveTimings timings;
  linear->solve(c.h0, -c.g0, nullptr, timings);
  const Eigen::VectorXd p = linear->solve(c.h1, -c.g1, nullptr, timings);
  // A few hundred rows: a factorization of a few hundred kflop, a CG iteration's solve alone
  // counted at 32 nnz(L).
  EXPECT_EQ(timings.factorizations, 2);
  EXPECT_EQ(timings.reused_solves + timings.reuse_fallbacks + timings.reuse_cg_iterations, 0);
  Eigen::VectorXd exact;
  {
    const auto off = make_newton_step_solver("schur", TwoIterates<Dim>::off());
    LinearSolveTimings unused;
    off->solve(c.h0, -c.g0, nullptr, unused);
    exact = off->solve(c.h1, -c.g1, nullptr, unused);
  }
  EXPECT_EQ(p, exact);
}

/// A step solver that counts the minimizations it is told of, around a forced-reuse Schur step.
class CountingStep : public NewtonStepSolver {
 public:
  explicit CountingStep(const LinearSolveSettings& settings) : inner_(settings) {}
  std::string name() const override { return "counting"; }
  Eigen::VectorXd solve(const StructuredHessian& h, const Eigen::VectorXd& rhs, Eigen::VectorXd* multipliers,
                        LinearSolveTimings& timings) override {
    ++solves;
    return inner_.solve(h, rhs, multipliers, timings);
  }
  void begin_minimization(double step_tolerance) override {
    begun.push_back(solves);
    tolerance = step_tolerance;
    inner_.begin_minimization(step_tolerance);
  }
  std::vector<int> begun;  // the solves made before each minimization began
  int solves = 0;
  double tolerance = 0;

 private:
  SchurCholeskyStep inner_;
};

TYPED_TEST(FactorReuseTest, NewtonBeginsEveryMinimizationAndStopTestAfresh) {
  constexpr int Dim = TypeParam::value;
  TwoIterates<Dim> c;
  PotentialProblem<Dim> problem(*c.potential, 0.0);  // the IP solver's, no density filter
  NewtonSettings settings;
  settings.step_tolerance = 1e-7;
  auto counting = std::make_unique<CountingStep>(TwoIterates<Dim>::forced());
  CountingStep& step = *counting;
  ProjectedNewton newton(settings, std::move(counting));
  Eigen::VectorXd x = flat<Dim>(c.x_n);
  const NewtonReport first = newton.minimize(problem, x);
  ASSERT_GE(first.iterations, 2) << "one iteration: no solve to reuse in";
  EXPECT_GT(first.linear.reused_solves, 0) << "the forced budget reused nothing: no case";
  Eigen::VectorXd y = flat<Dim>(c.x_n);
  newton.minimize(problem, y);
  NewtonReport test;
  newton.stop_test(problem, x, test);
  EXPECT_EQ(step.begun, (std::vector<int>{0, first.iterations, step.solves - 1}));
  EXPECT_EQ(step.tolerance, settings.step_tolerance);
}

}  // namespace
}  // namespace ipsph
