// Tests of sph/density.hpp with the rest-state calibration of sph/sampling.hpp and
// scenes/build_world.hpp (docs/design.md §1, §2a): an interior lattice particle and a particle beside
// a sampled wall have exactly the rest density; without the wall samples they do not; sphere
// obstacle samples are close to it.

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "scenes/build_world.hpp"
#include "sph/density.hpp"
#include "sph/kernel.hpp"
#include "sph/neighbor_search.hpp"
#include "sph/sampling.hpp"

namespace ipsph {
namespace {

constexpr double rest_density = 1000.0;

template <int Dim>
Points<Dim> to_points(const std::vector<Vec<Dim>>& list) {
  Points<Dim> x(Dim, static_cast<int>(list.size()));
  for (size_t i = 0; i < list.size(); ++i) x.col(static_cast<int>(i)) = list[i];
  return x;
}

/// Density of every particle of x (fluid mass `mass`), with the boundary samples if
/// `with_boundary` (else without them).
template <int Dim>
std::vector<double> densities(const Kernel<Dim>& kernel, const Points<Dim>& x, double mass,
                              const BoundarySamples<Dim>& boundary, bool with_boundary) {
  CellGrid<Dim> fluid_grid, boundary_grid;
  fluid_grid.build(x, kernel.support_radius());
  const NeighborList fluid_neighbors = fluid_grid.query(x, true);
  NeighborList boundary_neighbors;
  const bool use_boundary = with_boundary && boundary.size() > 0;
  if (use_boundary) {
    boundary_grid.build(boundary.position, kernel.support_radius());
    boundary_neighbors = boundary_grid.query(x, false);
  }
  std::vector<double> density;
  compute_density(kernel, x, mass, fluid_neighbors, boundary,
                  use_boundary ? &boundary_neighbors : nullptr, rest_density, density);
  return density;
}

/// Index of the column of x nearest to p.
template <int Dim>
int nearest(const Points<Dim>& x, const Vec<Dim>& p) {
  int best = -1;
  double best_distance = std::numeric_limits<double>::infinity();
  for (int i = 0; i < x.cols(); ++i) {
    const double d = (x.col(i) - p).norm();
    if (d < best_distance) {
      best_distance = d;
      best = i;
    }
  }
  return best;
}

template <int Dim>
void check_interior_lattice(KernelType type) {
  // A block of 12^2 (2D) or 9^3 (3D) lattice particles; those at least r_s from every face
  // see a complete lattice, so the calibrated mass gives them rho0 up to round-off.
  const double s = 0.01;
  const int per_axis = Dim == 2 ? 12 : 9;
  const Kernel<Dim> kernel(type, 2 * s);
  const double mass = rest_density / lattice_kernel_sum(kernel, s);
  const Vec<Dim> lo = Vec<Dim>::Constant(0.3), hi = lo + Vec<Dim>::Constant(per_axis * s);
  const Points<Dim> x = to_points<Dim>(sample_box<Dim>(lo, hi, s));
  ASSERT_EQ(x.cols(), static_cast<long>(std::pow(per_axis, Dim)));
  const std::vector<double> rho = densities<Dim>(kernel, x, mass, BoundarySamples<Dim>(), false);
  int interior = 0;
  for (int i = 0; i < x.cols(); ++i) {
    const double to_face = std::min((x.col(i) - lo).minCoeff(), (hi - x.col(i)).minCoeff());
    if (to_face >= kernel.support_radius()) {
      ++interior;
      EXPECT_NEAR(rho[i] / rest_density, 1.0, 1e-12) << "particle at " << x.col(i).transpose();
    } else if (to_face < s) {
      // The outermost layer misses the lattice beyond the face.
      EXPECT_LT(rho[i] / rest_density, 0.95) << "particle at " << x.col(i).transpose();
    }
  }
  EXPECT_EQ(interior, static_cast<int>(std::pow(per_axis - 2 * 2, Dim)));
}

TEST(Density, InteriorLatticeParticleHasRestDensityCubic2D) {
  check_interior_lattice<2>(KernelType::cubic_spline);
}
TEST(Density, InteriorLatticeParticleHasRestDensityCubic3D) {
  check_interior_lattice<3>(KernelType::cubic_spline);
}
TEST(Density, InteriorLatticeParticleHasRestDensityWendland2D) {
  check_interior_lattice<2>(KernelType::wendland_c2);
}
TEST(Density, InteriorLatticeParticleHasRestDensityWendland3D) {
  check_interior_lattice<3>(KernelType::wendland_c2);
}

/// A tank [0, 1.2]^Dim (in units of 10 s) with water up to 0.6 on axis 1, built by
/// build_world as a scene would be.
Scene tank_scene(int dimension, const std::string& kernel, bool boundary_samples) {
  Scene scene;
  scene.file = "test_density tank";
  scene.dimension = dimension;
  scene.particle_spacing = 0.01;
  scene.kernel = kernel;
  FluidBlock block;
  block.min.assign(dimension, 0.0);
  block.max.assign(dimension, 0.12);
  block.max[1] = 0.06;
  scene.blocks.push_back(block);
  ColliderSpec tank;
  tank.type = "box";
  tank.min.assign(dimension, 0.0);
  tank.max.assign(dimension, 0.12);
  tank.boundary_samples = boundary_samples;
  scene.colliders.push_back(tank);
  return scene;
}

template <int Dim>
void check_wall_and_corner(const std::string& kernel_name) {
  const World<Dim> world = build_world<Dim>(tank_scene(Dim, kernel_name, true));
  const double s = world.spacing, r_s = world.support_radius();
  ASSERT_GT(world.boundary.size(), 0);
  for (double v : world.boundary.volume) ASSERT_EQ(v, world.fluid.rest_volume);
  const Points<Dim>& x = world.fluid.position;
  const std::vector<double> rho =
      densities<Dim>(world.kernel, x, world.fluid.mass, world.boundary, true);
  // Every particle at least r_s below the free surface (y = 0.06) has rho0, whether it is in
  // the bulk, beside a wall, on the floor or in a corner: the samples continue the lattice.
  int checked = 0;
  for (int i = 0; i < x.cols(); ++i) {
    if (x(1, i) > 0.06 - r_s) continue;
    ++checked;
    EXPECT_NEAR(rho[i] / rest_density, 1.0, 1e-10) << "particle at " << x.col(i).transpose();
  }
  EXPECT_EQ(checked, static_cast<int>(x.cols() * 4 / 6));
  // Named ones: the middle of the floor and the corner (0.5 s, 0.5 s[, 0.5 s]).
  Vec<Dim> floor_middle = Vec<Dim>::Constant(0.065);
  floor_middle[1] = 0.5 * s;
  const int wall = nearest<Dim>(x, floor_middle);
  const int corner = nearest<Dim>(x, Vec<Dim>::Constant(0.5 * s));
  ASSERT_NEAR((x.col(corner) - Vec<Dim>::Constant(0.5 * s)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(rho[wall] / rest_density, 1.0, 1e-10);
  EXPECT_NEAR(rho[corner] / rest_density, 1.0, 1e-10);

  // Without boundary samples the same particles are under-dense: the floor particle misses
  // the lattice below it (about 15 % of its density for the cubic spline, 13 % for
  // Wendland), the corner particle misses that on Dim sides.
  const World<Dim> bare = build_world<Dim>(tank_scene(Dim, kernel_name, false));
  ASSERT_EQ(bare.boundary.size(), 0);
  ASSERT_EQ(bare.fluid.position, x);  // same particles, same order
  const std::vector<double> rho_bare =
      densities<Dim>(bare.kernel, x, bare.fluid.mass, bare.boundary, false);
  EXPECT_LT(rho_bare[wall] / rest_density, 0.9);
  EXPECT_GT(rho_bare[wall] / rest_density, 0.8);
  EXPECT_LT(rho_bare[corner], rho_bare[wall] - 0.05 * rest_density);
  // ... while the bulk is unaffected by the walls.
  Vec<Dim> bulk = Vec<Dim>::Constant(0.065);
  bulk[1] = 0.025;
  const int b = nearest<Dim>(x, bulk);
  EXPECT_NEAR(rho_bare[b] / rest_density, 1.0, 1e-12);
}

TEST(Density, WallAndCornerParticlesHaveRestDensityCubic2D) {
  check_wall_and_corner<2>("cubic_spline");
}
TEST(Density, WallAndCornerParticlesHaveRestDensityCubic3D) {
  check_wall_and_corner<3>("cubic_spline");
}
TEST(Density, WallAndCornerParticlesHaveRestDensityWendland2D) {
  check_wall_and_corner<2>("wendland_c2");
}
TEST(Density, WallAndCornerParticlesHaveRestDensityWendland3D) {
  check_wall_and_corner<3>("wendland_c2");
}

/// Density error rho / rho0 - 1 of the lattice particle beside the "south pole" of a
/// sphere obstacle of radius R = radius_in_spacings s, with and without the obstacle's
/// samples. The fluid is the lattice (k + 1/2) s outside the sphere; its row nearest the
/// pole is s/2 from the surface, as a flat wall's would be.
template <int Dim>
std::pair<double, double> sphere_pole_error(double radius_in_spacings) {
  const double s = 0.01, radius = radius_in_spacings * s;
  const Kernel<Dim> kernel(KernelType::cubic_spline, 2 * s);
  const double mass = rest_density / lattice_kernel_sum(kernel, s);
  const Vec<Dim> center = Vec<Dim>::Zero();
  // Only the fluid within reach of the pole particle matters: a box around it.
  Vec<Dim> lo = Vec<Dim>::Constant(-6 * s), hi = Vec<Dim>::Constant(6 * s);
  lo[1] = -radius - 6 * s;
  hi[1] = -radius + 6 * s;
  std::vector<Vec<Dim>> outside;
  for (const Vec<Dim>& p : sample_box<Dim>(lo, hi, s))
    if ((p - center).norm() > radius) outside.push_back(p);
  const Points<Dim> x = to_points<Dim>(outside);
  BoundarySamples<Dim> boundary;
  boundary.position = to_points<Dim>(sample_sphere_obstacle<Dim>(center, radius, s, 2));
  boundary.volume.assign(boundary.size(), mass / rest_density);
  boundary.collider.assign(boundary.size(), 0);
  Vec<Dim> pole = Vec<Dim>::Constant(0.5 * s);
  pole[1] = -radius - 0.5 * s;
  const int i = nearest<Dim>(x, pole);
  EXPECT_NEAR((x.col(i) - pole).norm(), 0.0, 1e-12);
  const double with = densities<Dim>(kernel, x, mass, boundary, true)[i] / rest_density - 1;
  const double without = densities<Dim>(kernel, x, mass, boundary, false)[i] / rest_density - 1;
  return {with, without};
}

template <int Dim>
void check_sphere_obstacle() {
  // The sphere's samples lie on shells of radius R - (k + 1/2) s, k = 0, 1, spaced about s
  // along each shell. A curved shell holds fewer samples within r_s of the fluid than a flat
  // wall's lattice rows: about (k + 1/2) s / R fewer per curved direction, i.e. (Dim - 1)
  // of that. The wall's rows make ~15 % of a wall particle's density, so at R = 10 s the
  // particle beside the sphere lacks ~1 % (2D) and ~2 % (3D), plus the tangential mismatch
  // of samples and lattice. Measured: -1.4 % (2D), -2.6 % (3D) at R = 10 s; -0.5 % and
  // -0.7 % at R = 40 s; without the samples -16 % and -15 %. Tolerances: 2.5 % (2D) and
  // 4 % (3D) at R = 10 s, 1 % at R = 40 s, and the error must shrink with R (curvature).
  // (Away from the pole, the lattice cut by a curved surface leaves gaps of 0 to s next to
  // it, which alone moves the density by up to ±14 %; that is the fluid's sampling, not the
  // boundary's, so it is not what this test measures.)
  const auto [near_10, bare_10] = sphere_pole_error<Dim>(10);
  const auto [near_40, bare_40] = sphere_pole_error<Dim>(40);
  EXPECT_LT(std::abs(near_10), Dim == 2 ? 0.025 : 0.04);
  EXPECT_LT(std::abs(near_40), 0.01);
  EXPECT_LT(std::abs(near_40), std::abs(near_10));
  EXPECT_LT(bare_10, -0.10);
  EXPECT_LT(bare_40, -0.10);
}

TEST(Density, SphereObstacleSamplesNearRestDensity2D) { check_sphere_obstacle<2>(); }
TEST(Density, SphereObstacleSamplesNearRestDensity3D) { check_sphere_obstacle<3>(); }

TEST(Density, CompressionError) {
  double max = -1, mean = -1;
  density_error({900.0, 1000.0, 1030.0, 1010.0}, 1000.0, max, mean);
  EXPECT_NEAR(max, 0.03, 1e-15);
  EXPECT_NEAR(mean, 0.01, 1e-15);  // (0 + 0 + 0.03 + 0.01) / 4: expansion counts as 0
  density_error({}, 1000.0, max, mean);
  EXPECT_EQ(max, 0.0);
  EXPECT_EQ(mean, 0.0);
}


TEST(Density, KernelAverageKeepsConstantsAndInteriorLinearFields) {
  // Shepard's average reproduces a constant everywhere, and a linear field where the
  // neighbourhood is symmetric (interior lattice particles); at the free edge it is biased
  // toward the interior, by less than the kernel's reach times the slope.
  const double s = 0.01;
  const Kernel<2> kernel(KernelType::cubic_spline, 2 * s);
  const Vec<2> lo = Vec<2>::Constant(0.3), hi = lo + Vec<2>::Constant(12 * s);
  const Points<2> x = to_points<2>(sample_box<2>(lo, hi, s));
  CellGrid<2> grid;
  grid.build(x, kernel.support_radius());
  const NeighborList fluid = grid.query(x, true);
  std::vector<double> constant(x.cols(), 3.5), linear(x.cols()), out;
  for (int i = 0; i < x.cols(); ++i) linear[i] = 2.0 + 40.0 * x(1, i);
  kernel_average<2>(kernel, x, fluid, constant, out);
  for (double v : out) EXPECT_NEAR(v, 3.5, 1e-12);
  kernel_average<2>(kernel, x, fluid, linear, out);
  for (int i = 0; i < x.cols(); ++i) {
    const double to_face = std::min((x.col(i) - lo).minCoeff(), (hi - x.col(i)).minCoeff());
    if (to_face >= kernel.support_radius())
      EXPECT_NEAR(out[i], linear[i], 1e-12) << "particle at " << x.col(i).transpose();
    else
      EXPECT_LT(std::abs(out[i] - linear[i]), 40.0 * kernel.support_radius());
  }
}

}  // namespace
}  // namespace ipsph
