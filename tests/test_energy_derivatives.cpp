// Derivative checks of every energy term (docs/design.md §1) and of the incremental potential: one
// generic check, written once, compares the gradient with central differences of value() and
// the exact Hessian (HessianMode::exact, assembled densely from the structured parts
// blocks + R^T diag(w) R + extra) with central differences of the gradient. Every term is
// checked in 2D and 3D on small jittered configurations inside a box with boundary samples,
// with particles near walls (d < d_hat), compressed particles (J < 1) and free-surface
// particles (J > 1). The neighbour lists are rebuilt at every perturbed point.

#include <gtest/gtest.h>
#include <omp.h>

#include <Eigen/Dense>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

#include "tests/tank_world.hpp"
#include "energy/barrier_energy.hpp"
#include "energy/bulk_energy.hpp"
#include "energy/linearized_bulk_energy.hpp"
#include "energy/incremental_potential.hpp"
#include "energy/inertia_energy.hpp"
#include "energy/particle_state.hpp"
#include "sph/sampling.hpp"
#include "sph/world.hpp"

namespace ipsph {
namespace {

using testing_support::as_points;
using testing_support::flat;
using testing_support::dense_hessian;

// ---------------------------------------------------------------------------------------------
// The generic check.

/// A function of the flat (Dim N) positions with its gradient and dense Hessian.
struct Differentiable {
  std::function<double(const Eigen::VectorXd&)> value;
  std::function<Eigen::VectorXd(const Eigen::VectorXd&)> gradient;
  std::function<Eigen::MatrixXd(const Eigen::VectorXd&)> hessian;
};

struct DerivativeErrors {
  double value = 0;
  double gradient_norm = 0;      // |g|_inf
  double gradient_error = 0;     // |g - g_fd|_inf / |g|_inf
  int gradient_active = 0;       // components with |g_k| > 1e-3 |g|_inf
  double hessian_norm = 0;       // max |H_kl|
  double hessian_error = 0;      // max |H - H_fd| / max(|H|, |H_fd|)
  double hessian_asymmetry = 0;  // max |H - H^T| / max |H|
};

/// Central differences with step `step` of value (for the gradient) and of the gradient (for
/// the Hessian), at x.
DerivativeErrors check_derivatives(const Differentiable& f, const Eigen::VectorXd& x, double step) {
  DerivativeErrors out;
  const int n = static_cast<int>(x.size());
  out.value = f.value(x);
  const Eigen::VectorXd g = f.gradient(x);
  const Eigen::MatrixXd H = f.hessian(x);
  Eigen::VectorXd g_fd(n);
  Eigen::MatrixXd H_fd(n, n);
  for (int k = 0; k < n; ++k) {
    Eigen::VectorXd plus = x, minus = x;
    plus[k] += step;
    minus[k] -= step;
    const double h = plus[k] - minus[k];  // the step as represented
    g_fd[k] = (f.value(plus) - f.value(minus)) / h;
    H_fd.col(k) = (f.gradient(plus) - f.gradient(minus)) / h;
  }
  out.gradient_norm = g.lpNorm<Eigen::Infinity>();
  out.gradient_error = out.gradient_norm > 0
                           ? (g - g_fd).lpNorm<Eigen::Infinity>() / out.gradient_norm
                           : (g_fd.lpNorm<Eigen::Infinity>() > 0 ? 1.0 : 0.0);
  for (int k = 0; k < n; ++k) out.gradient_active += std::abs(g[k]) > 1e-3 * out.gradient_norm;
  out.hessian_norm = H.cwiseAbs().maxCoeff();
  const double scale = std::max(out.hessian_norm, H_fd.cwiseAbs().maxCoeff());
  out.hessian_error = scale > 0 ? (H - H_fd).cwiseAbs().maxCoeff() / scale : 0.0;
  out.hessian_asymmetry =
      out.hessian_norm > 0 ? (H - H.transpose()).cwiseAbs().maxCoeff() / out.hessian_norm : 0.0;
  return out;
}

constexpr double gradient_tolerance = 1e-6;
constexpr double hessian_tolerance = 1e-6;

/// The assertions every term must pass. A derivative test never passes on a zero gradient:
/// |g| must stand far above the round-off floor of the differences (eps |E| / step) and
/// several components must carry it.
void expect_derivatives_match(const DerivativeErrors& e, double step, int dim,
                              bool zero_hessian = false) {
  const double noise_floor = 1e-16 * std::abs(e.value) / step;
  if (std::getenv("IPSPH_TEST_VERBOSE"))
    std::printf("  |g| %.3e  g err %.2e  active %d  |H| %.3e  H err %.2e  asym %.1e  floor %.1e\n",
                e.gradient_norm, e.gradient_error, e.gradient_active, e.hessian_norm,
                e.hessian_error, e.hessian_asymmetry, noise_floor);
  EXPECT_GT(e.gradient_norm, 0.0);
  EXPECT_GT(e.gradient_norm, 1e6 * noise_floor) << "gradient at the round-off floor";
  EXPECT_GE(e.gradient_active, 2 * dim) << "only a few components of the gradient are non-zero";
  EXPECT_LT(e.gradient_error, gradient_tolerance) << "|g| = " << e.gradient_norm;
  if (zero_hessian) {
    EXPECT_EQ(e.hessian_norm, 0.0);
  } else {
    EXPECT_GT(e.hessian_norm, 0.0);
  }
  EXPECT_LT(e.hessian_error, hessian_tolerance) << "max |H| = " << e.hessian_norm;
  EXPECT_LT(e.hessian_asymmetry, 1e-12);
}

// ---------------------------------------------------------------------------------------------
// Configurations.



constexpr double spacing = 0.01;
constexpr int tank_cells = 8;  // the tank is tank_cells * spacing wide in every direction

/// A tank [0, 8 s]^Dim with two layers of boundary samples (the fluid lattice continued, with
/// the particle rest volume), cubic spline with r_s = 2 s, calibrated mass.
template <int Dim>
World<Dim> make_tank_world(KernelType kernel = KernelType::cubic_spline) {
  return testing_support::tank_world<Dim>(spacing, tank_cells, 1e6, kernel);
}

/// A lattice block in the tank's lower corner, spacing compression * s, each particle
/// jittered uniformly by +-jitter * s per axis: the lowest layers sit within d_hat = s / 2 of
/// the walls, the interior is compressed (J < 1) and the upper layers are free surface (J > 1).
template <int Dim>
Points<Dim> corner_block(double compression, double jitter, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-jitter, jitter);
  const Eigen::Matrix<int, 3, 1> counts =
      Dim == 2 ? Eigen::Matrix<int, 3, 1>(6, 7, 1) : Eigen::Matrix<int, 3, 1>(4, 4, 3);
  std::vector<Vec<Dim>> points;
  for (int k = 0; k < counts[2]; ++k)
    for (int j = 0; j < counts[1]; ++j)
      for (int i = 0; i < counts[0]; ++i) {
        const int idx[3] = {i, j, k};
        Vec<Dim> p;
        for (int d = 0; d < Dim; ++d) p[d] = spacing * (compression * (idx[d] + 0.5) + u(rng));
        points.push_back(p);
      }
  Points<Dim> x(Dim, static_cast<int>(points.size()));
  for (size_t i = 0; i < points.size(); ++i) x.col(i) = points[i];
  return x;
}

template <int Dim>
Vec<Dim> random_unit(std::mt19937& rng) {
  std::normal_distribution<double> n(0, 1);
  Vec<Dim> v;
  for (int d = 0; d < Dim; ++d) v[d] = n(rng);
  return v.normalized();
}

/// Moves every particle closer than 0.15 d_hat to the collider (or inside it) out along the
/// distance gradient to a distance uniform in (0.15, 0.95) d_hat, then appends `extra`
/// particles at such distances: the configuration is feasible and has several particles in
/// the barrier's active zone, none so close that the barrier's curvature swamps the check.
template <int Dim>
Points<Dim> place_near(const Collider<Dim>& c, const Points<Dim>& start, double d_hat, double time,
                       int extra, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> target(0.15 * d_hat, 0.95 * d_hat), unit(0, 1);
  std::vector<Vec<Dim>> points;
  auto push_out = [&](Vec<Dim> p, int face) {
    // Distance to one face (the nearest if face < 0) set to a random target.
    for (int pass = 0; pass < 4; ++pass) {
      int f = face;
      if (f < 0) {
        double best = std::numeric_limits<double>::infinity();
        for (int g = 0; g < c.face_count(); ++g) {
          const double d = c.distance(g, p, time);
          if (d < best) {
            best = d;
            f = g;
          }
        }
      }
      Vec<Dim> grad;
      const double d = c.distance(f, p, time, &grad);
      if (face < 0 && d >= 0.15 * d_hat) break;
      p += (target(rng) - d) * grad;
      if (face >= 0) break;
    }
    return p;
  };
  for (int i = 0; i < start.cols(); ++i) points.push_back(push_out(start.col(i), -1));
  const Vec<Dim> lo = start.rowwise().minCoeff(), hi = start.rowwise().maxCoeff();
  for (int k = 0; k < extra; ++k) {
    Vec<Dim> p;
    if (c.type == ColliderType::sphere) {
      p = c.center + c.velocity * time + (c.radius + target(rng)) * random_unit<Dim>(rng);
    } else {
      for (int d = 0; d < Dim; ++d) p[d] = lo[d] + unit(rng) * (hi[d] - lo[d]);
      const int face = c.type == ColliderType::box_container ? k % c.face_count() : 0;
      if (c.type == ColliderType::box_container) {
        // Clear of the other walls by more than d_hat: only face `face` is active.
        for (int d = 0; d < Dim; ++d)
          p[d] = c.min[d] + d_hat + unit(rng) * (c.max[d] - c.min[d] - 2 * d_hat);
      }
      p = push_out(p, face);
    }
    points.push_back(p);
  }
  Points<Dim> x(Dim, static_cast<int>(points.size()));
  for (size_t i = 0; i < points.size(); ++i) x.col(i) = points[i];
  return x;
}

/// Counts of particles that are compressed, free (J > 1) and near the collider.
template <int Dim>
void expect_coverage(const World<Dim>& world, const Points<Dim>& x, bool need_compression,
                     const Collider<Dim>* collider, double d_hat, double time,
                     bool need_free_surface = true) {
  ParticleState<Dim> state(world);
  state.update(x);
  int compressed = 0, free_surface = 0, near = 0;
  double closest_to_one = 1;
  for (int i = 0; i < state.size(); ++i) {
    const double J = world.rest_density / state.density[i];
    compressed += J < 1;
    free_surface += J > 1;
    closest_to_one = std::min(closest_to_one, std::abs(J - 1));
    if (collider) {
      const double d = collider->distance(x.col(i), time);
      ASSERT_GT(d, 0.1 * d_hat) << "configuration infeasible or too close at particle " << i;
      near += d < d_hat;
    }
  }
  if (need_compression) {
    EXPECT_GE(compressed, 3);
    if (need_free_surface) {
      EXPECT_GE(free_surface, 3);
    }
    // The clamp makes the bulk energy only C1 at J = 1: stay clear of it.
    EXPECT_GT(closest_to_one, 1e-4);
  }
  if (collider) {
    EXPECT_GE(near, 3);
  }
}

/// A term seen as a Differentiable: ParticleState::update at every point.
template <int Dim>
Differentiable term_function(EnergyTerm<Dim>& term, ParticleState<Dim>& state,
                             HessianMode mode = HessianMode::exact) {
  Differentiable f;
  f.value = [&term, &state](const Eigen::VectorXd& x) {
    state.update(as_points<Dim>(x));
    return term.value(state);
  };
  f.gradient = [&term, &state](const Eigen::VectorXd& x) {
    state.update(as_points<Dim>(x));
    Eigen::VectorXd g = Eigen::VectorXd::Zero(x.size());
    term.add_gradient(state, g);
    return g;
  };
  f.hessian = [&term, &state, mode](const Eigen::VectorXd& x) {
    state.update(as_points<Dim>(x));
    StructuredHessian parts;
    parts.reset(Dim, state.size());
    term.add_hessian(state, 1.0, mode, parts);
    return dense_hessian<Dim>(parts);
  };
  return f;
}

/// Finite-difference step: 1e-7 of the tank size.
constexpr double fd_step = 1e-7 * tank_cells * spacing;

template <class T>
class EnergyDerivatives : public testing_support::SingleThreadTest {};
using testing_support::DimensionName;
using testing_support::Dimensions;
TYPED_TEST_SUITE(EnergyDerivatives, Dimensions, DimensionName);

// ---------------------------------------------------------------------------------------------
// The terms.

TYPED_TEST(EnergyDerivatives, Inertia) {
  constexpr int Dim = TypeParam::value;
  const World<Dim> world = make_tank_world<Dim>();
  const Points<Dim> x = corner_block<Dim>(0.95, 0.1, 11);
  Points<Dim> target = x;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-spacing, spacing);
  for (int i = 0; i < target.size(); ++i) target.data()[i] += u(rng);
  InertiaEnergy<Dim> inertia(world.fluid.mass);
  inertia.set_target(target);
  ParticleState<Dim> state(world);
  const auto e = check_derivatives(term_function(inertia, state), flat(x), fd_step);
  expect_derivatives_match(e, fd_step, Dim);
}

