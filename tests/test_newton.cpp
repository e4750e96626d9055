// Projected Newton on the incremental potential (docs/design.md §2, §2b):
//  (a) the full and the Schur (Woodbury) Newton steps agree to round-off, multipliers too;
//  (b) every accepted iteration strictly lowers E, no iterate is infeasible, and the gradient
//      falls far below its start at convergence, on random feasible states;
//  (c) a particle at rest without gravity (and a calibrated lattice at rest) stays at rest;
//  (d) the barrier keeps a particle thrown at a wall at huge speed strictly inside;
//  (e) the line search's feasible-step bound: Collider::max_step against a bisection on the
//      distance, for box, sphere and half-space;
//  (f) the stop's density filter counts the compressed part of a density only (with the
//      compression-only energy and the Gauss-Newton model).

#include <gtest/gtest.h>

#include <tuple>
#include <omp.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

#include "tests/tank_world.hpp"
#include "solvers/solver.hpp"
#include "energy/incremental_potential.hpp"
#include "optim/amg_pcg.hpp"
#include "optim/linear_solver.hpp"
#include "optim/pcg_step.hpp"
#include "optim/schur_system.hpp"
#include "optim/lbfgs_nlopt.hpp"
#include "optim/projected_newton.hpp"
#include "scenes/build_world.hpp"
#include "sph/sampling.hpp"

namespace ipsph {
namespace {

using testing_support::as_points;
using testing_support::block_counts;
using testing_support::corner_block;
using testing_support::flat;

bool verbose() { return std::getenv("IPSPH_TEST_VERBOSE") != nullptr; }


/// The incremental potential as an optim Problem (the test's own adapter; the solver's is
/// private to solvers/ip/ip_solver.cpp). It also records every iterate Newton linearizes at and
/// checks that it is feasible: E finite and every particle strictly inside every collider.
template <int Dim>
class ObservedProblem : public Problem {
 public:
  explicit ObservedProblem(IncrementalPotential<Dim>& potential) : potential_(potential) {}

  double value(const Eigen::VectorXd& x) override { return potential_.value(as_points<Dim>(x)); }
  void gradient(const Eigen::VectorXd& x, Eigen::VectorXd& g) override {
    // Newton asks for the gradient at the start point and at every accepted iterate.
    const Points<Dim> points = as_points<Dim>(x);
    iterate_energies.push_back(potential_.value(points));
    iterate_distances.push_back(potential_.min_boundary_distance(points));
    potential_.gradient(points, g);
    gradient_norms.push_back(g.norm());
  }
  void hessian(const Eigen::VectorXd& x, StructuredHessian& h) override {
    potential_.hessian(as_points<Dim>(x), h);
  }
  double max_step(const Eigen::VectorXd& x, const Eigen::VectorXd& p) override {
    return potential_.max_step(as_points<Dim>(x), as_points<Dim>(p));
  }
  /// The IP solver's rows switched on along a step: 0.3 of its density tolerance 1e-3.
  void activations(const Eigen::VectorXd& x, const StructuredHessian& h, const Eigen::VectorXd& p,
                   std::vector<RowActivation>& out) override {
    potential_.activations(as_points<Dim>(x), h, p, 0.3e-3, out);
  }

  std::vector<double> iterate_energies, iterate_distances, gradient_norms;

