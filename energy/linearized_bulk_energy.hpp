#pragma once
// The linearized bulk energy (after Xie et al. 2023): the volume ratio of every particle is
// linearized about the step's start,
//   J_i(x) ~ J_i^n (1 + h div v_i) = J_i^n + dJ_i/dx|_{x^n} (x - x^n),
// with div v_i the SPH divergence of v = (x - x^n) / h on the neighbourhood at x^n (for the
// SPH density the two forms are the same: h div v_i = -(rho_i(x) - rho_i^n) / rho_i^n to first
// order, and dJ = -(rho0 / rho^2) d rho). The energy keeps the bulk term's form,
//   Psi = sum_i V0 (kappa / 2) e_i^2,  e_i = min(J_i - 1, 0) (or J_i - 1),
// plus the boundary samples' share (BulkSettings::boundary_energy), and is therefore
// piecewise quadratic in x: its Gauss-Newton Hessian is exact, one linear solve per active
// set, no neighbour search inside the step. What it gives up: J is exact only to first order
// in the displacement, so the real compression after a large step can be far above the
// model's (measured in docs/solver.md).

#include <vector>

#include "energy/bulk_energy.hpp"

namespace ipsph {

template <int Dim>
class LinearizedBulkEnergy : public EnergyTerm<Dim> {
 public:
  LinearizedBulkEnergy(const World<Dim>& world, const BulkSettings& settings)
      : world_(world), bulk_(settings), start_state_(world) {}
  std::string name() const override { return "bulk_linearized"; }

  /// Linearizes at x^n with the colliders (and moving samples) at t^{n+1}.
  void begin_step(const StepStart<Dim>& step) override;
  double value(const ParticleState<Dim>& state) const override;
  void add_gradient(const ParticleState<Dim>& state, Eigen::VectorXd& gradient) const override;
  void add_hessian(const ParticleState<Dim>& state, double weight, HessianMode mode,
                   StructuredHessian& hessian) override;

  /// The linearized volume ratios at x: fluid particles, then the samples of the rows.
  Eigen::VectorXd volume_ratios(const Points<Dim>& x) const;

 private:
  /// e of each row at x, and its energy volume (V0 or V_b).
  Eigen::VectorXd strains(const Points<Dim>& x) const;

  const World<Dim>& world_;
  BulkEnergy<Dim> bulk_;  // the strain clamp and the rows dJ/dx
  ParticleState<Dim> start_state_;
  Points<Dim> start_;                                  // x^n
  Eigen::SparseMatrix<double, Eigen::RowMajor> rows_;  // dJ/dx at x^n: particles, then samples
  Eigen::VectorXd start_ratio_, volume_;               // J^n and V of every row
  std::vector<int> owner_;                             // particle, or -1 - b
  std::vector<char> sticky_;                           // monotone active set (per row)
};

}  // namespace ipsph