TYPED_TEST(EnergyDerivatives, Gravity) {
  constexpr int Dim = TypeParam::value;
  const World<Dim> world = make_tank_world<Dim>();
  const Points<Dim> x = corner_block<Dim>(0.95, 0.1, 12);
  Vec<Dim> g = Vec<Dim>::Zero();
  g[0] = 1.5;
  g[1] = -9.81;
  GravityEnergy<Dim> gravity(world.fluid.mass, g);
  ParticleState<Dim> state(world);
  const auto e = check_derivatives(term_function(gravity, state), flat(x), fd_step);
  expect_derivatives_match(e, fd_step, Dim, /*zero_hessian=*/true);
}

template <int Dim>
void check_bulk(bool compression_only, KernelType kernel, double compression, unsigned seed) {
  const World<Dim> world = make_tank_world<Dim>(kernel);
  const Points<Dim> x = corner_block<Dim>(compression, 0.1, seed);
  // Strongly compressed blocks have (almost) no free surface left.
  expect_coverage<Dim>(world, x, true, nullptr, 0, 0, compression > 0.85);
  BulkSettings settings;
  settings.bulk_modulus = world.bulk_modulus;
  settings.compression_only = compression_only;
  BulkEnergy<Dim> bulk(settings);
  ParticleState<Dim> state(world);
  const auto e = check_derivatives(term_function(bulk, state), flat(x), fd_step);
  expect_derivatives_match(e, fd_step, Dim);

  // The gradient from the Hessian's rows (Newton's direction asks for both at one point): the
  // pair loop's to round-off, since the rows cover every particle and sample with energy; and
  // refused, nothing added, once one such owner has no row (its row given another owner's name).
  state.update(x);
  for (const HessianMode mode : {HessianMode::gauss_newton, HessianMode::exact}) {
    BulkEnergy<Dim> fresh(settings);
    StructuredHessian hessian;
    hessian.reset(Dim, state.size());
    fresh.add_hessian(state, 1.0, mode, hessian);
    Eigen::VectorXd pairs = Eigen::VectorXd::Zero(Dim * state.size()), rows = pairs;
    fresh.add_gradient(state, pairs);
    ASSERT_TRUE(fresh.add_gradient_from_rows(state, hessian, rows));
    EXPECT_GT(pairs.norm(), 0.0);
    EXPECT_LT((rows - pairs).lpNorm<Eigen::Infinity>(), 1e-12 * pairs.lpNorm<Eigen::Infinity>());
    int with_energy = -1;  // the first particle row with energy, then a second one
    for (size_t r = 0; r < hessian.row_owner.size(); ++r) {
      const int owner = hessian.row_owner[r];
      if (owner < 0 || state.density[owner] <= world.rest_density) continue;  // compressed: J < 1
      if (with_energy < 0) {
        with_energy = static_cast<int>(r);
        continue;
      }
      hessian.row_owner[r] = hessian.row_owner[with_energy];
      break;
    }
    Eigen::VectorXd refused = Eigen::VectorXd::Zero(pairs.size());
    EXPECT_FALSE(fresh.add_gradient_from_rows(state, hessian, refused));
    EXPECT_EQ(refused.norm(), 0.0);
  }
}