 private:
  IncrementalPotential<Dim>& potential_;
};

/// A box tank [0, cells s]^Dim with two layers of boundary samples, cubic spline r_s = 2 s.
template <int Dim>
World<Dim> make_tank_world(double spacing, int cells, double bulk_modulus) {
  return testing_support::tank_world<Dim>(spacing, cells, bulk_modulus);
}

template <class T>
class Newton : public testing_support::SingleThreadTest {};
using testing_support::DimensionName;
using testing_support::Dimensions;
TYPED_TEST_SUITE(Newton, Dimensions, DimensionName);

// ---------------------------------------------------------------------------------------------
// (a) Full and Schur steps.

/// The Newton system at a compressed, jittered block in the corner of a tank, the lowest layers
/// inside d_hat = s/2 of the walls, random velocities, gravity: H (as the potential builds it
/// in `mode`) and rhs = -grad E at the block. The block is block_counts(Dim) in a tank of 8
/// cells unless `counts` and `cells` say otherwise.
template <int Dim>
void compressed_tank_system(double bulk_modulus, double dt, HessianMode mode, StructuredHessian& h,
                            Eigen::VectorXd& rhs, double* particle_mass = nullptr,
                            const std::vector<int>& counts = {}, int cells = 8,
                            Eigen::VectorXd* weighted_bulk_gradient = nullptr) {
  const double s = 0.01;
  World<Dim> world = make_tank_world<Dim>(s, cells, bulk_modulus);
  world.gravity = Vec<Dim>::Zero();
  world.gravity[1] = -9.81;
  const Points<Dim> x = corner_block<Dim>(s, counts.empty() ? block_counts(Dim) : counts, 0.93, 0.1, 7);
  world.fluid.position = x;
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  Points<Dim> v(Dim, x.cols());
  for (int i = 0; i < v.size(); ++i) v.data()[i] = u(rng);
  world.fluid.velocity = v;

  PotentialSettings settings;
  settings.bulk.bulk_modulus = bulk_modulus;
  settings.hessian_mode = mode;
  IncrementalPotential<Dim> potential(world, settings);
  potential.begin_step(x, v, dt, dt);
  potential.hessian(x, h);
  Eigen::VectorXd g;
  potential.gradient(x, g);
  rhs = -g;
  if (particle_mass) *particle_mass = world.fluid.mass;
  if (weighted_bulk_gradient) {  // h^2 grad Psi_bulk, as the potential weights it
    weighted_bulk_gradient->setZero(g.size());
    potential.bulk().add_gradient(potential.state_at(x), *weighted_bulk_gradient);
    *weighted_bulk_gradient *= dt * dt;
  }
}

template <int Dim>
void check_full_against_schur(double bulk_modulus, double dt, double tolerance,
                              HessianMode mode = HessianMode::gauss_newton) {
  StructuredHessian h;
  Eigen::VectorXd rhs;
  double mass = 0;
  compressed_tank_system<Dim>(bulk_modulus, dt, mode, h, rhs, &mass);

  // The case has what it should: active rows, and barrier blocks beyond the mass.
  ASSERT_GT(h.rows.rows(), 5);
  ASSERT_FALSE(h.has_extra());
  int barrier_blocks = 0;
  for (int i = 0; i < h.size() / Dim; ++i) {
    const Eigen::MatrixXd block = h.blocks.middleCols(Dim * i, Dim);
    barrier_blocks += (block - mass * Eigen::MatrixXd::Identity(Dim, Dim)).norm() > 1e-6 * mass;
  }
  ASSERT_GE(barrier_blocks, 3);

  FullCholeskyStep full;
  SchurCholeskyStep schur;
  LinearSolveTimings timings;
  Eigen::VectorXd lambda_full, lambda_schur;
  const Eigen::VectorXd p_full = full.solve(h, rhs, &lambda_full, timings);
  const Eigen::VectorXd p_schur = schur.solve(h, rhs, &lambda_schur, timings);
  ASSERT_EQ(lambda_full.size(), h.rows.rows());
  ASSERT_EQ(lambda_schur.size(), h.rows.rows());
  ASSERT_GT(p_full.lpNorm<Eigen::Infinity>(), 0.0);
  ASSERT_GT(lambda_full.lpNorm<Eigen::Infinity>(), 0.0);

  const double step_difference =
      (p_full - p_schur).lpNorm<Eigen::Infinity>() / p_full.lpNorm<Eigen::Infinity>();
  const double multiplier_difference = (lambda_full - lambda_schur).lpNorm<Eigen::Infinity>() /
                                       lambda_full.lpNorm<Eigen::Infinity>();
  // Both solve H p = rhs.
  const Eigen::SparseMatrix<double> H = assemble_hessian(h);
  const double residual_full = (H * p_full - rhs).norm() / rhs.norm();
  const double residual_schur = (H * p_schur - rhs).norm() / rhs.norm();
  if (verbose())
    std::printf(
        "  kappa %.1e: rows %ld, step diff %.2e, multiplier diff %.2e, residuals %.1e %.1e\n",
        bulk_modulus, static_cast<long>(h.rows.rows()), step_difference, multiplier_difference,
        residual_full, residual_schur);
  EXPECT_LT(step_difference, tolerance);
  EXPECT_LT(multiplier_difference, tolerance);
  EXPECT_LT(residual_full, tolerance);
  EXPECT_LT(residual_schur, tolerance);
  // lambda = W R p (the definition of the multipliers).
  const Eigen::VectorXd lambda_def = h.weights.cwiseProduct(h.rows * p_schur);
  EXPECT_LT((lambda_def - lambda_schur).lpNorm<Eigen::Infinity>(),
            tolerance * lambda_schur.lpNorm<Eigen::Infinity>());

  // The Schur path needs H = B + R^T W R: with the projected pair blocks it refuses.
  StructuredHessian h2;
  Eigen::VectorXd rhs2;
  compressed_tank_system<Dim>(bulk_modulus, dt, HessianMode::projected, h2, rhs2);
  ASSERT_TRUE(h2.has_extra());
  EXPECT_THROW(schur.solve(h2, rhs2, nullptr, timings), std::invalid_argument);
}

TYPED_TEST(Newton, FullAndSchurStepsAgree) {
  check_full_against_schur<TypeParam::value>(1e6, 0.005, 1e-9);
}
TYPED_TEST(Newton, FullAndSchurStepsAgreeLumped) {
  // The lumped model puts the projected pair blocks on the diagonal blocks: still B + R^T W R.
  check_full_against_schur<TypeParam::value>(1e6, 0.005, 1e-9, HessianMode::lumped);
}
TYPED_TEST(Newton, FullAndSchurStepsAgreeAtRealStiffness) {
  // kappa = 2.2 GPa: H = M + h^2 kappa (...) has a condition number ~1e6-1e7; both are
  // backward stable, so they agree to ~cond * eps.
  check_full_against_schur<TypeParam::value>(2.2e9, 0.005, 1e-8);
}

// The iterative step (optim/pcg_step.hpp): CG with BoomerAMG on the reduced system keeps its
// promise |S lambda - R_a B^-1 rhs|_2 <= tol sqrt(m), and so gives CHOLMOD's Newton step to
// that tolerance; a warm start from its own answer costs (almost) nothing.
template <int Dim>
void check_pcg_against_schur(double bulk_modulus, double dt) {
  StructuredHessian h;
  Eigen::VectorXd rhs;
  compressed_tank_system<Dim>(bulk_modulus, dt, HessianMode::gauss_newton, h, rhs);
  SchurCholeskyStep schur;
  LinearSolveTimings schur_timings;
  Eigen::VectorXd lambda_schur;
  const Eigen::VectorXd p_schur = schur.solve(h, rhs, &lambda_schur, schur_timings);
  SchurSystem system;
  form_schur_system(h, system);
  const int m = system.size();
  ASSERT_GT(m, 5);
  const Eigen::VectorXd b = schur_rhs(system, rhs);

  double previous_difference = std::numeric_limits<double>::infinity();
  for (const double row_tolerance : {1e-3, 1e-6, 1e-10}) {
    PcgStep pcg(row_tolerance);
    LinearSolveTimings timings;
    Eigen::VectorXd lambda;
    const Eigen::VectorXd p = pcg.solve(h, rhs, &lambda, timings);
    ASSERT_EQ(lambda.size(), h.rows.rows());
    Eigen::VectorXd active_lambda(m);
    for (int k = 0; k < m; ++k) active_lambda[k] = lambda[system.active[k]];
    const double residual = (whole_schur_matrix(system) * active_lambda - b).norm();
    const double step_difference =
        (p - p_schur).lpNorm<Eigen::Infinity>() / p_schur.lpNorm<Eigen::Infinity>();
    if (verbose())
      std::printf("  pcg tol %.0e: rows %d, residual %.2e / |b| %.2e, cg %ld, step diff %.2e\n",
                  row_tolerance, m, residual, b.norm(), timings.cg_iterations, step_difference);
    EXPECT_LE(residual, row_tolerance * std::sqrt(m));
    EXPECT_EQ(timings.cg_solves, 1);
    EXPECT_EQ(timings.cg_unconverged, 0);
    // The error of the step is B^-1 R_a^T S^-1 r: it shrinks with the tolerance, down to
    // round-off (the Schur step itself agrees with the full one to 1e-8 at real stiffness).
    EXPECT_LT(step_difference, std::max(1e-7, previous_difference));
    previous_difference = step_difference;
    if (row_tolerance < 1e-8) {
      EXPECT_LT((lambda - lambda_schur).lpNorm<Eigen::Infinity>(), 1e-6 * lambda_schur.lpNorm<Eigen::Infinity>());
      // Warm start: the same system again starts from the answer.
      LinearSolveTimings again;
      pcg.solve(h, rhs, &lambda, again);
      EXPECT_LT(again.cg_iterations, timings.cg_iterations);
      // A right-hand side scaled, as a later Newton iteration's often is (1/50 of the first
      // on the scaling states), or reversed: the start is the earlier answer scaled to it, c
      // lambda with c = lambda^T b / lambda^T S lambda, already within the tolerance. (The
      // earlier answer as it is would leave 98 % and 104 % of each |b| to CG.)
      for (const double scale : {0.02, -0.5}) {
        LinearSolveTimings scaled;
        Eigen::VectorXd scaled_lambda;
        pcg.solve(h, scale * rhs, &scaled_lambda, scaled);
        EXPECT_LE(scaled.cg_iterations, 1) << scale;
        EXPECT_LT((scaled_lambda - scale * lambda_schur).lpNorm<Eigen::Infinity>(),
                  1e-6 * std::abs(scale) * lambda_schur.lpNorm<Eigen::Infinity>())
            << scale;
      }
    }
  }
  EXPECT_LT(previous_difference, 1e-7);
}

TYPED_TEST(Newton, PcgStepMatchesTheCholmodStep) {
  check_pcg_against_schur<TypeParam::value>(1e6, 0.005);
}
TYPED_TEST(Newton, PcgStepMatchesTheCholmodStepAtRealStiffness) {
  check_pcg_against_schur<TypeParam::value>(2.2e9, 0.005);
}

// The bulk rows carry their part of the gradient (row_slopes sigma: R^T sigma = h^2 grad
// Psi_bulk), and the pcg step starts from lambda = -sigma, the multipliers that cancel the
// pressure already in rhs = -g. What that start leaves to CG, b + S sigma = W^-1 sigma -
// R B^-1 g_other, is the mismatch of the compression at x and the volume change the other
// terms would make: at real stiffness a small part of b = R B^-1 rhs, whose pressure part
// R B^-1 R^T sigma the multipliers cancel. From it CG takes fewer iterations to the same stop,
// and the same step.
TYPED_TEST(Newton, RowSlopesCarryTheBulkGradientAndStartCgNearTheAnswer) {
  constexpr int Dim = TypeParam::value;
  StructuredHessian h;
  Eigen::VectorXd rhs, bulk_gradient;
  compressed_tank_system<Dim>(2.2e9, 0.005, HessianMode::gauss_newton, h, rhs, nullptr, {}, 8, &bulk_gradient);
  ASSERT_EQ(h.row_slopes.size(), h.weights.size());
  ASSERT_GT(bulk_gradient.norm(), 0.0);
  EXPECT_LT((h.rows.transpose() * h.row_slopes - bulk_gradient).norm(), 1e-10 * bulk_gradient.norm());

  SchurSystem system;
  form_schur_system(h, system);
  const int m = system.size();
  ASSERT_GT(m, 5);
  const Eigen::VectorXd b = schur_rhs(system, rhs);
  Eigen::VectorXd sigma(m);
  for (int k = 0; k < m; ++k) sigma[k] = h.row_slopes[system.active[k]];
  const double left = (b + whole_schur_matrix(system) * sigma).norm();
  if (verbose()) std::printf("  rows %d: |b| %.3e, |b + S sigma| %.3e\n", m, b.norm(), left);
  EXPECT_LT(left, 1e-4 * b.norm());

  SchurCholeskyStep schur;
  LinearSolveTimings schur_timings;
  const Eigen::VectorXd p_schur = schur.solve(h, rhs, nullptr, schur_timings);
  StructuredHessian without = h;
  without.row_slopes.resize(0);  // a Hessian without slopes: CG starts from 0
  LinearSolveTimings from_slopes, from_zero;
  const Eigen::VectorXd p = PcgStep(1e-8).solve(h, rhs, nullptr, from_slopes);
  const Eigen::VectorXd p_zero = PcgStep(1e-8).solve(without, rhs, nullptr, from_zero);
  if (verbose()) std::printf("  CG its from -sigma %ld, from 0 %ld\n", from_slopes.cg_iterations, from_zero.cg_iterations);
  EXPECT_EQ(from_slopes.cg_unconverged + from_zero.cg_unconverged, 0);
  EXPECT_LT(from_slopes.cg_iterations, from_zero.cg_iterations);
  for (const Eigen::VectorXd* step : {&p, &p_zero})
    EXPECT_LT((*step - p_schur).lpNorm<Eigen::Infinity>(), 1e-5 * p_schur.lpNorm<Eigen::Infinity>());
}

// BoomerAMG's aggressive coarsening (the default, optim/amg_pcg.hpp) makes a cheaper hierarchy,
// not another answer: with it the first coarse level is much smaller than HMIS alone makes it
// (0.11 against 0.38 of the rows here in 2D, 0.10 against 0.22 in 3D), and with and without it
// CG from a cold start meets a tight stop and gives CHOLMOD's Newton step to round-off. (A
// preconditioner CG cannot use, such as a forward-only Gauss-Seidel smoother, stalls CG at its
// cap here.)
TYPED_TEST(Newton, AggressiveCoarseningGivesTheCholmodStep) {
  constexpr int Dim = TypeParam::value;
  StructuredHessian h;
  Eigen::VectorXd rhs;
  // Large enough for a hierarchy of several levels (a few dozen rows is one coarse solve).
  const std::vector<int> counts = Dim == 2 ? std::vector<int>{40, 30} : std::vector<int>{12, 12, 10};
  compressed_tank_system<Dim>(2.2e9, 0.005, HessianMode::gauss_newton, h, rhs, nullptr, counts,
                              Dim == 2 ? 44 : 14);
  SchurCholeskyStep schur;
  LinearSolveTimings schur_timings;
  const Eigen::VectorXd p_schur = schur.solve(h, rhs, nullptr, schur_timings);
  SchurSystem system;
  form_schur_system(h, system);
  const int m = system.size();
  ASSERT_GT(m, 1000);
  const Eigen::VectorXd b = schur_rhs(system, rhs);
  const Eigen::SparseMatrix<double> S = whole_schur_matrix(system);
  int iterations[2];
  double coarse_ratio[2];
  for (const int levels : {0, 1}) {
    AmgPcgSettings settings;
    settings.absolute_tolerance = 1e-10 * std::sqrt(m);
    settings.aggressive_levels = levels;
    Eigen::VectorXd lambda = Eigen::VectorXd::Zero(m);
    const AmgPcgReport report = solve_amg_pcg(S, b, lambda, settings);
    iterations[levels] = report.iterations;
    ASSERT_GE(report.level_rows.size(), 2u);
    EXPECT_EQ(report.level_rows[0], m);
    coarse_ratio[levels] = static_cast<double>(report.level_rows[1]) / m;
    const Eigen::VectorXd p = schur_back_substitute(system, rhs, lambda);
    const double difference =
        (p - p_schur).lpNorm<Eigen::Infinity>() / p_schur.lpNorm<Eigen::Infinity>();
    if (verbose())
      std::printf("  aggressive levels %d: rows %d, levels %zu, first coarse level %.3f of the rows, "
                  "cg %d, residual %.2e / |b| %.2e, step diff %.2e\n",
                  levels, m, report.level_rows.size(), coarse_ratio[levels], report.iterations,
                  report.residual_norm, b.norm(), difference);
    EXPECT_TRUE(report.converged);
    EXPECT_LE((S * lambda - b).norm(), settings.absolute_tolerance);
    EXPECT_LT(difference, 1e-7);
  }
  EXPECT_LT(coarse_ratio[1], 0.6 * coarse_ratio[0]);
  EXPECT_LT(iterations[1], 2 * iterations[0] + 10);
  AmgPcgSettings negative;
  negative.absolute_tolerance = 1.0;
  negative.aggressive_levels = -1;
  Eigen::VectorXd lambda = Eigen::VectorXd::Zero(m);
  EXPECT_THROW(solve_amg_pcg(S, b, lambda, negative), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// (b) Energy decrease, feasibility, and what "converged" means.

struct DescentCase {
  double bulk_modulus;
  HessianMode mode;
  std::string linear;
  double speed;  // amplitude of the random initial velocities, m/s
  unsigned seed;
  double active_margin = 0.01;     // the solver's defaults unless a test says otherwise
  bool monotone_active_set = true;
  double model_row_weight = BulkSettings().model_row_weight;
  double monotone_row_weight = BulkSettings().monotone_row_weight;
};

/// One implicit Euler step of a random feasible state -- a jittered, slightly compressed block
/// in the corner of a box tank with walls and gravity, random velocities -- minimized by
/// projected Newton from the start the IP solver takes.
template <int Dim>
struct DescentRun {
  explicit DescentRun(const DescentCase& c)
      : world(make_tank_world<Dim>(spacing, 10, c.bulk_modulus)) {
    world.gravity = Vec<Dim>::Zero();
    world.gravity[1] = -9.81;
    x_n = corner_block<Dim>(spacing, block_counts(Dim), 0.97, 0.15, c.seed);
    std::mt19937 rng(c.seed + 1000);
    std::uniform_real_distribution<double> u(-c.speed, c.speed);
    v_n.resize(Dim, x_n.cols());
    for (int i = 0; i < v_n.size(); ++i) v_n.data()[i] = u(rng);
    world.fluid.position = x_n;
    world.fluid.velocity = v_n;
    settings.bulk.bulk_modulus = c.bulk_modulus;
    settings.hessian_mode = c.mode;
    settings.bulk.active_margin = c.active_margin;
    settings.bulk.model_row_weight = c.model_row_weight;
    settings.bulk.monotone_row_weight = c.monotone_row_weight;
    settings.monotone_active_set = c.monotone_active_set;
    potential = std::make_unique<IncrementalPotential<Dim>>(world, settings);
    potential->begin_step(x_n, v_n, dt, dt);
    // The start the IP solver takes (solvers.ip.start_point "inertial"): toward x^n + h v^n,
    // within 0.9 of the feasible step.
    const Points<Dim> toward = dt * v_n;
    const double alpha = std::min(1.0, 0.9 * potential->max_step(x_n, toward));
    x = flat<Dim>(x_n) + alpha * flat<Dim>(toward);
  }

  NewtonReport minimize(const std::string& linear, double step_tolerance,
                        ObservedProblem<Dim>& problem) {
    NewtonSettings newton_settings;
    newton_settings.record_energies = true;
    newton_settings.step_tolerance = step_tolerance;
    newton_settings.max_iterations = 100;
    newton_settings.predict_activations = true;  // as the IP solver does
    ProjectedNewton newton(newton_settings, make_newton_step_solver(linear));
    return newton.minimize(problem, x);
  }

  /// The minimizer of the same E, found from x to round-off by Newton with a model that adds
  /// no curvature the energy lacks (rows only for compressed particles: no active margin, no
  /// monotone active set), which converges superlinearly here. Empty if that fails.
  Eigen::VectorXd reference_minimizer() {
    PotentialSettings honest = settings;
    honest.hessian_mode = HessianMode::gauss_newton;
    honest.bulk.active_margin = 0;
    honest.monotone_active_set = false;
    IncrementalPotential<Dim> reference(world, honest);
    reference.begin_step(x_n, v_n, dt, dt);
    ObservedProblem<Dim> problem(reference);
    NewtonSettings newton_settings;
    newton_settings.step_tolerance = 1e-7 * spacing;
    newton_settings.max_iterations = 200;
    ProjectedNewton newton(newton_settings, make_newton_step_solver("full"));
    Eigen::VectorXd y = x;
    const NewtonReport report = newton.minimize(problem, y);
    if (!report.converged) return Eigen::VectorXd();
    return y;
  }

  static constexpr double spacing = 0.01, dt = 0.005;
  World<Dim> world;
  Points<Dim> x_n, v_n;
  PotentialSettings settings;
  std::unique_ptr<IncrementalPotential<Dim>> potential;
  Eigen::VectorXd x;
};

/// Adds the directions that switched rows on to `switched_on`.
template <int Dim>
void check_descent(const DescentCase& c, int& switched_on) {
  SCOPED_TRACE("kappa " + std::to_string(c.bulk_modulus) + " seed " + std::to_string(c.seed) +
               " linear " + c.linear);
  DescentRun<Dim> run(c);
  IncrementalPotential<Dim>& potential = *run.potential;
  ObservedProblem<Dim> problem(potential);
  // A tight tolerance (0.1 mm/s): many iterations, each of which must lower E.
  const NewtonReport report = run.minimize(c.linear, 1e-4 * run.dt, problem);
  const Eigen::VectorXd& x = run.x;

  // Every accepted iteration strictly lowers E.
  ASSERT_GE(report.energies.size(), 2u) << "no iteration accepted";
  EXPECT_GE(report.energies.size(), 4u);
  for (size_t k = 1; k < report.energies.size(); ++k)
    EXPECT_LT(report.energies[k], report.energies[k - 1]) << "iteration " << k;
  EXPECT_DOUBLE_EQ(report.final_energy, report.energies.back());
  EXPECT_DOUBLE_EQ(potential.value(as_points<Dim>(x)), report.final_energy);
  // Every iterate feasible: the ones Newton linearized at, and the result.
  ASSERT_FALSE(problem.iterate_energies.empty());
  for (size_t k = 0; k < problem.iterate_energies.size(); ++k) {
    EXPECT_TRUE(std::isfinite(problem.iterate_energies[k])) << "iterate " << k;
    EXPECT_GT(problem.iterate_distances[k], 0.0) << "iterate " << k;
  }
  EXPECT_TRUE(std::isfinite(report.final_energy));
  EXPECT_GT(potential.min_boundary_distance(as_points<Dim>(x)), 0.0);
  // The recorded energies are the iterates' energies, in order.
  for (size_t k = 0; k < std::min(problem.iterate_energies.size(), report.energies.size()); ++k)
    EXPECT_DOUBLE_EQ(problem.iterate_energies[k], report.energies[k]);
  // And the minimization did its job: E fell, and so did the gradient.
  EXPECT_LT(report.final_energy, report.energies.front());
  Eigen::VectorXd g;
  potential.gradient(as_points<Dim>(x), g);
  EXPECT_LT(g.norm(), 1e-2 * problem.gradient_norms.front());
  if (verbose())
    std::printf("  kappa %.1e seed %u: %d its (cap %d), %d backtracks, %d switched on, |g| %.3e -> %.3e\n",
                c.bulk_modulus, c.seed, report.iterations, report.hit_cap, report.backtracks,
                report.activated_directions, problem.gradient_norms.front(), g.norm());
  switched_on += report.activated_directions;
}

TYPED_TEST(Newton, EveryIterationLowersTheEnergyAndStaysFeasible) {
  constexpr int Dim = TypeParam::value;
  const std::vector<DescentCase> cases = {
      {1e6, HessianMode::gauss_newton, "schur", 0.5, 1},
      {1e6, HessianMode::gauss_newton, "full", 1.0, 2},
      {1e6, HessianMode::projected, "full", 0.5, 3},
      {1e6, HessianMode::lumped, "schur", 0.5, 4},
      {2.2e9, HessianMode::gauss_newton, "schur", 0.5, 5},
      {2.2e9, HessianMode::lumped, "schur", 2.0, 6},
  };
  int switched_on = 0;
  for (const DescentCase& c : cases) check_descent<Dim>(c, switched_on);
  // The invariants hold with rows switched on along the steps (and the cases do switch some).
  EXPECT_GT(switched_on, 0);
}

/// Runs Newton to the IP solver's default bound and measures how far from the minimizer it
/// stopped: (gradient ratio to the start, distance in the infinity norm, tolerance).
template <int Dim>
std::tuple<double, double, double> stop_quality(const DescentCase& c, bool& converged) {
  DescentRun<Dim> run(c);
  ObservedProblem<Dim> problem(*run.potential);
  // The IP solver's bound: velocity_tolerance 0.01 of max(h g, characteristic speed).
  const double speed = std::max(run.v_n.colwise().norm().maxCoeff(), std::sqrt(2 * 9.81 * 0.06));
  const double tolerance = 0.01 * speed * run.dt;
  const NewtonReport report = run.minimize(c.linear, tolerance, problem);
  converged = report.converged;
  if (!converged) return {0, 0, tolerance};
  Eigen::VectorXd g;
  run.potential->gradient(as_points<Dim>(run.x), g);
  const double ratio = g.norm() / problem.gradient_norms.front();
  const Eigen::VectorXd minimizer = run.reference_minimizer();
  EXPECT_GT(minimizer.size(), 0) << "the reference minimization did not converge";
  const double distance =
      minimizer.size() ? (run.x - minimizer).template lpNorm<Eigen::Infinity>() : 1e300;
  if (verbose())
    std::printf("  margin %.3f monotone %d seed %u: %d its, |g| ratio %.1e, distance %.1e (tol %.1e)\n",
                c.active_margin, c.monotone_active_set, c.seed, report.iterations, ratio, distance,
                tolerance);
  return {ratio, distance, tolerance};
}

TYPED_TEST(Newton, ConvergedMeansTheGradientIsSmall) {
  // With the exact Gauss-Newton active set (rows only for compressed particles), a stop on
  // |p|_inf below the IP solver's bound means the gradient is far below its start and the
  // result is within a few tolerances of the minimizer.
  constexpr int Dim = TypeParam::value;
  for (unsigned seed : {1u, 2u, 4u}) {
    const DescentCase c{1e6, seed == 4 ? HessianMode::lumped : HessianMode::gauss_newton, "schur",
                        0.5, seed, 0.0, false};
    SCOPED_TRACE("seed " + std::to_string(seed));
    bool converged = false;
    const auto [ratio, distance, tolerance] = stop_quality<Dim>(c, converged);
    ASSERT_TRUE(converged);
    EXPECT_LT(ratio, 1e-3);
    EXPECT_LT(distance, 3 * tolerance);
  }
}

TYPED_TEST(Newton, DefaultActiveSetStopsWithinBoundedDistance) {
  // The defaults keep rows for particles just outside the active set (J < 1 + margin) and for
  // particles that were compressed earlier in the step. Their curvature is not in the energy:
  // at the full rank-one weight, h^2 kappa V0 |dJ|^2 (~250 times the particle's mass here),
  // it damped Newton's steps on those particles so much that the stop came 10-22 tolerances
  // from the minimizer, the gradient at 1.5e-3-3.6e-3 of its start. At the default weights
  // (BulkSettings: 0.05 in the margin, 0.01 for rows only the monotone set keeps) the rows
  // still stop the chatter; measured: 0.5-2.8 tolerances, inside the same bound as the exact
  // active set above. The same cases at the full weight are the contrast: the bound must
  // separate the two.
  constexpr int Dim = TypeParam::value;
  double farthest_at_full_weight = 0;
  for (unsigned seed : {1u, 2u, 4u}) {
    DescentCase c{1e6, seed == 4 ? HessianMode::lumped : HessianMode::gauss_newton, "schur", 0.5, seed};
    SCOPED_TRACE("seed " + std::to_string(seed));
    bool converged = false;
    const auto [ratio, distance, tolerance] = stop_quality<Dim>(c, converged);
    ASSERT_TRUE(converged);
    EXPECT_LT(ratio, 1e-3);
    EXPECT_LT(distance, 3 * tolerance);
    c.model_row_weight = c.monotone_row_weight = 1;
    const auto [full_ratio, full_distance, full_tolerance] = stop_quality<Dim>(c, converged);
    ASSERT_TRUE(converged);
    farthest_at_full_weight = std::max(farthest_at_full_weight, full_distance / full_tolerance);
  }
  EXPECT_GT(farthest_at_full_weight, 3);
}

// ---------------------------------------------------------------------------------------------
// (c), (d): whole IP steps through the solver the run command uses.

template <int Dim>
Scene tank_scene(double spacing, const std::vector<double>& block_min,
                 const std::vector<double>& block_max, double tank, bool gravity,
                 double bulk_modulus) {
  Scene scene;
  scene.file = "test_newton";
  scene.name = "test_newton";
  scene.dimension = Dim;
  scene.particle_spacing = spacing;
  scene.fluid.bulk_modulus = bulk_modulus;
  if (gravity) {
    scene.gravity.assign(Dim, 0.0);
    scene.gravity[1] = -9.81;
  }
  FluidBlock block;
  block.min = block_min;
  block.max = block_max;
  scene.blocks.push_back(block);
  ColliderSpec box;
  box.type = "box";
  box.min.assign(Dim, 0.0);
  box.max.assign(Dim, tank);
  scene.colliders.push_back(box);
  return scene;
}

TYPED_TEST(Newton, ParticleAtRestStaysAtRest) {
  constexpr int Dim = TypeParam::value;
  const double s = 0.01, dt = 0.01;
  // One lattice point at the tank's centre, far (> r_s) from every wall; gravity off.
  const Scene scene = tank_scene<Dim>(s, std::vector<double>(Dim, 0.045),
                                      std::vector<double>(Dim, 0.055), 0.1, false, 2.2e9);
  World<Dim> world = build_world<Dim>(scene);
  ASSERT_EQ(world.fluid.size(), 1);
  const Points<Dim> x0 = world.fluid.position;
  auto solver = make_solver<Dim>("ip", world, scene, dt);
  for (int step = 0; step < 3; ++step) {
    const StepResult r = solver->step(step * dt, dt);
    ASSERT_FALSE(r.failed) << r.message;
    EXPECT_TRUE(r.finite);
    EXPECT_LT((world.fluid.position - x0).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_EQ(world.fluid.velocity.cwiseAbs().maxCoeff(), 0.0);
    EXPECT_EQ(r.penetrations, 0);
  }
}

TYPED_TEST(Newton, HybridStartReachesTheNonlinearMinimum) {
  // solvers.ip.bulk_model = "hybrid": the linearized model is minimized first and the
  // nonlinear Newton starts from its solution. Both solve the same nonlinear E to the same
  // stop rule, so a block falling in a tank ends where the nonlinear model puts it, and the
  // pre-solve was used (iterations counted, no fallback to the inertial start). Rows only
  // for compressed particles: with them the stop is within a few tolerances of the minimizer
  // (ConvergedMeansTheGradientIsSmall), so the two runs differ by a few tolerances only.
  constexpr int Dim = TypeParam::value;
  const double s = 0.01, dt = 0.005;
  const int cells = Dim == 2 ? 6 : 3;
  Scene scene = tank_scene<Dim>(s, std::vector<double>(Dim, 0.0), std::vector<double>(Dim, cells * s),
                                2 * cells * s, true, 1e6);
  scene.ip.active_margin = 0;
  scene.ip.monotone_active_set = false;
  auto run = [&](IpBulkModel model, nlohmann::json& summary) {
    scene.ip.bulk_model = model;
    World<Dim> world = build_world<Dim>(scene);
    auto solver = make_solver<Dim>("ip", world, scene, dt);
    for (int step = 0; step < 4; ++step) {
      const StepResult r = solver->step(step * dt, dt);
      EXPECT_FALSE(r.failed) << r.message;
      EXPECT_EQ(r.penetrations, 0);
    }
    solver->add_summary(summary);
    return Points<Dim>(world.fluid.position);
  };
  nlohmann::json nonlinear_summary, hybrid_summary;
  const Points<Dim> nonlinear = run(IpBulkModel::nonlinear, nonlinear_summary);
  const Points<Dim> hybrid = run(IpBulkModel::hybrid, hybrid_summary);
  EXPECT_EQ(nonlinear_summary["presolve_iterations"], 0);
  EXPECT_GE(hybrid_summary["presolve_iterations"].get<long>(), 4);
  EXPECT_EQ(hybrid_summary["presolve_fallbacks"], 0);
  EXPECT_GT(hybrid_summary["newton_iterations_total"].get<long>(), hybrid_summary["presolve_iterations"].get<long>());
  EXPECT_LT((hybrid - nonlinear).cwiseAbs().maxCoeff(), 0.01 * s);
}

TYPED_TEST(Newton, CalibratedLatticeAtRestStaysAtRest) {
  // A tank filled with the lattice, gravity off: with the calibrated mass and boundary volumes
  // every particle has rho0 (docs/design.md §2a), so nothing moves -- to round-off.
  constexpr int Dim = TypeParam::value;
  const double s = 0.01, dt = 0.01;
  const int cells = Dim == 2 ? 8 : 4;
  const Scene scene = tank_scene<Dim>(s, std::vector<double>(Dim, 0.0),
                                      std::vector<double>(Dim, cells * s), cells * s, false, 2.2e9);
  World<Dim> world = build_world<Dim>(scene);
  const Points<Dim> x0 = world.fluid.position;
  auto solver = make_solver<Dim>("ip", world, scene, dt);
  const StepResult r = solver->step(0, dt);
  ASSERT_FALSE(r.failed) << r.message;
  EXPECT_LT(r.max_density_error, 1e-12);
  EXPECT_LT((world.fluid.position - x0).cwiseAbs().maxCoeff(), 1e-10 * s);
  EXPECT_LT(world.fluid.velocity.cwiseAbs().maxCoeff(), 1e-10 * s / dt);
}

TYPED_TEST(Newton, BarrierStopsAParticleThrownAtAWall) {
  constexpr int Dim = TypeParam::value;
  const double s = 0.01, dt = 0.01;
  const Scene scene = tank_scene<Dim>(s, std::vector<double>(Dim, 0.045),
                                      std::vector<double>(Dim, 0.055), 0.1, true, 2.2e9);
  // At 1000 m/s (x_tilde 10 m beyond the floor), straight down and into a corner.
  std::vector<Vec<Dim>> throws;
  Vec<Dim> down = Vec<Dim>::Zero();
  down[1] = -1000;
  throws.push_back(down);
  throws.push_back(Vec<Dim>::Constant(-1000));
  throws.push_back(Vec<Dim>::Constant(3000));
  for (const Vec<Dim>& v : throws) {
    World<Dim> world = build_world<Dim>(scene);
    ASSERT_EQ(world.fluid.size(), 1);
    world.fluid.velocity.col(0) = v;
    auto solver = make_solver<Dim>("ip", world, scene, dt);
    for (int step = 0; step < 3; ++step) {
      const StepResult r = solver->step(step * dt, dt);
      ASSERT_FALSE(r.failed) << r.message;
      ASSERT_TRUE(world.fluid.position.allFinite());
      const double d = world.colliders[0].distance(world.fluid.position.col(0), (step + 1) * dt);
      EXPECT_GT(d, 0.0) << "step " << step;
      EXPECT_EQ(r.penetrations, 0);
    }
  }

  // The same throw minimized to a tight tolerance: the minimizer sits in the barrier's zone
  // (where h^2 kappa_b b'(d) balances the inertia of a 10 m overshoot), strictly inside.
  World<Dim> world = build_world<Dim>(scene);
  world.fluid.velocity.col(0) = down;
  PotentialSettings settings;
  IncrementalPotential<Dim> potential(world, settings);
  potential.begin_step(world.fluid.position, world.fluid.velocity, dt, dt);
  ObservedProblem<Dim> problem(potential);
  Eigen::VectorXd x = flat<Dim>(world.fluid.position);
  NewtonSettings newton_settings;
  newton_settings.step_tolerance = 1e-12;
  newton_settings.max_iterations = 200;
  newton_settings.record_energies = true;
  ProjectedNewton newton(newton_settings, make_newton_step_solver("schur"));
  const NewtonReport report = newton.minimize(problem, x);
  const double d = potential.min_boundary_distance(as_points<Dim>(x));
  if (verbose()) std::printf("  thrown: %d its, d = %.3e m\n", report.iterations, d);
  EXPECT_GT(d, 0.0);
  EXPECT_LT(d, potential.barrier_distance());
  for (double dk : problem.iterate_distances) EXPECT_GT(dk, 0.0);
  for (size_t k = 1; k < report.energies.size(); ++k)
    EXPECT_LT(report.energies[k], report.energies[k - 1]);
}

// ---------------------------------------------------------------------------------------------
// (e) The feasible-step bound.

/// Distance along the ray p + s dp at time t.
template <int Dim>
double ray_distance(const Collider<Dim>& c, const Vec<Dim>& p, const Vec<Dim>& dp, double s,
                    double t) {
  return c.distance(Vec<Dim>(p + s * dp), t);
}

/// The first s > 0 where the distance reaches 0, by a scan of [0, s_max] (plus an extra
/// sample point `hint`) for a first non-positive sample, then bisection; inf if none.
template <int Dim>
double first_contact_by_bisection(const Collider<Dim>& c, const Vec<Dim>& p, const Vec<Dim>& dp,
                                  double t, double s_max, double hint) {
  std::vector<double> samples;
  const int n = 4096;
  for (int k = 1; k <= n; ++k) samples.push_back(s_max * k / n);
  if (hint > 0 && hint < s_max) samples.push_back(hint);
  std::sort(samples.begin(), samples.end());
  double lo = 0, hi = -1;
  for (double sk : samples) {
    if (ray_distance(c, p, dp, sk, t) <= 0) {
      hi = sk;
      break;
    }
    lo = sk;
  }
  if (hi < 0) return std::numeric_limits<double>::infinity();
  for (int k = 0; k < 200 && hi - lo > 1e-16 * hi; ++k) {
    const double mid = 0.5 * (lo + hi);
    (ray_distance(c, p, dp, mid, t) > 0 ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

template <int Dim>
void check_max_step(const Collider<Dim>& c, unsigned seed, int* finite_count, int* infinite_count) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(0, 1);
  std::normal_distribution<double> normal(0, 1);
  const double t = 0.1;
  const double size = 1.0;  // the scene is about [-1, 2]^Dim
  for (int trial = 0; trial < 300; ++trial) {
    // A feasible point.
    Vec<Dim> p;
    do {
      for (int d = 0; d < Dim; ++d) p[d] = -1 + 3 * unit(rng);
    } while (!(c.distance(p, t) > 1e-6));
    Vec<Dim> dp;
    for (int d = 0; d < Dim; ++d) dp[d] = normal(rng);
    dp *= std::pow(10.0, -2 + 3 * unit(rng));  // lengths 0.01 .. 10
    const double alpha = c.max_step(p, dp, t);
    // The sphere's closest approach along the ray (where a grazing dip is deepest).
    double hint = 0;
    if (c.type == ColliderType::sphere)
      hint = -(p - c.center - c.velocity * t).dot(dp) / dp.squaredNorm();
    // Scan 20 scene sizes along the ray, or beyond a far contact (a ray nearly parallel to a
    // plane) so that the scan can confirm or refute it.
    double s_max = 20 * size / dp.norm();
    if (std::isfinite(alpha)) s_max = std::max(s_max, 2 * alpha);
    const double reference = first_contact_by_bisection(c, p, dp, t, s_max, hint);
    if (std::isinf(reference)) {
      EXPECT_TRUE(std::isinf(alpha)) << "trial " << trial << ": alpha " << alpha;
      ++*infinite_count;
      continue;
    }
    ++*finite_count;
    EXPECT_NEAR(alpha, reference, 1e-9 * reference) << "trial " << trial;
    // Feasible just short of alpha, on the surface at alpha.
    EXPECT_GT(ray_distance(c, p, dp, (1 - 1e-9) * alpha, t), 0.0);
    EXPECT_NEAR(ray_distance(c, p, dp, alpha, t), 0.0, 1e-12 * size);
  }
}

TYPED_TEST(Newton, MaxStepMatchesBisection) {
  constexpr int Dim = TypeParam::value;
  Collider<Dim> box;
  box.type = ColliderType::box_container;
  box.min = Vec<Dim>::Constant(-0.5);
  box.max = Vec<Dim>::Constant(1.5);
  box.max[0] = 1.0;
  box.velocity = Vec<Dim>::Constant(0.3);
  Collider<Dim> sphere;
  sphere.type = ColliderType::sphere;
  sphere.center = Vec<Dim>::Constant(0.5);
  sphere.radius = 0.6;
  sphere.velocity = Vec<Dim>::Constant(-0.2);
  Collider<Dim> half_space;
  half_space.type = ColliderType::half_space;
  Vec<Dim> n = Vec<Dim>::Ones();
  n[0] = 3;
  half_space.normal = n.normalized();
  half_space.point = Vec<Dim>::Constant(0.2);
  half_space.velocity = Vec<Dim>::Constant(0.5);

  int finite = 0, infinite = 0;
  check_max_step(box, 1, &finite, &infinite);
  EXPECT_EQ(infinite, 0);  // every ray leaves a box
  finite = infinite = 0;
  check_max_step(sphere, 2, &finite, &infinite);
  EXPECT_GT(finite, 10);  // both kinds of ray are exercised
  EXPECT_GT(infinite, 10);
  finite = infinite = 0;
  check_max_step(half_space, 3, &finite, &infinite);
  EXPECT_GT(finite, 10);
  EXPECT_GT(infinite, 10);

  // Degenerate directions: no motion, and motion along a wall or away from the sphere.
  const Vec<Dim> inside = Vec<Dim>::Constant(0.2);
  EXPECT_TRUE(std::isinf(box.max_step(inside, Vec<Dim>::Zero(), 0)));
  EXPECT_TRUE(std::isinf(sphere.max_step(Vec<Dim>::Constant(1.5), Vec<Dim>::Constant(1), 0)));
  EXPECT_TRUE(std::isinf(half_space.max_step(Vec<Dim>::Constant(1.0), half_space.normal, 0)));
}

TYPED_TEST(Newton, PotentialMaxStepIsTheFirstContactOfAnyParticle) {
  // The line search's filter on a whole configuration: x + alpha p is feasible just short of
  // alpha = potential.max_step(x, p) and infeasible just beyond it.
  constexpr int Dim = TypeParam::value;
  const double s = 0.01;
  World<Dim> world = make_tank_world<Dim>(s, 12, 1e6);
  Collider<Dim> sphere;
  sphere.type = ColliderType::sphere;
  sphere.center = Vec<Dim>::Constant(9 * s);
  sphere.radius = 1.5 * s;
  world.colliders.push_back(sphere);
  const Points<Dim> x = corner_block<Dim>(s, block_counts(Dim), 1.0, 0.1, 9);
  world.fluid.position = x;
  world.fluid.velocity = Points<Dim>::Zero(Dim, x.cols());
  IncrementalPotential<Dim> potential(world, PotentialSettings{});
  potential.begin_step(x, world.fluid.velocity, 0.01, 0.01);
  ASSERT_TRUE(std::isfinite(potential.value(x)));
  std::mt19937 rng(10);
  std::normal_distribution<double> normal(0, 1);
  for (int trial = 0; trial < 20; ++trial) {
    Points<Dim> p(Dim, x.cols());
    for (int i = 0; i < p.size(); ++i) p.data()[i] = 0.05 * normal(rng);
    const double alpha = potential.max_step(x, p);
    ASSERT_TRUE(std::isfinite(alpha));
    EXPECT_TRUE(std::isfinite(potential.value(x + (1 - 1e-9) * alpha * p))) << "trial " << trial;
    EXPECT_FALSE(std::isfinite(potential.value(x + (1 + 1e-9) * alpha * p))) << "trial " << trial;
  }
}

}  // namespace
}  // namespace ipsph

namespace ipsph {
namespace {

TYPED_TEST(Newton, LbfgsReachesTheSameMinimumAsNewton) {
  // The NLopt L-BFGS comparison minimizer works on the same E and grad E: from the IP
  // solver's start it must reach Newton's minimum (to a small fraction of the energy drop)
  // and stay feasible. kappa = 1e5: L-BFGS has no Hessian and needs many evaluations at
  // water stiffness; this checks the plumbing, not its speed.
  constexpr int Dim = TypeParam::value;
  DescentCase c{1e5, HessianMode::gauss_newton, "schur", 0.5, 7, 0.0, false};
  DescentRun<Dim> run(c);
  const Eigen::VectorXd start = run.x;
  const Eigen::VectorXd minimizer = run.reference_minimizer();
  ASSERT_GT(minimizer.size(), 0);
  ObservedProblem<Dim> problem(*run.potential);
  const double e_start = problem.value(start);
  const double e_min = problem.value(minimizer);
  ASSERT_LT(e_min, e_start);
  Eigen::VectorXd x = start;
  LbfgsSettings settings;
  settings.step_tolerance = 1e-9 * run.spacing;
  settings.max_evaluations = 20000;
  const LbfgsReport report = minimize_lbfgs(problem, x, settings);
  EXPECT_TRUE(report.converged) << report.result;
  const double e = problem.value(x);
  ASSERT_TRUE(std::isfinite(e));
  EXPECT_GT(run.potential->min_boundary_distance(as_points<Dim>(x)), 0.0);
  EXPECT_LT((e - e_min) / (e_start - e_min), 1e-4) << report.evaluations << " evaluations";
}

}  // namespace
}  // namespace ipsph

namespace ipsph {
namespace {

TYPED_TEST(Newton, DensityFilterCountsOnlyTheCompressedPartOfADensity) {
  // The stop's density filter (IncrementalPotential::max_density_change). With a
  // compression-only bulk energy a density below rho0 carries no energy and no reported
  // compression: two lone particles drawn together change their densities by far more than
  // 1e-3 rho0 and the filter must see no change; with the energy on both sides (or the lumped
  // and projected models, whose free particles carry their neighbours' pair curvature) it must
  // see all of it.
  // A density that crosses rho0 counts with its part above rho0 only. On a compressed block
  // (above rho0 before and after) every setting agrees.
  constexpr int Dim = TypeParam::value;
  const double s = 0.01;
  World<Dim> world = make_tank_world<Dim>(s, 16, 2.2e9);
  const Points<Dim> block = corner_block<Dim>(s, block_counts(Dim), 0.95, 0.0, 3);
  const Points<Dim> cluster = testing_support::lattice<Dim>(3, 1.1 * s, 11 * s);  // 3^Dim, mid-tank
  const int a = static_cast<int>(block.cols()), b = a + 1, c0 = a + 2;
  const int centre = c0 + static_cast<int>(cluster.cols()) / 2;
  Points<Dim> x(Dim, a + 2 + cluster.cols());
  x.leftCols(a) = block;
  x.col(a) = Vec<Dim>::Constant(3 * s);  // beyond the support of the block and the cluster
  x(1, a) = 12 * s;
  x.col(b) = x.col(a);
  x(0, b) += 1.5 * s;
  x.rightCols(cluster.cols()) = cluster;
  world.fluid.position = x;
  world.fluid.velocity = Points<Dim>::Zero(Dim, x.cols());

  Points<Dim> together = Points<Dim>::Zero(Dim, x.cols());
  together(0, b) = -0.4 * s;  // b toward a
  Points<Dim> squeeze = Points<Dim>::Zero(Dim, x.cols());
  squeeze.leftCols(a) = -0.01 * block;  // the block toward the corner, 1 %
  Points<Dim> crush = Points<Dim>::Zero(Dim, x.cols());  // the cluster toward its centre
  for (int i = c0; i < x.cols(); ++i) crush.col(i) = -0.3 * (x.col(i) - x.col(centre));

  struct Case { bool compression_only; HessianMode mode; };
  const Case cases[4] = {{true, HessianMode::gauss_newton}, {false, HessianMode::gauss_newton},
                         {true, HessianMode::lumped}, {true, HessianMode::projected}};
  double lone[4], squeezed[4], crushed[4];
  const double rho0 = world.rest_density;
  double crossing = 0;  // the centre's part above rho0 after the crush, / rho0
  for (int k = 0; k < 4; ++k) {
    PotentialSettings settings;
    settings.bulk.bulk_modulus = world.bulk_modulus;
    settings.bulk.compression_only = cases[k].compression_only;
    settings.hessian_mode = cases[k].mode;
    IncrementalPotential<Dim> potential(world, settings);
    potential.begin_step(x, world.fluid.velocity, 0.001, 0.001);
    const std::vector<double> rho = potential.state_at(x).density;
    const std::vector<double> rho_together = potential.state_at(x + together).density;
    const std::vector<double> rho_squeezed = potential.state_at(x + squeeze).density;
    const std::vector<double> rho_crushed = potential.state_at(x + crush).density;
    // Preconditions: the lone pair stays expanded and changes by much more than the
    // tolerance; part of the block is compressed before and after the squeeze; the
    // cluster's centre crosses rho0.
    for (int i : {a, b}) {
      ASSERT_LT(rho_together[i], 0.9 * rho0);
      ASSERT_GT(std::abs(rho_together[i] - rho[i]), 1e-2 * rho0);
    }
    // The block's largest change is on a compressed particle (so that every setting sees it).
    double inside = 0, outside = 0;
    for (int i = 0; i < a; ++i) {
      const double change = std::abs(rho_squeezed[i] - rho[i]);
      if (rho[i] > rho0 && rho_squeezed[i] > rho0) inside = std::max(inside, change);
      else outside = std::max(outside, change);
    }
    ASSERT_GT(inside, 1e-3 * rho0);
    ASSERT_GT(inside, outside);
    ASSERT_LT(rho[centre], 0.99 * rho0);
    ASSERT_GT(rho_crushed[centre], 1.01 * rho0);
    crossing = rho_crushed[centre] / rho0 - 1;
    lone[k] = potential.max_density_change(x, together);
    squeezed[k] = potential.max_density_change(x, squeeze);
    crushed[k] = potential.max_density_change(x, crush);
  }
  EXPECT_EQ(lone[0], 0.0) << "a density that stays below rho0 must not hold the stop";
  EXPECT_GT(lone[1], 1e-2);
  EXPECT_EQ(lone[2], lone[1]) << "the lumped model counts every density";
  EXPECT_EQ(lone[3], lone[1]) << "the projected model counts every density";
  EXPECT_GT(squeezed[0], 1e-3);
  EXPECT_NEAR(squeezed[0], squeezed[1], 1e-12);
  EXPECT_NEAR(squeezed[0], squeezed[2], 1e-12);
  EXPECT_NEAR(squeezed[0], squeezed[3], 1e-12);
  // The crossing density counts from rho0: at least the centre's part above it, and less
  // than the whole change the other settings see.
  EXPECT_GE(crushed[0], crossing - 1e-12);
  EXPECT_LT(crushed[0], crushed[1]);
  EXPECT_EQ(crushed[2], crushed[1]);
  EXPECT_EQ(crushed[3], crushed[1]);
}

}  // namespace
}  // namespace ipsph
