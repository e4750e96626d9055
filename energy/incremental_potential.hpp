#pragma once
// The incremental potential of one implicit Euler step (DESIGN §1):
//   E(x) = 1/2 sum_i m |x_i - (x^n_i + h v^n_i)|^2 + h^2 sum_terms Psi_term(x),
// summing only the terms the scene configures (gravity, bulk, one barrier per collider).
// Evaluations share a cached ParticleState (neighbours, densities) for the last point seen.

#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "energy/barrier_energy.hpp"
#include "energy/bulk_energy.hpp"
#include "energy/inertia_energy.hpp"

namespace ipsph {

struct PotentialSettings {
  BulkSettings bulk;
  HessianMode hessian_mode = HessianMode::gauss_newton;
  double barrier_distance = 0;   // d_hat, m (0: spacing / 2)
  double barrier_stiffness = 0;  // kappa_b (0: mass / h^2, set each step)
  bool monotone_active_set = true;  // bulk rows, once in a step's Hessian, stay for the step
  double neighbor_skin = 0;         // Verlet skin as a fraction of r_s (0: exact lists)
};

template <int Dim>
class IncrementalPotential {
 public:
  IncrementalPotential(const World<Dim>& world, const PotentialSettings& settings);

  /// Names of the assembled terms, e.g. {"inertia", "gravity", "bulk", "barrier:box"}.
  std::vector<std::string> term_names() const;

  /// Sets x^n, v^n, the step h and the time t^{n+1} at which colliders are evaluated.
  void begin_step(const Points<Dim>& position, const Points<Dim>& velocity, double dt,
                  double time_next);

  /// x^n + h v^n + h^2 g: where the particles go without internal forces.
  const Points<Dim>& prediction() const { return prediction_; }
  double dt() const { return dt_; }

  double value(const Points<Dim>& x);  // +inf where infeasible
  void gradient(const Points<Dim>& x, Eigen::VectorXd& gradient);
  void hessian(const Points<Dim>& x, HessianParts<Dim>& parts);
  /// Largest alpha keeping x + alpha p feasible for every barrier (inf without colliders).
  double max_step(const Points<Dim>& x, const Points<Dim>& p);
  /// max_i |rho_i(x + p) - rho_i(x)| / rho0 (one density evaluation at x + p).
  double max_density_change(const Points<Dim>& x, const Points<Dim>& p);
  /// Smallest particle-collider distance at x (inf without colliders).
  double min_boundary_distance(const Points<Dim>& x);

  const ParticleState<Dim>& state_at(const Points<Dim>& x);
  const BulkEnergy<Dim>& bulk() const { return *bulk_; }
  const std::vector<std::unique_ptr<BarrierEnergy<Dim>>>& barriers() const { return barriers_; }
  double barrier_distance() const { return barrier_distance_; }

  double neighbor_seconds() const { return state_.neighbor_seconds + probe_.neighbor_seconds; }
  long neighbor_rebuilds() const { return state_.rebuilds + probe_.rebuilds; }
  double assembly_seconds() const { return assembly_seconds_; }

 private:
  const World<Dim>& world_;
  PotentialSettings settings_;
  double dt_ = 0, barrier_distance_ = 0;
  Points<Dim> prediction_;
  InertiaEnergy<Dim> inertia_;
  std::unique_ptr<GravityEnergy<Dim>> gravity_;
  std::unique_ptr<BulkEnergy<Dim>> bulk_;
  std::vector<std::unique_ptr<BarrierEnergy<Dim>>> barriers_;
  ParticleState<Dim> state_, probe_;
  std::vector<char> sticky_rows_;
  double assembly_seconds_ = 0;
};

}  // namespace ipsph
