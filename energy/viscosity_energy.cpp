#include "energy/viscosity_energy.hpp"

#include <Eigen/IterativeLinearSolvers>

#include <stdexcept>
#include <string>

#include "energy/assembly.hpp"

namespace ipsph {

template <int Dim>
Eigen::SparseMatrix<double> ViscosityEnergy<Dim>::matrix(const ParticleState<Dim>& state) const {
  const World<Dim>& world = state.world();
  const int n = state.size();
  const double m = world.fluid.mass, rho0 = world.rest_density;
  const double smoothing = 0.5 * world.support_radius();
  const double eps2 = 0.01 * smoothing * smoothing;
  const double factor = 2.0 * (Dim + 2) * viscosity_;
  const Points<Dim>& x = state.position;
  ThreadTriplets triplets;
  auto coefficient = [&](const Vec<Dim>& r, double partner_mass, Vec<Dim>& dir) {
    const double len = r.norm();
    if (len <= 0) return 0.0;
    dir = r / len;
    return -factor * m * partner_mass / rho0 * world.kernel.radial(len).first * len / (len * len + eps2);
  };
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    Mat<Dim> self = Mat<Dim>::Zero();
    // Each pair once from each side: row i gets +k on (i,i) and -k on (i,j).
    state.fluid_neighbors.for_each(i, [&](int j) {
      Vec<Dim> dir = Vec<Dim>::Zero();
      const double k = coefficient(Vec<Dim>(x.col(i) - x.col(j)), m, dir);
      const Mat<Dim> block = k * dir * dir.transpose();
      self += block;
      triplets.add<Dim>(i, j, Mat<Dim>(-block));
    });
    if (state.has_boundary()) {
      state.boundary_neighbors.for_each(i, [&](int b) {
        Vec<Dim> dir = Vec<Dim>::Zero();
        const double k = coefficient(Vec<Dim>(x.col(i) - state.boundary().position.col(b)),
                                     rho0 * world.boundary.volume[b], dir);
        self += k * dir * dir.transpose();
      });
    }
    triplets.add<Dim>(i, i, self);
  }
  std::vector<Eigen::Triplet<double>> all;
  triplets.gather(all);
  Eigen::SparseMatrix<double> K(Dim * n, Dim * n);
  K.setFromTriplets(all.begin(), all.end());
  return K;
}

template <int Dim>
int ViscosityEnergy<Dim>::implicit_update(const ParticleState<Dim>& state, double dt,
                                          Points<Dim>& velocity) const {
  const double m = state.world().fluid.mass;
  Eigen::SparseMatrix<double> A = dt * matrix(state);
  for (int k = 0; k < A.rows(); ++k) A.coeffRef(k, k) += m;
  Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper> cg;
  cg.setTolerance(1e-10);
  cg.compute(A);
  Eigen::Map<Eigen::VectorXd> v(velocity.data(), velocity.size());
  const Eigen::VectorXd rhs = m * v;
  const Eigen::VectorXd guess = v;
  v = cg.solveWithGuess(rhs, guess);
  if (cg.info() != Eigen::Success || !v.allFinite())
    throw std::runtime_error("the implicit viscosity solve (conjugate gradients) did not converge: " +
                             std::to_string(cg.iterations()) + " iterations, relative residual " +
                             std::to_string(cg.error()));
  return static_cast<int>(cg.iterations());
}

template class ViscosityEnergy<2>;
template class ViscosityEnergy<3>;

}  // namespace ipsph
