// PSD projection of the Hessians (docs/design.md §1): the projected, Gauss-Newton and lumped Hessians
// of the bulk and barrier terms are positive semi-definite (smallest eigenvalue >= -1e-10 times the
// largest), assembled densely from the structured parts blocks + R^T diag(w) R + extra, on
// small configurations where the exact Hessian is indefinite -- so the projection is what
// makes them so. The incremental potential's Hessian is then at least the mass matrix.

#include <gtest/gtest.h>
#include <omp.h>

#include <Eigen/Dense>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

#include "tests/tank_world.hpp"
#include "energy/barrier_energy.hpp"
#include "energy/bulk_energy.hpp"
#include "energy/incremental_potential.hpp"
#include "energy/particle_state.hpp"
#include "sph/sampling.hpp"
#include "sph/world.hpp"

namespace ipsph {
namespace {

using testing_support::dense_hessian;

constexpr double spacing = 0.01;
constexpr int tank_cells = 8;

/// A tank [0, 8 s]^Dim with two layers of boundary samples, cubic spline r_s = 2 s.
template <int Dim>
World<Dim> make_tank_world() {
  return testing_support::tank_world<Dim>(spacing, tank_cells, 1e6);
}

/// A jittered lattice block (spacing compression * s) in the tank's lower corner.
template <int Dim>
Points<Dim> corner_block(double compression, double jitter, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-jitter, jitter);
  const int counts[3] = {Dim == 2 ? 6 : 4, Dim == 2 ? 7 : 4, Dim == 2 ? 1 : 3};
  Points<Dim> x(Dim, counts[0] * counts[1] * counts[2]);
  int n = 0;
  for (int k = 0; k < counts[2]; ++k)
    for (int j = 0; j < counts[1]; ++j)
      for (int i = 0; i < counts[0]; ++i) {
        const int idx[3] = {i, j, k};
        for (int d = 0; d < Dim; ++d) x(d, n) = spacing * (compression * (idx[d] + 0.5) + u(rng));
        ++n;
      }
  return x;
}


struct Spectrum {
  double smallest = 0, largest = 0;
};

Spectrum spectrum(const Eigen::MatrixXd& H) {
  EXPECT_LT((H - H.transpose()).cwiseAbs().maxCoeff(), 1e-12 * H.cwiseAbs().maxCoeff());
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(0.5 * (H + H.transpose()),
                                                     Eigen::EigenvaluesOnly);
  return {eig.eigenvalues().minCoeff(), eig.eigenvalues().maxCoeff()};
}

/// The term's own Hessian (weight 1) at x in the given mode.
template <int Dim>
Eigen::MatrixXd term_hessian(EnergyTerm<Dim>& term, ParticleState<Dim>& state,
                             HessianMode mode, bool expect_nonnegative_weights) {
  StructuredHessian parts;
  parts.reset(Dim, state.size());
  term.add_hessian(state, 1.0, mode, parts);
  if (expect_nonnegative_weights && parts.weights.size() > 0) {
    // The structured form's contract (optim/problem.hpp): w >= 0.
    EXPECT_GE(parts.weights.minCoeff(), 0.0) << "negative row weight in a PSD Hessian mode";
  }
  return dense_hessian<Dim>(parts);
}

template <class T>
class EnergyPsd : public testing_support::SingleThreadTest {};
using testing_support::DimensionName;
using testing_support::Dimensions;
TYPED_TEST_SUITE(EnergyPsd, Dimensions, DimensionName);

constexpr double psd_tolerance = 1e-10;

/// Checks the projected and Gauss-Newton bulk Hessians on configurations from mildly to
/// strongly compressed; returns how many configurations had an indefinite exact Hessian.
template <int Dim>
int check_bulk_psd(bool compression_only) {
  const World<Dim> world = make_tank_world<Dim>();
  BulkSettings settings;
  settings.bulk_modulus = world.bulk_modulus;
  settings.compression_only = compression_only;
  BulkEnergy<Dim> bulk(settings);
  ParticleState<Dim> state(world);
  int indefinite = 0;
  const double compressions[] = {1.0, 0.95, 0.85, 0.75, 0.65};
  unsigned seed = compression_only ? 100 : 200;
  for (double compression : compressions) {
    SCOPED_TRACE("compression " + std::to_string(compression));
    state.update(corner_block<Dim>(compression, 0.15, ++seed));
    double min_J = 10;
    for (double rho : state.density) min_J = std::min(min_J, world.rest_density / rho);
    const Spectrum exact = spectrum(term_hessian(bulk, state, HessianMode::exact, false));
    const Spectrum projected = spectrum(term_hessian(bulk, state, HessianMode::projected, true));
    const Spectrum gauss_newton =
        spectrum(term_hessian(bulk, state, HessianMode::gauss_newton, true));
    const Spectrum lumped = spectrum(term_hessian(bulk, state, HessianMode::lumped, true));
    EXPECT_GT(projected.largest, 0.0);
    EXPECT_GT(gauss_newton.largest, 0.0);
    EXPECT_GT(lumped.largest, 0.0);
    EXPECT_GE(lumped.smallest, -psd_tolerance * lumped.largest) << "min J " << min_J;
    EXPECT_GE(projected.smallest, -psd_tolerance * projected.largest) << "min J " << min_J;
    EXPECT_GE(gauss_newton.smallest, -psd_tolerance * gauss_newton.largest) << "min J " << min_J;
    if (exact.smallest < -1e-3 * exact.largest) ++indefinite;
    if (std::getenv("IPSPH_TEST_VERBOSE"))
      std::printf("  c %.2f min J %.3f exact [%.3e, %.3e] projected [%.3e, %.3e] GN [%.3e, %.3e]\n",
                  compression, min_J, exact.smallest, exact.largest, projected.smallest,
                  projected.largest, gauss_newton.smallest, gauss_newton.largest);
  }
  return indefinite;
}

TYPED_TEST(EnergyPsd, BulkClampedProjectionsArePsd) {
  const int indefinite = check_bulk_psd<TypeParam::value>(true);
  // The exact Hessian is indefinite on the compressed configurations (pair blocks with the
  // negative W'' and W'/r of the kernel; 1 + 2 e / J < 0 below J = 2/3): projection matters.
  EXPECT_GE(indefinite, 1);
}

TYPED_TEST(EnergyPsd, BulkUnclampedProjectionsArePsd) {
  const int indefinite = check_bulk_psd<TypeParam::value>(false);
  EXPECT_GE(indefinite, 1);
}

TYPED_TEST(EnergyPsd, BulkStronglyCompressedExactIsIndefinite) {
  // The statement on its own, so that a failure names it: at J ~ 0.4-0.6 the exact Hessian has
  // a clearly negative eigenvalue, and projection and Gauss-Newton remove it.
  constexpr int Dim = TypeParam::value;
  const World<Dim> world = make_tank_world<Dim>();
  BulkEnergy<Dim> bulk(BulkSettings{world.bulk_modulus, true, 0.01});
  ParticleState<Dim> state(world);
  state.update(corner_block<Dim>(0.75, 0.15, 7));
  const Spectrum exact = spectrum(term_hessian(bulk, state, HessianMode::exact, false));
  EXPECT_LT(exact.smallest, -1e-3 * exact.largest);
  const Spectrum projected = spectrum(term_hessian(bulk, state, HessianMode::projected, true));
  EXPECT_GE(projected.smallest, -psd_tolerance * projected.largest);
}

/// Particles at distances (0.05 .. 0.95) d_hat from the collider, plus a few far away.
template <int Dim>
Points<Dim> near_collider(const Collider<Dim>& c, double d_hat, int count, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(0, 1);
  std::normal_distribution<double> normal(0, 1);
  Points<Dim> x(Dim, count);
  for (int k = 0; k < count; ++k) {
    const double d = (0.05 + 0.9 * unit(rng)) * d_hat * (k % 5 == 4 ? 3.0 : 1.0);
    Vec<Dim> p;
    if (c.type == ColliderType::sphere) {
      for (int a = 0; a < Dim; ++a) p[a] = normal(rng);
      p = c.center + (c.radius + d) * p.normalized();
    } else if (c.type == ColliderType::half_space) {
      for (int a = 0; a < Dim; ++a) p[a] = spacing * (4 * unit(rng) - 2);
      p += (d - c.distance(0, p, 0)) * c.normal;
    } else {
      // A box container: near one face, or near a corner (two or three faces).
      for (int a = 0; a < Dim; ++a)
        p[a] = c.min[a] + d_hat + unit(rng) * (c.max[a] - c.min[a] - 2 * d_hat);
      const int faces = 1 + k % Dim;
      for (int f = 0; f < faces; ++f) {
        const int axis = (k + f) % Dim;
        p[axis] = (k / Dim) % 2 == 0 ? c.min[axis] + d : c.max[axis] - d;
      }
    }
    x.col(k) = p;
  }
  return x;
}

template <int Dim>
void check_barrier_psd(ColliderType type, bool exact_indefinite) {
  const World<Dim> world = make_tank_world<Dim>();
  Collider<Dim> c;
  c.type = type;
  c.min = Vec<Dim>::Zero();
  c.max = Vec<Dim>::Constant(tank_cells * spacing);
  c.center = Vec<Dim>::Constant(4 * spacing);
  c.radius = 1.5 * spacing;
  Vec<Dim> n = Vec<Dim>::Ones();
  n[0] = -0.5;
  c.normal = n.normalized();
  c.point = Vec<Dim>::Constant(4 * spacing);
  const double d_hat = 0.5 * spacing;
  const Points<Dim> x = near_collider(c, d_hat, 20, 17);
  for (int i = 0; i < x.cols(); ++i) ASSERT_GT(c.distance(x.col(i), 0), 0.0);
  BarrierEnergy<Dim> barrier(c, d_hat, world.fluid.mass / 1e-4);
  ParticleState<Dim> state(world);
  state.update(x);
  const Spectrum exact = spectrum(term_hessian(barrier, state, HessianMode::exact, true));
  const Spectrum projected = spectrum(term_hessian(barrier, state, HessianMode::projected, true));
  const Spectrum gauss_newton =
      spectrum(term_hessian(barrier, state, HessianMode::gauss_newton, true));
  ASSERT_GT(projected.largest, 0.0);
  EXPECT_GE(projected.smallest, -psd_tolerance * projected.largest);
  EXPECT_GE(gauss_newton.smallest, -psd_tolerance * gauss_newton.largest);
  if (exact_indefinite) {
    // Sphere: b' hess d = b' (I - n n^T) / r with b' < 0 is negative across the normal.
    EXPECT_LT(exact.smallest, -1e-6 * exact.largest);
  } else {
    // Planes: hess d = 0, nothing to project.
    EXPECT_GE(exact.smallest, -psd_tolerance * exact.largest);
  }
}

TYPED_TEST(EnergyPsd, BarrierSphere) {
  check_barrier_psd<TypeParam::value>(ColliderType::sphere, true);
}
TYPED_TEST(EnergyPsd, BarrierBox) {
  check_barrier_psd<TypeParam::value>(ColliderType::box_container, false);
}
TYPED_TEST(EnergyPsd, BarrierHalfSpace) {
  check_barrier_psd<TypeParam::value>(ColliderType::half_space, false);
}

TYPED_TEST(EnergyPsd, IncrementalPotentialIsAtLeastTheMass) {
  // H = M + h^2 (projected parts) >= m I: what CHOLMOD factorizes is positive definite.
  constexpr int Dim = TypeParam::value;
  World<Dim> world = make_tank_world<Dim>();
  world.gravity = Vec<Dim>::Zero();
  world.gravity[1] = -9.81;
  Collider<Dim> sphere;
  sphere.type = ColliderType::sphere;
  sphere.center = Vec<Dim>::Constant(6 * spacing);
  sphere.radius = spacing;
  world.colliders.push_back(sphere);
  Points<Dim> x = corner_block<Dim>(0.75, 0.15, 3);
  const Points<Dim> near_sphere = near_collider(sphere, 0.5 * spacing, 6, 4);
  Points<Dim> all(Dim, x.cols() + near_sphere.cols());
  all << x, near_sphere;
  world.fluid.position = all;
  world.fluid.velocity = Points<Dim>::Zero(Dim, all.cols());
  for (HessianMode mode :
       {HessianMode::projected, HessianMode::gauss_newton, HessianMode::lumped}) {
    PotentialSettings settings;
    settings.bulk.bulk_modulus = 2.2e9;
    settings.hessian_mode = mode;
    IncrementalPotential<Dim> potential(world, settings);
    potential.begin_step(all, world.fluid.velocity, 0.005, 0.005);
    StructuredHessian parts;
    potential.hessian(all, parts);
    // Gauss-Newton and lumped keep the structure the Schur step needs: no extra part.
    if (mode != HessianMode::projected) {
      EXPECT_TRUE(parts.extra.empty());
    }
    const Spectrum s = spectrum(dense_hessian<Dim>(parts));
    EXPECT_GE(s.smallest, world.fluid.mass - psd_tolerance * s.largest);
    EXPECT_GT(s.largest, 1e3 * world.fluid.mass);  // the bulk and barrier parts are there
  }
}

}  // namespace
}  // namespace ipsph