/// The linearized bulk term, linearized at x^n = a compressed block and evaluated at x^n + d:
/// derivatives by finite differences, and agreement with the nonlinear term to first order
/// (the volume ratios differ by O(|d|^2)).
template <int Dim>
void check_linearized_bulk(bool compression_only, unsigned seed) {
  const World<Dim> world = make_tank_world<Dim>();
  const Points<Dim> x_n = corner_block<Dim>(0.93, 0.1, seed);
  BulkSettings settings;
  settings.bulk_modulus = world.bulk_modulus;
  settings.compression_only = compression_only;
  LinearizedBulkEnergy<Dim> linearized(world, settings);
  const Points<Dim> zero = Points<Dim>::Zero(Dim, x_n.cols());
  linearized.begin_step(StepStart<Dim>{x_n, zero, 0.001, 0.0});
  std::mt19937 rng(seed + 100);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Points<Dim> direction(Dim, x_n.cols());
  for (int i = 0; i < direction.size(); ++i) direction.data()[i] = u(rng);
  const Points<Dim> x = x_n + 0.02 * spacing * direction;
  ParticleState<Dim> state(world);
  const auto e = check_derivatives(term_function(linearized, state), flat(x), fd_step);
  expect_derivatives_match(e, fd_step, Dim);

  // J_lin - J = O(|d|^2): halving d quarters the largest difference (within 20 %).
  auto largest_difference = [&](double scale) {
    const Points<Dim> y = x_n + scale * spacing * direction;
    state.update(y);
    const Eigen::VectorXd J_lin = linearized.volume_ratios(y);
    double worst = 0;
    for (int i = 0; i < y.cols(); ++i) worst = std::max(worst, std::abs(J_lin[i] - world.rest_density / state.density[i]));
    return worst;
  };
  const double d1 = largest_difference(0.02), d2 = largest_difference(0.01);
  EXPECT_GT(d1, 0.0);
  EXPECT_NEAR(d1 / d2, 4.0, 0.8) << "J_lin - J at |d| and |d|/2: " << d1 << ", " << d2;
  // At x^n itself the two energies agree exactly.
  state.update(x_n);
  BulkEnergy<Dim> nonlinear(settings);
  EXPECT_NEAR(linearized.value(state), nonlinear.value(state), 1e-12 * std::max(1.0, nonlinear.value(state)));
}

