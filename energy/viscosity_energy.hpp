#pragma once
// Viscosity as a dissipation potential in the velocity (docs/design.md §1, optional terms):
//   D(v) = 1/2 sum_pairs k_ij ((v_i - v_j) . r_hat_ij)^2 + 1/2 sum_(i,b) k_ib (v_i . r_hat_ib)^2,
//   k_ij = -2 (d + 2) nu m_i m_j / rho0 * W'(r) r / (r^2 + 0.01 h^2)  (>= 0, W' <= 0),
// whose force -dD/dv_i is the SPH Laplacian viscosity of Morris et al. (1997); boundary
// samples (v_b = 0) make walls no-slip in the same form. It is applied implicitly and split
// from the pressure, as in Weiler et al. (2018) and DFSPH: before the Newton solve,
//   v* = argmin 1/2 |v - v^n|_M^2 + h D(v),   i.e. (M + h K) v* = M v^n,
// a quadratic problem solved exactly (conjugate gradients, SPD) with pairs lagged at x^n. The
// solve applies M + h K pair by pair (each particle's coefficients k_ij and directions, and its
// wall block), without assembling K; matrix() assembles the same K for D(v) and the tests.

#include <Eigen/Sparse>

#include "energy/particle_state.hpp"

namespace ipsph {

template <int Dim>
class ViscosityEnergy {
 public:
  explicit ViscosityEnergy(double kinematic_viscosity) : viscosity_(kinematic_viscosity) {}
  std::string name() const { return "viscosity"; }
  double viscosity() const { return viscosity_; }

  /// K with D(v) = 1/2 v^T K v for the pairs of the state (Dim N square, both triangles).
  Eigen::SparseMatrix<double> matrix(const ParticleState<Dim>& state) const;

  /// D(v) for flat velocities v.
  double value(const ParticleState<Dim>& state, const Eigen::VectorXd& v) const {
    return 0.5 * v.dot(matrix(state) * v);
  }

  /// v* = (M + h K)^{-1} M v (M = m I); returns the CG iterations used. Throws
  /// std::runtime_error if CG does not reach its tolerance (the velocity is then unusable).
  int implicit_update(const ParticleState<Dim>& state, double dt, Points<Dim>& velocity) const;

 private:
  double viscosity_;
};

}  // namespace ipsph
