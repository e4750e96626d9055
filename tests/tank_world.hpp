#pragma once
// Fixtures shared by the energy and solver tests. A tank world, built without a scene file: a box container
// [0, cells s]^Dim with two layers of boundary samples (the fluid lattice continued, with the
// particle rest volume), r_s = 2 s, mass calibrated so a lattice particle has rho0 = 1000.

#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

#include "common/structured_hessian.hpp"
#include "scenes/scene.hpp"
#include "sph/sampling.hpp"
#include "sph/world.hpp"

namespace ipsph::testing_support {

/// Lattice origin + k spacing, k in [0, per_axis)^Dim.
template <int Dim>
Points<Dim> lattice(int per_axis, double spacing, double origin) {
  int n = 1;
  for (int d = 0; d < Dim; ++d) n *= per_axis;
  Points<Dim> x(Dim, n);
  for (int i = 0; i < n; ++i) {
    int rest = i;
    for (int d = 0; d < Dim; ++d) {
      x(d, i) = origin + (rest % per_axis) * spacing;
      rest /= per_axis;
    }
  }
  return x;
}

/// A lattice block of counts[d] particles (spacing compression * s) in the tank's lower
/// corner, jittered by +-jitter s; feasible (every particle at least 0.25 s from the walls).
template <int Dim>
Points<Dim> corner_block(double spacing, const std::vector<int>& counts, double compression,
                         double jitter, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-jitter, jitter);
  int n = 1;
  for (int d = 0; d < Dim; ++d) n *= counts[d];
  Points<Dim> x(Dim, n);
  for (int k = 0; k < n; ++k) {
    int rest = k;
    for (int d = 0; d < Dim; ++d) {
      const int idx = rest % counts[d];
      rest /= counts[d];
      x(d, k) = spacing * std::max(0.25, compression * (idx + 0.5) + u(rng));
    }
  }
  return x;
}

/// Random velocities of n particles toward the floor: each component uniform in +-0.5 m/s, the
/// vertical one 0.5 m/s lower.
template <int Dim>
Points<Dim> falling_velocities(long n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> speed(-0.5, 0.5);
  Points<Dim> v(Dim, n);
  for (long k = 0; k < n; ++k)
    for (int d = 0; d < Dim; ++d) v(d, k) = speed(rng) - (d == 1 ? 0.5 : 0.0);
  return v;
}

/// The block sizes the solver tests use: 7 x 6 in 2D, 4 x 4 x 3 in 3D.
inline std::vector<int> block_counts(int dim) {
  return dim == 2 ? std::vector<int>{7, 6} : std::vector<int>{4, 4, 3};
}

template <int Dim>
World<Dim> tank_world(double spacing, int cells, double bulk_modulus,
                      KernelType kernel = KernelType::cubic_spline) {
  World<Dim> world;
  world.spacing = spacing;
  world.kernel = Kernel<Dim>(kernel, 2 * spacing);
  world.rest_density = 1000;
  world.bulk_modulus = bulk_modulus;
  world.fluid.mass = world.rest_density / lattice_kernel_sum(world.kernel, spacing);
  world.fluid.rest_volume = world.fluid.mass / world.rest_density;
  Collider<Dim> box;
  box.type = ColliderType::box_container;
  box.min = Vec<Dim>::Zero();
  box.max = Vec<Dim>::Constant(cells * spacing);
  world.colliders.push_back(box);
  const std::vector<Vec<Dim>> samples = sample_box_container<Dim>(box.min, box.max, spacing, 2);
  world.boundary.position.resize(Dim, static_cast<int>(samples.size()));
  for (size_t b = 0; b < samples.size(); ++b) world.boundary.position.col(b) = samples[b];
  world.boundary.volume.assign(samples.size(), world.fluid.rest_volume);
  world.boundary.collider.assign(samples.size(), 0);
  return world;
}

/// The solver tests' falling block in `world` (a tank_world of that spacing): corner_block's
/// jittered lattice at 0.99 s (block_counts, jitter 0.1 s), falling_velocities, gravity -9.81.
template <int Dim>
void drop_corner_block(World<Dim>& world, double spacing, unsigned velocity_seed) {
  world.gravity = Vec<Dim>::Zero();
  world.gravity[1] = -9.81;
  world.fluid.position = corner_block<Dim>(spacing, block_counts(Dim), 0.99, 0.1, 11);
  world.fluid.velocity = falling_velocities<Dim>(world.fluid.position.cols(), velocity_seed);
}

/// A 2D scene without a file: a box tank `width` wide and `tank_height` high, water at rest up
/// to `depth` (solver sections at their defaults).
inline Scene still_tank_scene(const std::string& name, double width, double depth,
                              double tank_height, double spacing) {
  Scene scene;
  scene.file = name;
  scene.dimension = 2;
  scene.particle_spacing = spacing;
  scene.gravity = {0.0, -9.81};
  FluidBlock block;
  block.min = {0.0, 0.0};
  block.max = {width, depth};
  scene.blocks.push_back(block);
  ColliderSpec tank;
  tank.type = "box";
  tank.min = {0.0, 0.0};
  tank.max = {width, tank_height};
  scene.colliders.push_back(tank);
  return scene;
}

/// Views between Dim by N positions and the flat vector the minimizer works on.
template <int Dim>
Eigen::Map<const Points<Dim>> as_points(const Eigen::VectorXd& x) {
  return Eigen::Map<const Points<Dim>>(x.data(), Dim, x.size() / Dim);
}
template <int Dim>
Eigen::VectorXd flat(const Points<Dim>& x) {
  return Eigen::Map<const Eigen::VectorXd>(x.data(), x.size());
}

/// Dense H = blockdiag(B_i) + R^T diag(w) R + extra, for checks on small cases.
template <int Dim>
Eigen::MatrixXd dense_hessian(const StructuredHessian& parts) {
  const int n = parts.size();
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(n, n);
  for (int i = 0; i < parts.nodes(); ++i)
    H.template block<Dim, Dim>(Dim * i, Dim * i) += parts.block<Dim>(i);
  if (parts.rows.rows() > 0) {
    const Eigen::MatrixXd R = Eigen::MatrixXd(parts.rows);
    H += R.transpose() * parts.weights.asDiagonal() * R;
  }
  for (const auto& t : parts.extra) H(t.row(), t.col()) += t.value();
  return H;
}

/// Small dense problems run on one thread: OpenMP regions on tiny loops only cost time, the
/// more so on a loaded machine. Restores the thread count afterwards.
class SingleThreadTest : public ::testing::Test {
 protected:
  void SetUp() override {
    threads_ = omp_get_max_threads();
    omp_set_num_threads(1);
  }
  void TearDown() override { omp_set_num_threads(threads_); }

 private:
  int threads_ = 1;
};

/// Typed-test parameters: the dimension, named "2d" and "3d".
using Dimensions = ::testing::Types<std::integral_constant<int, 2>, std::integral_constant<int, 3>>;
class DimensionName {
 public:
  template <class T>
  static std::string GetName(int) {
    return std::to_string(T::value) + "d";
  }
};

}  // namespace ipsph::testing_support
