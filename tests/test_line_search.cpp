// The line search's curvature step (optim/projected_newton.cpp, NewtonSettings::curvature_step):
// on a quadratic whose model Hessian has a fortieth of the true curvature (as the Gauss-Newton
// bulk model can along Newton's direction at real stiffness, docs/solver.md), one probe of E
// along p finds the parabola's minimizer exactly, so Newton lands on the minimizer in one
// iteration; halving stops at a power of two below it and needs many more.

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <omp.h>

#include <algorithm>
#include <limits>
#include <string>
#include <vector>

#include "scenes/build_world.hpp"
#include "scenes/scene_parser.hpp"
#include "solvers/solver.hpp"

#include "optim/linear_solver.hpp"
#include "optim/projected_newton.hpp"

namespace ipsph {
namespace {

/// E = 1/2 x^T A x - b^T x, A diagonal; the Hessian it reports is A / model_shortfall (one
/// shortfall for all coordinates, or one each).
class UnderModelledQuadratic : public Problem {
 public:
  UnderModelledQuadratic(Eigen::VectorXd a, Eigen::VectorXd b, double shortfall)
      : UnderModelledQuadratic(a, b, Eigen::VectorXd::Constant(a.size(), shortfall)) {}
  UnderModelledQuadratic(Eigen::VectorXd a, Eigen::VectorXd b, Eigen::VectorXd shortfall)
      : a_(std::move(a)), b_(std::move(b)), shortfall_(std::move(shortfall)) {}
  double value(const Eigen::VectorXd& x) override {
    return 0.5 * x.dot(a_.cwiseProduct(x)) - b_.dot(x);
  }
  void gradient(const Eigen::VectorXd& x, Eigen::VectorXd& g) override {
    g = a_.cwiseProduct(x) - b_;
  }
  void hessian(const Eigen::VectorXd& x, StructuredHessian& h) override {
    h.reset(1, static_cast<int>(x.size()));
    for (int i = 0; i < x.size(); ++i) h.blocks(0, i) = a_[i] / shortfall_[i];
  }
  Eigen::VectorXd minimizer() const { return b_.cwiseQuotient(a_); }
  /// A feasible-step bound t for every direction (Problem::max_step; default: none).
  void set_step_bound(double t) { bound_ = t; }
  double max_step(const Eigen::VectorXd&, const Eigen::VectorXd&) override { return bound_; }

