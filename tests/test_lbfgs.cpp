// The L-BFGS comparison minimizer (optim/lbfgs_nlopt.hpp, solvers.ip.minimizer = "lbfgs"):
//  (a) at real water (kappa = 2.2e9) an IP step solved by L-BFGS either meets the stop test
//      Newton stops on -- then its velocities are those of Newton's step within the stop
//      rule's velocity bound -- or it says it did not (a cap hit), never an "ok" at its start;
//  (b) what L-BFGS returns is feasible and never above the start's energy, its stop test
//      decides convergence, and a throwing objective becomes a report, not an exception.

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "optim/lbfgs_nlopt.hpp"
#include "scenes/build_world.hpp"
#include "scenes/scene_parser.hpp"
#include "solvers/solver.hpp"

namespace ipsph {
namespace {

/// The real-water dam break at 10 particles across the column (200 particles).
Scene real_water_scene(const std::string& minimizer) {
  return load_scene("scenes/dam_break_2d.json",
                    {"particle_spacing=0.005715", "fluid.bulk_modulus=2.2e9",
                     "solvers.ip.minimizer=" + minimizer});
}

double column(const StepResult& r, const Solver<2>& solver, const std::string& name) {
  const std::vector<std::string> names = solver.extra_columns();
  for (size_t k = 0; k < names.size(); ++k)
    if (names[k] == name) return r.extra.at(k);
  throw std::invalid_argument("no column " + name);
}

TEST(LbfgsIpStep, RealWaterStepMeetsNewtonsStopOrSaysSo) {
  // The collapsing column after a few Newton steps of h = 4 ms: a moving, compressed state.
  // From it one step by Newton (the reference: its error is far below its tolerance) and one
  // by L-BFGS. With NLopt's xtol as the stop, it fired after one line search and the step
  // reported success next to its start point: a velocity error of 0.059 m/s against Newton's,
  // 3.9 times the stop rule's bound (0.015 m/s). Judged by Newton's test it takes 3 000
  // evaluations here and ends 0.009 m/s from Newton's velocities.
  const double dt = 0.004;
  const Scene newton_scene = real_water_scene("newton");
  World<2> world = build_world<2>(newton_scene);
  {
    auto newton = make_solver<2>("ip", world, newton_scene, dt);
    for (int step = 0; step < 5; ++step) ASSERT_FALSE(newton->step(step * dt, dt).failed);
  }
  const double t = 5 * dt;
  ASSERT_GT(world.fluid.velocity.colwise().norm().maxCoeff(), 0.1);
  World<2> reference = world;
  auto newton = make_solver<2>("ip", reference, newton_scene, dt);
  const StepResult nr = newton->step(t, dt);
  ASSERT_FALSE(nr.failed) << nr.message;
  ASSERT_FALSE(nr.cap_hit);

  const Scene scene = real_water_scene("lbfgs");
  const Points<2> x_old = world.fluid.position;
  auto lbfgs = make_solver<2>("ip", world, scene, dt);
  const StepResult r = lbfgs->step(t, dt);
  ASSERT_FALSE(r.failed) << r.message;
  // Feasible: every particle strictly inside the tank, finite state.
  ASSERT_TRUE(world.fluid.position.allFinite());
  EXPECT_EQ(r.penetrations, 0);
  for (int i = 0; i < world.fluid.size(); ++i)
    EXPECT_GT(world.colliders[0].distance(world.fluid.position.col(i), t + dt), 0.0)
        << "particle " << i;
  EXPECT_EQ(column(r, *lbfgs, "iteration_cap_hit"), r.cap_hit ? 1.0 : 0.0);
  if (r.cap_hit) return;  // non-convergence said: the run becomes "degraded"

  // Converged by Newton's test: |p|/h below the bound, and the velocities agree with Newton's.
  const double characteristic_speed = std::sqrt(2 * 9.81 * 2 * 0.05715);
  const double bound = scene.ip.velocity_tolerance * std::max(dt * 9.81, characteristic_speed);
  EXPECT_LT(column(r, *lbfgs, "final_step_velocity"), bound);
  EXPECT_GT((world.fluid.position - x_old).cwiseAbs().maxCoeff(), 0.0);
  const double error =
      (world.fluid.velocity - reference.fluid.velocity).colwise().norm().maxCoeff();
  EXPECT_LT(error, 2 * bound) << "L-BFGS velocity error " << error << " m/s, bound " << bound;
}

/// E = sum_i (x_i - 2)^2 / 2 - log(1 - x_i) on x_i < 1, +inf beyond: a minimizer in (0, 1)
/// pressed against a barrier, with a target beyond it. Counts what it is asked.
class BarrierProblem : public Problem {
 public:
  double value(const Eigen::VectorXd& x) override {
    ++values;
    if (throw_after >= 0 && values > throw_after) throw std::runtime_error("objective failed");
    if ((x.array() >= 1).any()) return std::numeric_limits<double>::infinity();
    return 0.5 * (x.array() - 2).square().sum() - (1 - x.array()).log().sum() * scale;
  }
  void gradient(const Eigen::VectorXd& x, Eigen::VectorXd& g) override {
    g = (x.array() - 2) + scale / (1 - x.array());
  }
  void hessian(const Eigen::VectorXd& x, StructuredHessian& h) override {
    h.reset(1, static_cast<int>(x.size()));
    for (Eigen::Index i = 0; i < x.size(); ++i)
      h.blocks(0, i) = 1 + scale / ((1 - x[i]) * (1 - x[i]));
  }
  double scale = 0.1;
  int values = 0, throw_after = -1;
};

class MinimizeLbfgs : public testing::TestWithParam<bool> {};

TEST_P(MinimizeLbfgs, StopsOnTheCallersTestAndReturnsAFeasiblePoint) {
  BarrierProblem problem;
  const Eigen::VectorXd start = Eigen::VectorXd::LinSpaced(20, -0.5, 0.5);
  const double e_start = problem.value(start);
  Eigen::VectorXd x = start;
  LbfgsSettings settings;
  settings.precondition = GetParam();
  int tests = 0;
  settings.accept = [&](const Eigen::VectorXd& y) {
    ++tests;
    Eigen::VectorXd g;
    problem.gradient(y, g);
    return g.lpNorm<Eigen::Infinity>() < 1e-6;
  };
  const LbfgsReport report = minimize_lbfgs(problem, x, settings);
  EXPECT_TRUE(report.converged) << report.result;
  EXPECT_EQ(tests, report.rounds);
  ASSERT_TRUE(std::isfinite(problem.value(x)));
  EXPECT_TRUE((x.array() < 1).all());
  EXPECT_LE(problem.value(x), e_start);
  EXPECT_LT(report.final_gradient, 1e-6);

  // A test that never holds: not converged at the evaluation cap (checked between NLopt's
  // iterations: it may overshoot by one line search), still feasible and lower.
  x = start;
  settings.accept = [](const Eigen::VectorXd&) { return false; };
  settings.max_evaluations = 12;
  const LbfgsReport capped = minimize_lbfgs(problem, x, settings);
  EXPECT_FALSE(capped.converged);
  EXPECT_EQ(capped.result, "maxeval_reached");
  EXPECT_GE(capped.evaluations, 12);
  EXPECT_LT(capped.evaluations, 12 + 20);
  ASSERT_TRUE(std::isfinite(problem.value(x)));
  EXPECT_LT(problem.value(x), e_start);
}

INSTANTIATE_TEST_SUITE_P(Jacobi, MinimizeLbfgs, testing::Bool());

TEST(MinimizeLbfgsFailure, AThrowingObjectiveBecomesAReport) {
  BarrierProblem problem;
  Eigen::VectorXd x = Eigen::VectorXd::Zero(10);
  problem.throw_after = 8;
  LbfgsReport report;
  EXPECT_NO_THROW(report = minimize_lbfgs(problem, x, LbfgsSettings{}));
  EXPECT_FALSE(report.converged);
  EXPECT_EQ(report.error, "objective failed");
  problem.throw_after = -1;
  EXPECT_TRUE(std::isfinite(problem.value(x)));  // the best feasible point evaluated before it
}

}  // namespace
}  // namespace ipsph
