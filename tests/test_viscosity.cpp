// The IP solver's implicit viscosity (energy/viscosity_energy.hpp): v* = (M + h K)^-1 M v^n,
// applied pair by pair without the sparse K, checked against the assembled K and against what
// the dissipation potential D(v) = 1/2 v^T K v guarantees:
//  (a) v* solves (M + h K) v* = M v^n with K = matrix(state), walls included, in 2D and 3D;
//  (b) K is symmetric, and D >= 0 (positive semidefinite);
//  (c) away from walls it conserves linear and angular momentum and leaves a rigid motion
//      (a translation plus a rotation) as it is, to round-off;
//  (d) it dissipates: the kinetic energy after the update is below the one before, by at least
//      2 h D(v*) (the update minimizes 1/2 |v - v^n|_M^2 + h D(v)).

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>

#include "energy/particle_state.hpp"
#include "energy/viscosity_energy.hpp"
#include "tests/tank_world.hpp"

namespace ipsph {
namespace {

using testing_support::flat;

constexpr double spacing = 0.01, nu = 1e-3, dt = 0.005;

/// A jittered block with random velocities: in the tank's corner (against two walls) or, with
/// `away`, in the middle of a tank large enough that no particle sees a wall sample.
template <int Dim>
struct ViscousCase {
  explicit ViscousCase(bool away) : world(testing_support::tank_world<Dim>(spacing, away ? 40 : 12, 1e6)) {
    const std::vector<int> counts = Dim == 2 ? std::vector<int>{8, 7} : std::vector<int>{5, 4, 4};
    world.fluid.position = testing_support::corner_block<Dim>(spacing, counts, 0.9, 0.1, 3);
    if (away) world.fluid.position.array() += 12 * spacing;
    world.fluid.velocity = testing_support::falling_velocities<Dim>(world.fluid.position.cols(), 5);
    state.update(world.fluid.position);
  }
  World<Dim> world;
  ParticleState<Dim> state{world};
  ViscosityEnergy<Dim> viscosity{nu};
};

template <typename T>
class Viscosity : public ::testing::Test {};
using Dims = ::testing::Types<std::integral_constant<int, 2>, std::integral_constant<int, 3>>;
TYPED_TEST_SUITE(Viscosity, Dims);

TYPED_TEST(Viscosity, TheUpdateSolvesTheAssembledSystem) {
  constexpr int Dim = TypeParam::value;
  ViscousCase<Dim> c(false);
  ASSERT_GT(c.state.boundary_neighbors.index.size(), 0u);  // walls take part
  // Samples of another volume than the particles' (rho0 V_b != m): the wall term's partner.
  for (double& v : c.world.boundary.volume) v *= 0.7;
  c.state.update(c.world.fluid.position);
  const Eigen::SparseMatrix<double> K = c.viscosity.matrix(c.state);
  const Eigen::VectorXd before = flat<Dim>(c.world.fluid.velocity);
  Points<Dim> v = c.world.fluid.velocity;
  const int iterations = c.viscosity.implicit_update(c.state, dt, v);
  EXPECT_GT(iterations, 1);
  const double m = c.world.fluid.mass;
  const Eigen::VectorXd after = flat<Dim>(v);
  const Eigen::VectorXd residual = m * after + dt * (K * after) - m * before;
  EXPECT_LT(residual.norm(), 1e-9 * (m * before).norm());
  EXPECT_GT((after - before).norm(), 1e-3 * before.norm());  // it did something
}

TYPED_TEST(Viscosity, KIsSymmetricPositiveSemidefinite) {
  constexpr int Dim = TypeParam::value;
  ViscousCase<Dim> c(false);
  const Eigen::MatrixXd K = Eigen::MatrixXd(c.viscosity.matrix(c.state));
  EXPECT_LT((K - K.transpose()).cwiseAbs().maxCoeff(), 1e-14 * K.cwiseAbs().maxCoeff());
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(K);
  EXPECT_GT(eigen.eigenvalues().minCoeff(), -1e-12 * eigen.eigenvalues().maxCoeff());
  EXPECT_GT(eigen.eigenvalues().maxCoeff(), 0.0);
}

TYPED_TEST(Viscosity, AwayFromWallsItConservesMomentumAndKeepsARigidMotion) {
  constexpr int Dim = TypeParam::value;
  ViscousCase<Dim> c(true);
  ASSERT_EQ(c.state.boundary_neighbors.index.size(), 0u);
  const double m = c.world.fluid.mass;
  const Points<Dim>& x = c.world.fluid.position;
  const Vec<Dim> centre = x.rowwise().mean();
  auto angular = [&](const Points<Dim>& v) {  // about the centre: z in 2D, the vector in 3D
    Eigen::Vector3d L = Eigen::Vector3d::Zero();
    for (int i = 0; i < x.cols(); ++i) {
      Eigen::Vector3d r = Eigen::Vector3d::Zero(), u = Eigen::Vector3d::Zero();
      r.head<Dim>() = x.col(i) - centre;
      u.head<Dim>() = v.col(i);
      L += m * r.cross(u);
    }
    return L;
  };
  Points<Dim> v = c.world.fluid.velocity;
  const Vec<Dim> momentum = m * v.rowwise().sum();
  const Eigen::Vector3d L = angular(v);
  c.viscosity.implicit_update(c.state, dt, v);
  // To CG's stop (a residual of 1e-10 of |M v^n|; the diagonal preconditioner does not keep
  // the sums exactly).
  EXPECT_LT((m * v.rowwise().sum() - momentum).norm(), 1e-8 * m * c.world.fluid.velocity.norm());
  EXPECT_LT((angular(v) - L).norm(), 1e-8 * std::max(L.norm(), m * spacing * c.world.fluid.velocity.norm()));
  EXPECT_GT((v - c.world.fluid.velocity).norm(), 1e-3 * c.world.fluid.velocity.norm());

  // A translation plus a rotation about the centre (about z, and in 3D about x as well).
  Points<Dim> rigid(Dim, x.cols());
  for (int i = 0; i < x.cols(); ++i) {
    const Vec<Dim> r = x.col(i) - centre;
    rigid.col(i) = Vec<Dim>::Constant(0.3);
    rigid(0, i) += -2.0 * r[1];
    rigid(1, i) += 2.0 * r[0];
    if constexpr (Dim == 3) rigid(1, i) += -1.5 * r[2], rigid(2, i) += 1.5 * r[1];
  }
  // K has no force on it (its residual is below CG's stop at the start: no iteration), and the
  // update leaves it as it is.
  const Eigen::VectorXd force = c.viscosity.matrix(c.state) * flat<Dim>(rigid);
  EXPECT_LT(dt * force.norm(), 1e-12 * m * flat<Dim>(rigid).norm());
  Points<Dim> w = rigid;
  EXPECT_EQ(c.viscosity.implicit_update(c.state, dt, w), 0);
  EXPECT_LT((w - rigid).cwiseAbs().maxCoeff(), 1e-10 * rigid.cwiseAbs().maxCoeff());
}

TYPED_TEST(Viscosity, ItDissipatesAtLeastTheStepsDissipation) {
  constexpr int Dim = TypeParam::value;
  ViscousCase<Dim> c(false);
  const double m = c.world.fluid.mass;
  Points<Dim> v = c.world.fluid.velocity;
  c.viscosity.implicit_update(c.state, dt, v);
  const double before = 0.5 * m * c.world.fluid.velocity.squaredNorm();
  const double after = 0.5 * m * v.squaredNorm();
  const double dissipation = c.viscosity.value(c.state, flat<Dim>(v));
  EXPECT_GT(dissipation, 0.0);
  // (M + h K) v* = M v^n gives 1/2 |v^n|^2_M = 1/2 |v*|^2_M + 1/2 |v* - v^n|^2_M + 2 h D(v*):
  // the kinetic energy falls by at least twice the step's dissipation h D(v*).
  const double gap = 0.5 * m * (v - c.world.fluid.velocity).squaredNorm();
  EXPECT_LE(after + 2 * dt * dissipation, before);
  EXPECT_NEAR(before, after + gap + 2 * dt * dissipation, 1e-9 * before);
}

}  // namespace
}  // namespace ipsph