TYPED_TEST(EnergyDerivatives, LinearizedBulkClamped) { check_linearized_bulk<TypeParam::value>(true, 61); }
TYPED_TEST(EnergyDerivatives, LinearizedBulkUnclamped) { check_linearized_bulk<TypeParam::value>(false, 62); }

TYPED_TEST(EnergyDerivatives, BulkClamped) {
  check_bulk<TypeParam::value>(true, KernelType::cubic_spline, 0.93, 21);
}
TYPED_TEST(EnergyDerivatives, BulkUnclamped) {
  check_bulk<TypeParam::value>(false, KernelType::cubic_spline, 0.93, 22);
}
TYPED_TEST(EnergyDerivatives, BulkClampedStronglyCompressed) {
  // J well below 2/3 in the interior: the exact rank-one coefficient 1 + 2 e / J is negative.
  check_bulk<TypeParam::value>(true, KernelType::cubic_spline, 0.8, 23);
}
TYPED_TEST(EnergyDerivatives, BulkClampedWendland) {
  check_bulk<TypeParam::value>(true, KernelType::wendland_c2, 0.93, 24);
}
TYPED_TEST(EnergyDerivatives, BulkUnclampedWendland) {
  check_bulk<TypeParam::value>(false, KernelType::wendland_c2, 0.93, 25);
}