 private:
  Eigen::VectorXd a_, b_, shortfall_;
  double bound_ = std::numeric_limits<double>::infinity();
};

/// Newton from x; `first` receives the first iteration's record, `all` every one.
NewtonReport minimize(bool curvature_step, Eigen::VectorXd& x, Problem& problem,
                      NewtonIteration* first = nullptr, bool reversal_step = false,
                      std::vector<NewtonIteration>* all = nullptr, bool extrapolation_step = false) {
  NewtonSettings settings;
  settings.reversal_step = reversal_step;
  settings.extrapolation_step = extrapolation_step;
  // On |p|, which is 40 times the distance to the minimizer here: well above round-off of E.
  settings.step_tolerance = 1e-6;
  settings.max_iterations = 60;
  settings.curvature_step = curvature_step;
  settings.on_iteration = [first, all](const NewtonIteration& it) {
    if (first && it.iteration == 1) *first = it;
    if (all) all->push_back(it);
  };
  ProjectedNewton newton(settings, make_newton_step_solver("full", LinearSolveSettings{}));
  return newton.minimize(problem, x);
}

/// Newton's iterations from 0 on E = 1/2 |x|^2 - b.x whose model has E's curvature over
/// `first` in one coordinate and over `second` in the other.
std::vector<NewtonIteration> two_coordinates(double first, double second, const Eigen::Vector2d& b,
                                             bool reversal_step, bool extrapolation_step) {
  UnderModelledQuadratic problem(Eigen::VectorXd::Ones(2), b, Eigen::Vector2d(first, second));
  Eigen::VectorXd x = Eigen::VectorXd::Zero(2);
  std::vector<NewtonIteration> its;
  minimize(false, x, problem, nullptr, reversal_step, &its, extrapolation_step);
  return its;
}

TEST(LineSearch, CurvatureStepLandsOnTheMinimizerTheModelOvershoots) {
  const Eigen::VectorXd a = Eigen::VectorXd::LinSpaced(6, 1.0, 3.0);
  const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(6, -1.0, 2.0);
  UnderModelledQuadratic problem(a, b, 40.0);

  Eigen::VectorXd x = Eigen::VectorXd::Zero(6);
  NewtonIteration first;
  const NewtonReport with = minimize(true, x, problem, &first);
  EXPECT_TRUE(with.converged);
  EXPECT_LT((x - problem.minimizer()).lpNorm<Eigen::Infinity>(), 1e-9);
  // One iteration onto the minimizer (t* = 1/40, taken at once), one that finds a zero step.
  EXPECT_LE(with.iterations, 2);
  EXPECT_TRUE(first.curvature_jump);
  EXPECT_EQ(first.backtracks, 0);
  EXPECT_NEAR(first.alpha, 1.0 / 40, 1e-9);

  Eigen::VectorXd y = Eigen::VectorXd::Zero(6);
  const NewtonReport without = minimize(false, y, problem);
  EXPECT_TRUE(without.converged);
  EXPECT_LT((y - problem.minimizer()).lpNorm<Eigen::Infinity>(), 1e-7);
  // Halving accepts t = 1/32 (E falls for any t < 1/20) after 5 rejected trials, overshooting
  // by a quarter each time: the error shrinks 4x per iteration instead of vanishing.
  EXPECT_GE(without.iterations, 4 * with.iterations);
  EXPECT_GE(without.backtracks, 5 * (without.iterations - 1));
}

TEST(LineSearch, CurvatureStepKeepsAnExactModelsFullStep) {
  // With the true Hessian the parabola's minimizer is t = 1: no jump, Newton's one step.
  UnderModelledQuadratic problem(Eigen::VectorXd::Constant(4, 2.0), Eigen::VectorXd::Ones(4), 1.0);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(4);
  const NewtonReport report = minimize(true, x, problem);
  EXPECT_TRUE(report.converged);
  EXPECT_LE(report.iterations, 2);
  EXPECT_EQ(report.curvature_jumps, 0);
  EXPECT_LT((x - problem.minimizer()).lpNorm<Eigen::Infinity>(), 1e-12);
}

TEST(LineSearch, ReversalStepEndsTheTwoCycleOfAModelWithTooLittleCurvature) {
  // The model has 1/1.9 of E's curvature: every full step overshoots the minimizer by 0.9 of
  // the distance, E falls, and the iterates two-cycle around the minimizer, shrinking by 0.9
  // per iteration (the single particles at the compression-only kink, docs/solver.md). The
  // second direction points back along the first step with r = p.s / |s|^2 = -0.9, and its
  // secant step 1 / (1 - r) = 1 / 1.9 lands on the minimizer.
  const Eigen::VectorXd a = Eigen::VectorXd::LinSpaced(5, 1.0, 2.0);
  const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(5, -1.0, 1.0);
  UnderModelledQuadratic problem(a, b, 1.9);

  Eigen::VectorXd x = Eigen::VectorXd::Zero(5);
  std::vector<NewtonIteration> its;
  const NewtonReport with = minimize(false, x, problem, nullptr, true, &its);
  EXPECT_TRUE(with.converged);
  EXPECT_LT((x - problem.minimizer()).lpNorm<Eigen::Infinity>(), 1e-9);
  ASSERT_GE(its.size(), 2u);
  EXPECT_LE(with.iterations, 3);  // full step, secant step onto the minimizer, the stop
  EXPECT_FALSE(its[0].reversal_step);
  EXPECT_DOUBLE_EQ(its[0].alpha, 1.0);
  EXPECT_TRUE(its[1].reversal_step);
  EXPECT_NEAR(its[1].alpha, 1.0 / 1.9, 1e-12);
  EXPECT_EQ(with.reversal_steps, 1);
  EXPECT_LT(its[0].energy_after, its[0].energy_before);
  EXPECT_LT(its[1].energy_after, its[1].energy_before);
  for (const NewtonIteration& it : its) EXPECT_LE(it.energy_after, it.energy_before);  // the stop: round-off

  Eigen::VectorXd y = Eigen::VectorXd::Zero(5);
  const NewtonReport without = minimize(false, y, problem);
  // 0.9 per iteration from a distance of about 1 to a step of 1e-6: ~130 iterations.
  EXPECT_TRUE(without.hit_cap);
  EXPECT_EQ(without.reversal_steps, 0);
}

TEST(LineSearch, ReversalStepLeavesAModelWithTooMuchCurvatureAlone) {
  // Twice E's curvature: each step covers half the distance, the next direction points the
  // same way (no reversal), and the line search keeps its full step.
  UnderModelledQuadratic problem(Eigen::VectorXd::Constant(4, 2.0), Eigen::VectorXd::Ones(4), 0.5);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(4), y = x;
  std::vector<NewtonIteration> with_its, without_its;
  const NewtonReport with = minimize(false, x, problem, nullptr, true, &with_its);
  const NewtonReport without = minimize(false, y, problem, nullptr, false, &without_its);
  EXPECT_TRUE(with.converged);
  EXPECT_EQ(with.reversal_steps, 0);
  EXPECT_EQ(with.iterations, without.iterations);
  EXPECT_EQ(x, y);
}

TEST(LineSearch, ReversalStepAfterAShortenedStepUsesThatStepsLength) {
  // The model has 1/3 of E's curvature and a feasible-step bound holds every step to
  // alpha <= 1/2. The first step, alpha0 = 1/2 of p0 = 3 times the distance, leaves -1/2 of
  // the error: the next direction is q = -1/2 times p0, and E's minimizer along it is at
  // alpha0 / (1 - q) = 1/3. A rule that took the last step for a full one would start at
  // 1/2 and land on the far side again.
  UnderModelledQuadratic problem(Eigen::VectorXd::Constant(2, 1.0), Eigen::VectorXd::Ones(2), 3.0);
  problem.set_step_bound(0.5 / NewtonSettings{}.feasible_fraction);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(2);
  std::vector<NewtonIteration> its;
  const NewtonReport report = minimize(false, x, problem, nullptr, true, &its);
  EXPECT_TRUE(report.converged);
  ASSERT_GE(its.size(), 2u);
  EXPECT_NEAR(its[0].alpha, 0.5, 1e-12);
  EXPECT_TRUE(its[1].reversal_step);
  EXPECT_NEAR(its[1].alpha, 1.0 / 3, 1e-12);
  EXPECT_LE(report.iterations, 3);  // the bounded step, the secant step onto the minimizer, the stop
  EXPECT_LT((x - problem.minimizer()).lpNorm<Eigen::Infinity>(), 1e-9);
}

TEST(LineSearch, ReversalStepNeedsTheDirectionToPointBack) {
  // Two coordinates: one overshot (model 1/1.9 of E's curvature: q = -0.9), one undershot
  // (model twice E's: q = +0.5). From the error (-1, -4) the second direction makes an angle
  // of cos = -0.23 with the first: below 90 degrees of a reversal, not a reversal by the
  // rule's -0.7. Its p.p0 < 0 alone would have given the secant step.
  const std::vector<NewtonIteration> its = two_coordinates(1.9, 0.5, Eigen::Vector2d(1.0, 4.0), true, false);
  ASSERT_GE(its.size(), 2u);
  EXPECT_DOUBLE_EQ(its[0].alpha, 1.0);
  EXPECT_FALSE(its[1].reversal_step);
  EXPECT_DOUBLE_EQ(its[1].alpha, 1.0);
}

TEST(LineSearch, ReversalStepForgetsTheLastMinimizationsStep) {
  // One solver, two minimizations. The first ends on one full step toward +; the second
  // starts on the far side of the minimizer, so its first direction points back along the
  // first solve's last step. Remembered across the two, it would be taken as a reversal.
  UnderModelledQuadratic problem(Eigen::VectorXd::Ones(3), Eigen::VectorXd::Ones(3), 1.9);
  NewtonSettings settings;
  settings.reversal_step = true;
  settings.step_tolerance = 10;  // the first solve stops on its first direction
  std::vector<NewtonIteration> its;
  settings.on_iteration = [&its](const NewtonIteration& it) { its.push_back(it); };
  ProjectedNewton newton(settings, make_newton_step_solver("full", LinearSolveSettings{}));
  Eigen::VectorXd x = Eigen::VectorXd::Zero(3);
  ASSERT_TRUE(newton.minimize(problem, x).converged);
  ASSERT_EQ(its.size(), 1u);
  newton.settings().step_tolerance = 1e-6;
  its.clear();
  Eigen::VectorXd y = Eigen::VectorXd::Constant(3, 2.0);  // the mirror image of the start
  newton.minimize(problem, y);
  ASSERT_FALSE(its.empty());
  EXPECT_FALSE(its[0].reversal_step);
  EXPECT_DOUBLE_EQ(its[0].alpha, 1.0);
}

TEST(LineSearch, ReversalStepTakesTheDirectionWhoseStopIsAcceptedWhole) {
  // A model with 1/1.5 of E's curvature and a coarse stop: the direction the stop test
  // accepts is a reversal of the step before it, but the stop test judged the whole step, so
  // the whole step is taken (alpha = 1).
  UnderModelledQuadratic problem(Eigen::VectorXd::Constant(3, 1.0), Eigen::VectorXd::Ones(3), 1.5);
  NewtonSettings settings;
  settings.step_tolerance = 0.8;  // |p| = 1.5 at the start, 0.75 (a reversal) after it
  settings.reversal_step = true;
  std::vector<NewtonIteration> its;
  settings.on_iteration = [&its](const NewtonIteration& it) { its.push_back(it); };
  ProjectedNewton newton(settings, make_newton_step_solver("full", LinearSolveSettings{}));
  Eigen::VectorXd x = Eigen::VectorXd::Zero(3);
  const NewtonReport report = newton.minimize(problem, x);
  ASSERT_TRUE(report.converged);
  ASSERT_EQ(its.size(), 2u);
  EXPECT_TRUE(its.back().stop_accepted);
  EXPECT_FALSE(its.back().reversal_step);
  EXPECT_DOUBLE_EQ(its.back().alpha, 1.0);
}

/// Newton with the extrapolation step alone (no reversal, no curvature step), every iteration.
NewtonReport extrapolating(Eigen::VectorXd& x, Problem& problem,
                           std::vector<NewtonIteration>& its) {
  return minimize(false, x, problem, nullptr, false, &its, true);
}

TEST(LineSearch, ExtrapolationStepEndsTheLinearConvergenceOfAModelWithTooMuchCurvature) {
  // Twice E's curvature: each full step covers half the distance and the next direction is
  // q = 1/2 of the last (the 3D columns at real stiffness repeat theirs with q = 0.73-0.75,
  // docs/solver.md). The secant step alpha0 / (1 - q) = 2 lands on the minimizer.
  UnderModelledQuadratic problem(Eigen::VectorXd::LinSpaced(4, 1.0, 2.0), Eigen::VectorXd::Ones(4), 0.5);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(4);
  std::vector<NewtonIteration> its;
  const NewtonReport with = extrapolating(x, problem, its);
  EXPECT_TRUE(with.converged);
  EXPECT_LT((x - problem.minimizer()).lpNorm<Eigen::Infinity>(), 1e-9);
  ASSERT_GE(its.size(), 2u);
  EXPECT_LE(with.iterations, 3);  // the full step, the secant step onto the minimizer, the stop
  EXPECT_FALSE(its[0].extrapolation_step);
  EXPECT_DOUBLE_EQ(its[0].alpha, 1.0);
  EXPECT_TRUE(its[1].extrapolation_step);
  EXPECT_NEAR(its[1].alpha, 2.0, 1e-12);
  EXPECT_EQ(with.extrapolation_steps, 1);
  EXPECT_EQ(with.reversal_steps, 0);
  for (const NewtonIteration& it : its) EXPECT_LE(it.energy_after, it.energy_before);

  Eigen::VectorXd y = Eigen::VectorXd::Zero(4);
  const NewtonReport without = minimize(false, y, problem);
  EXPECT_TRUE(without.converged);
  // Halving the error per iteration, from about 1 to a step of 1e-6: about 20 iterations.
  EXPECT_GE(without.iterations, 15);
  EXPECT_EQ(without.extrapolation_steps, 0);
}

TEST(LineSearch, ExtrapolationStepIsCappedAndStaysFeasible) {
  // Twenty times E's curvature: q = 0.95 and the secant step would be 20. It is capped at
  // max_extrapolation (8), and by the feasible-step bound where that is shorter. Each is a
  // decrease of E, and the stop is still judged on a fresh direction. The cap bounds alpha
  // itself: after a step of 8 the next secant (8 / (1 - q)) is capped at 8 again, not at 64.
  UnderModelledQuadratic problem(Eigen::VectorXd::Constant(3, 1.0), Eigen::VectorXd::Ones(3), 0.05);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(3);
  std::vector<NewtonIteration> its;
  const NewtonReport capped = extrapolating(x, problem, its);
  EXPECT_TRUE(capped.converged);
  ASSERT_GE(its.size(), 2u);
  EXPECT_TRUE(its[1].extrapolation_step);
  EXPECT_NEAR(its[1].alpha, NewtonSettings{}.max_extrapolation, 1e-12);
  for (const NewtonIteration& it : its) EXPECT_LE(it.alpha, NewtonSettings{}.max_extrapolation + 1e-12);
  // The stop: |p| < 1e-6 with p a twentieth of the distance to the minimizer.
  EXPECT_LT((x - problem.minimizer()).lpNorm<Eigen::Infinity>(), 20 * 1e-6);

  problem.set_step_bound(3.0 / NewtonSettings{}.feasible_fraction);  // alpha <= 3
  Eigen::VectorXd y = Eigen::VectorXd::Zero(3);
  its.clear();
  extrapolating(y, problem, its);
  ASSERT_GE(its.size(), 2u);
  EXPECT_TRUE(its[1].extrapolation_step);
  EXPECT_NEAR(its[1].alpha, 3.0, 1e-12);
  for (const NewtonIteration& it : its) EXPECT_LE(it.alpha, 3.0 + 1e-12);
}

/// E = 1/2 |x|^2 - b.x whose model has twice E's curvature at the first Hessian and 1.2 times
/// it at every later one.
class StiffeningThenSofterModel : public Problem {
 public:
  double value(const Eigen::VectorXd& x) override { return 0.5 * x.squaredNorm() - x.sum(); }
  void gradient(const Eigen::VectorXd& x, Eigen::VectorXd& g) override {
    g = x - Eigen::VectorXd::Ones(x.size());
  }
  void hessian(const Eigen::VectorXd& x, StructuredHessian& h) override {
    h.reset(1, static_cast<int>(x.size()));
    h.blocks.setConstant(calls_++ == 0 ? 2.0 : 1.2);
  }

