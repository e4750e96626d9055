#pragma once
// Bulk (incompressibility) energy, DESIGN §1:
//   Psi = sum_i V0 (kappa / 2) e_i^2,   e_i = J_i - 1 (or min(J_i - 1, 0), compression only),
//   plus the same for boundary samples near the fluid (see BulkSettings::boundary_energy),
//   J_i = rho0 / rho_i with the SPH density of sph/density.hpp (boundary samples included).
// Derivatives, with dJ_i = -(rho0 / rho_i^2) d rho_i:
//   grad Psi_i = V0 kappa e_i dJ_i,
//   hess Psi_i = V0 kappa [(chi_i + 2 e_i / J_i) dJ_i dJ_i^T - e_i (rho0 / rho_i^2) d2 rho_i],
// chi_i = 1 where e_i is active. d2 rho_i is a sum of pair blocks [A -A; -A A] with
// A = m hess W(x_i - x_j) (and A = rho0 V_b hess W for a boundary sample, on (i, i) only).
// Projection (HessianMode::projected): the rank-one coefficient clamped at >= 0 and each pair
// block projected in closed form (eigenvalues W'' along r_hat and W'/r across it).
// Gauss-Newton: V0 kappa dJ_i dJ_i^T only. Both keep the rank-one term for particles just
// outside the active set (J_i < 1 + margin), so Newton does not chatter on the active set.

#include "energy/energy_term.hpp"

namespace ipsph {

struct BulkSettings {
  double bulk_modulus = 2.2e9;   // kappa, Pa
  bool compression_only = true;  // e = min(J - 1, 0)
  double active_margin = 0.01;   // rank-one term also for J < 1 + margin
  // Boundary samples carry the same energy, V_b (kappa / 2) e_b^2 with rho_b from the fluid
  // and the samples around them. Without it a wall pushes with a_k only instead of the pair
  // form (a_k + a_b) of fluid-fluid neighbours: half the force of pressure mirroring, so the
  // layer at the wall compresses twice as much (measured: floor force 0.49 of the weight).
  bool boundary_energy = true;
};

template <int Dim>
class BulkEnergy : public EnergyTerm<Dim> {
 public:
  explicit BulkEnergy(const BulkSettings& settings) : settings_(settings) {}
  std::string name() const override { return "bulk"; }
  const BulkSettings& settings() const { return settings_; }

  double value(const ParticleState<Dim>& state) const override;
  void add_gradient(const ParticleState<Dim>& state, Eigen::VectorXd& gradient) const override;
  void add_hessian(const ParticleState<Dim>& state, double weight, HessianMode mode,
                   HessianParts<Dim>& parts) const override;

  /// Particles flagged here keep their rank-one term whatever their J (a monotone active set
  /// within one time step: once a particle's row is in the model it stays, which stops
  /// Newton from cycling on particles that flip between compressed and free). Null: none.
  void set_sticky_rows(const std::vector<char>* sticky) { sticky_ = sticky; }

  /// e_i for a density.
  double strain(double density, double rest_density) const {
    const double e = rest_density / density - 1.0;
    return settings_.compression_only ? std::min(e, 0.0) : e;
  }
  /// Pressure kappa (1 - J) of the energy (0 where the clamp is off).
  double pressure(double density, double rest_density) const {
    return -settings_.bulk_modulus * strain(density, rest_density);
  }

 private:
  void add_lumped_pair_blocks(const ParticleState<Dim>& state, double weight,
                              HessianParts<Dim>& parts) const;
  bool samples_carry_energy(const ParticleState<Dim>& state) const;
  std::vector<double> sample_pair_coefficients(const ParticleState<Dim>& state, double weight) const;
  BulkSettings settings_;
  const std::vector<char>* sticky_ = nullptr;
};

}  // namespace ipsph