template <int Dim>
Collider<Dim> test_collider(ColliderType type) {
  Collider<Dim> c;
  c.type = type;
  if (type == ColliderType::box_container) {
    c.min = Vec<Dim>::Zero();
    c.max = Vec<Dim>::Constant(tank_cells * spacing);
  } else if (type == ColliderType::sphere) {
    // In the middle of the block, moving: the distance is taken at the state's time.
    c.center = Vec<Dim>::Constant(1.6 * spacing);
    c.radius = 1.2 * spacing;
    c.velocity = Vec<Dim>::Constant(0.1);
    c.velocity[0] = -0.2;
  } else {
    Vec<Dim> n = Vec<Dim>::Ones();
    n[1] = 2.0;
    c.normal = n.normalized();
    c.point = Vec<Dim>::Constant(2.0 * spacing);
    c.velocity = Vec<Dim>::Zero();
    c.velocity[1] = 0.05;
  }
  return c;
}

template <int Dim>
void check_barrier(ColliderType type, unsigned seed) {
  const World<Dim> world = make_tank_world<Dim>();
  const Collider<Dim> collider = test_collider<Dim>(type);
  const double d_hat = 0.5 * spacing, time = 0.03;
  const Points<Dim> x =
      place_near(collider, corner_block<Dim>(0.95, 0.1, seed), d_hat, time, 6, seed + 1);
  expect_coverage(world, x, false, &collider, d_hat, time);
  BarrierEnergy<Dim> barrier(collider, d_hat, /*stiffness=*/world.fluid.mass / (0.01 * 0.01));
  ParticleState<Dim> state(world);
  state.time = time;
  const auto e = check_derivatives(term_function(barrier, state), flat(x), fd_step);
  expect_derivatives_match(e, fd_step, Dim);
}