 private:
  int calls_ = 0;
};

TEST(LineSearch, ARefusedExtrapolationHalvesFromTheSecantStep) {
  // The first full step covers half the distance; the second direction is q = 1 / 1.2 of the
  // first, so the secant step is 6, but E's minimizer along it is at 1.2: E at 6 and at 3 is
  // above E at the start, and the search accepts 1.5 (closer to 1.2 than the Newton step).
  StiffeningThenSofterModel problem;
  Eigen::VectorXd x = Eigen::VectorXd::Zero(3);
  std::vector<NewtonIteration> its;
  EXPECT_TRUE(extrapolating(x, problem, its).converged);
  ASSERT_GE(its.size(), 2u);
  EXPECT_TRUE(its[1].extrapolation_step);
  EXPECT_EQ(its[1].backtracks, 2);
  EXPECT_NEAR(its[1].alpha, 1.5, 1e-12);  // 6 halved twice; q comes from a solve (round-off)
  EXPECT_LT(its[1].energy_after, its[1].energy_before);
}

TEST(LineSearch, ExtrapolationStepNeedsTheDirectionToRepeat) {
  // One coordinate undershot (model twice E's curvature), one overshot (1/1.9 of it): from
  // x = 0 to the minimizer (4, 0.5) the first direction is (2, 0.95) and the second
  // (1, -0.855), at cos = 0.41 to the first, below the rule's 0.8, though p.p0 > 0 (q = 0.24,
  // a secant step of 1.32). The full step is kept.
  const std::vector<NewtonIteration> its = two_coordinates(0.5, 1.9, Eigen::Vector2d(4.0, 0.5), false, true);
  ASSERT_GE(its.size(), 2u);
  EXPECT_FALSE(its[1].extrapolation_step);
  EXPECT_DOUBLE_EQ(its[1].alpha, 1.0);
}

struct DamBreakSteps {
  long newton = 0;
  int penetrations = 0, failed = 0;
  long curvature_step_steps = 0;  // the summary's count
};

/// The real-water dam break, 10 steps of dt, with solvers.ip.curvature_step = `mode` (true,
/// false or "auto") and any further overrides.
DamBreakSteps dam_break_steps(double dt, const std::string& mode, std::vector<std::string> overrides = {}) {
  omp_set_num_threads(1);
  overrides.push_back("fluid.bulk_modulus=2.2e9");
  overrides.push_back("solvers.ip.curvature_step=" + mode);
  const Scene scene = load_scene("scenes/dam_break_2d.json", overrides);
  World<2> world = build_world<2>(scene);
  auto solver = make_solver<2>("ip", world, scene, dt);
  const std::vector<std::string> columns = solver->extra_columns();
  const auto at = std::find(columns.begin(), columns.end(), "newton_iterations") - columns.begin();
  DamBreakSteps out;
  double t = 0;
  for (int step = 0; step < 10; ++step, t += dt) {
    const StepResult r = solver->step(t, dt);
    out.failed += r.failed;
    out.penetrations += r.penetrations;
    out.newton += static_cast<long>(r.extra.at(at));
  }
  nlohmann::json summary;
  solver->add_summary(summary);
  out.curvature_step_steps = summary.at("curvature_step_steps").get<long>();
  return out;
}

DamBreakSteps dam_break_at_5ms(bool curvature_step) {
  return dam_break_steps(5e-3, curvature_step ? "true" : "false");
}

TEST(LineSearch, CurvatureStepCutsTheRealWaterDamBreaksIterationsAt5ms) {
  // Measured on this build: 14.95 against 25.9 Newton iterations per step over the first
  // 0.1 s (docs/solver.md); here 0.05 s. The model misses most of the bulk curvature along
  // Newton's direction, and halving stops far below the parabola's minimizer.
  // The reversal step is off in both: with halving it cuts the count too (109 against 173
  // here), and its own tests are the LineSearch.ReversalStep* ones.
  const std::vector<std::string> alone = {"solvers.ip.reversal_step=false"};
  const DamBreakSteps with = dam_break_steps(5e-3, "true", alone), without = dam_break_steps(5e-3, "false", alone);
  EXPECT_EQ(with.failed, 0);
  EXPECT_EQ(without.failed, 0);
  EXPECT_EQ(with.penetrations, 0);
  EXPECT_LT(with.newton, 0.8 * without.newton) << with.newton << " against " << without.newton;
  RecordProperty("newton_with", static_cast<int>(with.newton));
  RecordProperty("newton_without", static_cast<int>(without.newton));
}

TEST(LineSearch, AutoCurvatureStepTurnsOnWhereThePressureCurvatureExceedsTheMassTerm) {
  // h^2 |g| H / s^2 for the dam break's column (H = 2a + s = 0.117 m, s = 2.8575 mm): 0.14 at
  // 1 ms, 3.5 at 5 ms, 0.11 at 5 ms under g/32; auto turns the curvature step on above 0.25.
  const DamBreakSteps large = dam_break_steps(5e-3, "\"auto\""), always = dam_break_at_5ms(true);
  EXPECT_EQ(large.curvature_step_steps, 10);
  EXPECT_EQ(always.curvature_step_steps, 10);
  EXPECT_EQ(large.newton, always.newton);  // the same steps as curvature_step = true
  EXPECT_EQ(dam_break_steps(1e-3, "\"auto\"").curvature_step_steps, 0);
  EXPECT_EQ(dam_break_steps(5e-3, "\"auto\"", {"gravity=[0,-0.3066]"}).curvature_step_steps, 0);
  EXPECT_EQ(dam_break_steps(5e-3, "\"auto\"", {"solvers.ip.curvature_step_above=4"}).curvature_step_steps, 0);
  EXPECT_EQ(dam_break_at_5ms(false).curvature_step_steps, 0);
  // The linearized bulk model is quadratic in x: its model has the bulk curvature.
  EXPECT_EQ(dam_break_steps(5e-3, "\"auto\"", {"solvers.ip.bulk_model=linearized"}).curvature_step_steps, 0);
  EXPECT_EQ(dam_break_steps(5e-3, "\"auto\"", {"solvers.ip.bulk_model=hybrid"}).curvature_step_steps, 10);
}

TEST(LineSearch, AutoCurvatureStepIsChosenForEachStepFromItsOwnLength) {
  // One solver, two steps: 5 ms (ratio 3.5: on), then 1 ms (0.14: off). A choice made once,
  // or from the solver's configured step, would count 2 or 0.
  omp_set_num_threads(1);
  const Scene scene = load_scene("scenes/dam_break_2d.json", {"fluid.bulk_modulus=2.2e9"});
  World<2> world = build_world<2>(scene);
  auto solver = make_solver<2>("ip", world, scene, 5e-3);
  EXPECT_FALSE(solver->step(0, 5e-3).failed);
  EXPECT_FALSE(solver->step(5e-3, 1e-3).failed);
  nlohmann::json summary;
  solver->add_summary(summary);
  EXPECT_EQ(summary.at("curvature_step_steps").get<long>(), 1);
  EXPECT_EQ(summary.at("ip").at("curvature_step").get<std::string>(), "auto");
}

TEST(LineSearch, AutoCurvatureStepIsNotCountedForTheLbfgsMinimizer) {
  omp_set_num_threads(1);
  const Scene scene = load_scene("scenes/dam_break_2d.json",
                                 {"solvers.ip.minimizer=lbfgs"});
  World<2> world = build_world<2>(scene);
  auto solver = make_solver<2>("ip", world, scene, 5e-3);
  EXPECT_FALSE(solver->step(0, 5e-3).failed);
  nlohmann::json summary;
  solver->add_summary(summary);
  EXPECT_EQ(summary.at("curvature_step_steps").get<long>(), 0);  // no line search of Newton's
}

// The stop's decrement (NewtonSettings::decrement_tolerance): on a stiff coordinate a step far
// below the step tolerance can still carry a large decrease of E, which a stop on |p| alone
// would leave (as at kappa = 1e12 Pa, docs/solver.md "The stop's decrement").
TEST(NewtonStop, ADecrementAboveItsToleranceIsNoStop) {
  // E = 1/2 a (x - 1)^2 per coordinate, a = 1e12 on the first: from 1e-7 off the minimizer the
  // Newton step is 1e-7 (below the step tolerance 1e-6) and the decrease 1/2 a 1e-14 = 5e-3.
  const Eigen::Vector2d a(1e12, 1.0), b = a;
  UnderModelledQuadratic problem(a, b, 1.0);
  auto newton = [](double decrement_tolerance) {
    NewtonSettings settings;
    settings.step_tolerance = 1e-6;
    settings.decrement_tolerance = decrement_tolerance;
    return ProjectedNewton(settings, make_newton_step_solver("full", LinearSolveSettings{}));
  };
  const Eigen::VectorXd start = Eigen::Vector2d(1.0 + 1e-7, 1.0);
  NewtonReport work;
  const StopTest plain = newton(0.0).stop_test(problem, start, work);
  EXPECT_TRUE(plain.small);
  EXPECT_NEAR(plain.decrement, 5e-3, 1e-9);
  const StopTest tested = newton(1e-6).stop_test(problem, start, work);
  EXPECT_FALSE(tested.small);
  EXPECT_NEAR(tested.decrement, 5e-3, 1e-9);
  // Minimizing: the plain stop accepts the first direction; with the decrement the first is a
  // step, the second (at the minimizer, decrement 0) the stop.
  Eigen::VectorXd x = start;
  EXPECT_EQ(newton(0.0).minimize(problem, x).iterations, 1);
  x = start;
  const NewtonReport report = newton(1e-6).minimize(problem, x);
  EXPECT_TRUE(report.converged);
  EXPECT_EQ(report.iterations, 2);
  EXPECT_NEAR(x[0], 1.0, 1e-12);
}

}  // namespace
}  // namespace ipsph
