#include "energy/viscosity_energy.hpp"

#include <Eigen/IterativeLinearSolvers>

#include <stdexcept>
#include <string>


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
  auto block = [&](const Vec<Dim>& r, double partner_mass) -> Mat<Dim> {
    const double len = r.norm();
    if (len <= 0) return Mat<Dim>::Zero();
    const Vec<Dim> dir = r / len;
    const double k = -factor * m * partner_mass / rho0 * world.kernel.radial(len).first * len / (len * len + eps2);
    return k * dir * dir.transpose();
  };
  // Written straight into compressed columns (K is symmetric, so column block i holds the
  // blocks of row block i): block column i has the blocks of i and of its neighbours, in
  // index order (neighbour lists are sorted; i is merged in).
  const NeighborList& near = state.fluid_neighbors;
  Eigen::SparseMatrix<double> K(Dim * n, Dim * n);
  K.resizeNonZeros(static_cast<long>(Dim) * Dim * (n + static_cast<long>(near.index.size())));
  int* outer = K.outerIndexPtr();
  outer[0] = 0;
  for (int i = 0; i < n; ++i)
    for (int c = 0; c < Dim; ++c) outer[Dim * i + c + 1] = outer[Dim * i + c] + Dim * (near.count(i) + 1);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    // Each pair once from each side: +k on (i,i) and -k on (i,j).
    Mat<Dim> self = Mat<Dim>::Zero();
    int slot = 0, self_slot = -1;
    auto put = [&](int j, const Mat<Dim>& value) {
      for (int c = 0; c < Dim; ++c)
        for (int r = 0; r < Dim; ++r) {
          const int p = outer[Dim * i + c] + Dim * slot + r;
          K.innerIndexPtr()[p] = Dim * j + r;
          K.valuePtr()[p] = value(r, c);
        }
      ++slot;
    };
    near.for_each(i, [&](int j) {
      if (self_slot < 0 && j > i) self_slot = slot++;
      const Mat<Dim> b = block(Vec<Dim>(x.col(i) - x.col(j)), m);
      self += b;
      put(j, Mat<Dim>(-b));
    });
    if (state.has_boundary())
      state.boundary_neighbors.for_each(i, [&](int b) {
        self += block(Vec<Dim>(x.col(i) - state.boundary().position.col(b)), rho0 * world.boundary.volume[b]);
      });
    if (self_slot < 0) self_slot = slot;
    slot = self_slot;
    put(i, self);
  }
  return K;
}

template <int Dim>
int ViscosityEnergy<Dim>::implicit_update(const ParticleState<Dim>& state, double dt,
                                          Points<Dim>& velocity) const {
  const double m = state.world().fluid.mass;
  Eigen::SparseMatrix<double> A = matrix(state);
  A *= dt;  // in place: a scaled copy was an Eigen sparse assignment as dear as the matrix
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