TYPED_TEST(EnergyDerivatives, BarrierBox) {
  check_barrier<TypeParam::value>(ColliderType::box_container, 31);
}
TYPED_TEST(EnergyDerivatives, BarrierSphere) {
  check_barrier<TypeParam::value>(ColliderType::sphere, 32);
}
TYPED_TEST(EnergyDerivatives, BarrierHalfSpace) {
  check_barrier<TypeParam::value>(ColliderType::half_space, 33);
}

// ---------------------------------------------------------------------------------------------
// The check can fail: a Hessian without the pair blocks, and a gradient off by 1e-4.

TYPED_TEST(EnergyDerivatives, CheckDetectsWrongDerivatives) {
  constexpr int Dim = TypeParam::value;
  const World<Dim> world = make_tank_world<Dim>();
  const Points<Dim> x = corner_block<Dim>(0.93, 0.1, 41);
  BulkSettings settings;
  settings.bulk_modulus = world.bulk_modulus;
  BulkEnergy<Dim> bulk(settings);
  ParticleState<Dim> state(world);
  Differentiable f = term_function(bulk, state, HessianMode::gauss_newton);
  const auto e = check_derivatives(f, flat(x), fd_step);
  EXPECT_GT(e.hessian_error, 100 * hessian_tolerance);
  EXPECT_LT(e.gradient_error, gradient_tolerance);

  Differentiable g = term_function(bulk, state);
  const auto gradient = g.gradient;
  g.gradient = [gradient](const Eigen::VectorXd& y) {
    return Eigen::VectorXd(1.0001 * gradient(y));
  };
  const auto e2 = check_derivatives(g, flat(x), fd_step);
  EXPECT_GT(e2.gradient_error, 10 * gradient_tolerance);

  // The sphere barrier without its b' hess d part (the projected block) is not the Hessian.
  const Collider<Dim> sphere = test_collider<Dim>(ColliderType::sphere);
  const double d_hat = 0.5 * spacing;
  const Points<Dim> y = place_near(sphere, corner_block<Dim>(0.95, 0.1, 42), d_hat, 0.0, 6, 43);
  BarrierEnergy<Dim> barrier(sphere, d_hat, 1.0);
  ParticleState<Dim> barrier_state(world);
  const auto e3 = check_derivatives(term_function(barrier, barrier_state, HessianMode::projected),
                                    flat(y), fd_step);
  EXPECT_GT(e3.hessian_error, 100 * hessian_tolerance);
}

// ---------------------------------------------------------------------------------------------
// The incremental potential as a whole: E = inertia + h^2 (gravity + bulk + barriers).

template <int Dim>
void check_incremental_potential(bool compression_only, unsigned seed) {
  World<Dim> world = make_tank_world<Dim>();
  world.gravity = Vec<Dim>::Zero();
  world.gravity[1] = -9.81;
  // A second, moving collider: a sphere obstacle at the block's free corner.
  Collider<Dim> sphere;
  sphere.type = ColliderType::sphere;
  sphere.center = Vec<Dim>::Constant(4.4 * spacing);
  sphere.radius = 0.8 * spacing;
  sphere.velocity = Vec<Dim>::Constant(-0.05);
  world.colliders.push_back(sphere);
  const double d_hat = 0.5 * spacing, dt = 0.004, time_next = 0.02;

  Points<Dim> x = corner_block<Dim>(0.93, 0.1, seed);
  x = place_near(world.colliders[1], x, d_hat, time_next, 3, seed + 1);
  x = place_near(world.colliders[0], x, d_hat, time_next, 0, seed + 2);
  for (const Collider<Dim>& c : world.colliders)
    for (int i = 0; i < x.cols(); ++i) ASSERT_GT(c.distance(x.col(i), time_next), 0.1 * d_hat);
  world.fluid.position = x;
  world.fluid.velocity = Points<Dim>::Zero(Dim, x.cols());
  expect_coverage(world, x, true, &world.colliders[0], d_hat, time_next);

  // x^n: the configuration shifted; v^n random, so that x_tilde differs from x.
  std::mt19937 rng(seed + 3);
  std::uniform_real_distribution<double> u(-1, 1);
  Points<Dim> x_n = x, v_n(Dim, x.cols());
  for (int i = 0; i < x.size(); ++i) {
    x_n.data()[i] += 0.2 * spacing * u(rng);
    v_n.data()[i] = 0.5 * u(rng);
  }

  PotentialSettings settings;
  settings.bulk.bulk_modulus = world.bulk_modulus;
  settings.bulk.compression_only = compression_only;
  settings.hessian_mode = HessianMode::exact;
  IncrementalPotential<Dim> potential(world, settings);
  potential.begin_step(x_n, v_n, dt, time_next);
  ASSERT_EQ(potential.barriers().size(), 2u);
  EXPECT_DOUBLE_EQ(potential.barrier_distance(), d_hat);

  // The weights: E = inertia + h^2 (gravity + bulk + barriers), each term evaluated on its own.
  {
    ParticleState<Dim> state(world);
    state.time = time_next;
    state.update(x);
    InertiaEnergy<Dim> inertia(world.fluid.mass);
    inertia.set_target(x_n + dt * v_n);
    GravityEnergy<Dim> gravity(world.fluid.mass, world.gravity);
    BulkEnergy<Dim> bulk(settings.bulk);
    const double h2 = dt * dt;
    double expected = inertia.value(state) + h2 * (gravity.value(state) + bulk.value(state));
    Eigen::VectorXd g = Eigen::VectorXd::Zero(x.size()), part = g;
    inertia.add_gradient(state, g);
    gravity.add_gradient(state, part);
    bulk.add_gradient(state, part);
    double barrier_value = 0;
    for (const Collider<Dim>& c : world.colliders) {
      // Default stiffness m / h^2 (docs/design.md §1: h^2 kappa_b b(d) = m b(d)).
      BarrierEnergy<Dim> barrier(c, d_hat, world.fluid.mass / h2);
      barrier_value += barrier.value(state);
      barrier.add_gradient(state, part);
    }
    EXPECT_GT(barrier_value, 0.0);
    expected += h2 * barrier_value;
    g += h2 * part;
    EXPECT_NEAR(potential.value(x), expected, 1e-12 * std::abs(expected));
    Eigen::VectorXd g_ip;
    potential.gradient(x, g_ip);
    EXPECT_LT((g_ip - g).lpNorm<Eigen::Infinity>(), 1e-12 * g.lpNorm<Eigen::Infinity>());
    Points<Dim> expected_prediction = x_n + dt * v_n;
    expected_prediction.colwise() += dt * dt * world.gravity;
    EXPECT_LT((potential.prediction() - expected_prediction).cwiseAbs().maxCoeff(), 1e-15);
  }

  // Newton's direction takes both at once (the bulk gradient from the Hessian's rows): the same
  // gradient to round-off and the same Hessian, from potentials in the same state.
  for (const HessianMode mode : {HessianMode::exact, HessianMode::gauss_newton}) {
    PotentialSettings both = settings;
    both.hessian_mode = mode;
    IncrementalPotential<Dim> separate(world, both), together(world, both);
    separate.begin_step(x_n, v_n, dt, time_next);
    together.begin_step(x_n, v_n, dt, time_next);
    Eigen::VectorXd g_separate, g_together;
    StructuredHessian h_separate, h_together;
    separate.gradient(x, g_separate);
    separate.hessian(x, h_separate);
    together.gradient_and_hessian(x, g_together, h_together);
    EXPECT_LT((g_together - g_separate).lpNorm<Eigen::Infinity>(), 1e-12 * g_separate.lpNorm<Eigen::Infinity>());
    Eigen::VectorXd from_rows = Eigen::VectorXd::Zero(g_together.size());  // it took the rows
    EXPECT_TRUE(together.bulk().add_gradient_from_rows(together.state_at(x), h_together, from_rows));
    EXPECT_EQ(dense_hessian<Dim>(h_together), dense_hessian<Dim>(h_separate));
  }

  Differentiable f;
  f.value = [&potential](const Eigen::VectorXd& y) { return potential.value(as_points<Dim>(y)); };
  f.gradient = [&potential](const Eigen::VectorXd& y) {
    Eigen::VectorXd g;
    potential.gradient(as_points<Dim>(y), g);
    return g;
  };
  f.hessian = [&potential](const Eigen::VectorXd& y) {
    StructuredHessian parts;
    potential.hessian(as_points<Dim>(y), parts);
    return dense_hessian<Dim>(parts);
  };
  const auto e = check_derivatives(f, flat(x), fd_step);
  expect_derivatives_match(e, fd_step, Dim);
}

TYPED_TEST(EnergyDerivatives, IncrementalPotentialClamped) {
  check_incremental_potential<TypeParam::value>(true, 51);
}
TYPED_TEST(EnergyDerivatives, IncrementalPotentialUnclamped) {
  check_incremental_potential<TypeParam::value>(false, 52);
}

}  // namespace
}  // namespace ipsph
