#pragma once
// The incremental potential of one implicit Euler step (docs/design.md §1):
//   E(x) = sum_k w_k Psi_k(x),  w = 1 for inertia 1/2 sum_i m |x_i - (x^n_i + h v^n_i)|^2,
//                               w = h^2 for every other term (gravity, bulk, one barrier per
//                               collider),
// a list of only the terms the scene configures. Value, gradient, Hessian and the feasible
// step bound loop over that list; the weight is applied here and nowhere else (to a term's
// value and gradient by the potential, to its Hessian by passing it in, since it scales the
// structured rows). Evaluations share a cached ParticleState (neighbours, densities) for
// the last point seen.

#include <memory>
#include <string>
#include <vector>

#include "energy/barrier_energy.hpp"
#include "energy/bulk_energy.hpp"
#include "energy/inertia_energy.hpp"
#include "energy/linearized_bulk_energy.hpp"

namespace ipsph {

struct PotentialSettings {
  BulkSettings bulk;
  HessianMode hessian_mode = HessianMode::gauss_newton;
  double barrier_distance = 0;      // d_hat, m (0: spacing / 2)
  double barrier_stiffness = 0;     // kappa_b (0: mass / h^2, set each step)
  bool monotone_active_set = true;  // bulk rows, once in a step's Hessian, stay for the step
  double neighbor_skin = 0;         // Verlet skin as a fraction of r_s (0: exact lists)
  // With exact lists: the skin of the neighbour candidates the potential's states share, as a
  // fraction of r_s (0: a search at every evaluation point). The lists are the same.
  double search_skin = 0.1;
  bool linearized_bulk = false;     // the bulk term linearized about x^n (LinearizedBulkEnergy)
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

  /// Back to the colliders at `time` (a step's start), for a step taken again from there:
  /// the states built at the discarded step's t^{n+1} no longer hold where colliders move.
  void rewind_to(double time);

  /// x^n + h v^n + h^2 g: where the particles go without internal forces.
  const Points<Dim>& prediction() const { return prediction_; }
  double dt() const { return dt_; }

  double value(const Points<Dim>& x);  // +inf where infeasible
  /// E at a point within a hair of the last evaluated one, on that point's neighbour lists
  /// (ParticleState::update_keeping_lists): for estimates only.
  double value_near(const Points<Dim>& x);
  void gradient(const Points<Dim>& x, Eigen::VectorXd& gradient);
  void hessian(const Points<Dim>& x, StructuredHessian& hessian);
  /// Both at x: the bulk term's gradient from the rows its Hessian wrote (BulkEnergy::
  /// add_gradient_from_rows) where they cover every particle with energy; the same gradient as
  /// gradient() to round-off.
  void gradient_and_hessian(const Points<Dim>& x, Eigen::VectorXd& gradient, StructuredHessian& hessian);
  /// Psi(x): the sum of the h^2-weighted terms, unweighted (gravity, bulk, barriers at this
  /// step's stiffness and collider time); +inf where infeasible. For the energy check.
  double potential_energy(const Points<Dim>& x);
  /// Largest alpha keeping x + alpha p feasible for every term (inf without colliders).
  double max_step(const Points<Dim>& x, const Points<Dim>& p);
  /// The bulk rows of `hessian` (the last Hessian, at x) that the step p (Dim N) would
  /// compress past `threshold` (BulkEnergy::activations).
  void activations(const Points<Dim>& x, const StructuredHessian& hessian, const Eigen::VectorXd& p,
                   double threshold, std::vector<RowActivation>& out) {
    bulk_->activations(state_at(x), hessian, p, threshold, out);
  }
  /// max_i |rho_i(x + p) - rho_i(x)| / rho0 (one density evaluation at x + p); with a
  /// compression-only bulk energy, of max(rho_i, rho0) (a density below rho0 carries no
  /// energy) with the Gauss-Newton Hessian model (see the definition).
  double max_density_change(const Points<Dim>& x, const Points<Dim>& p);
  /// Smallest particle-collider distance at x (inf without colliders).
  double min_boundary_distance(const Points<Dim>& x);

  const ParticleState<Dim>& state_at(const Points<Dim>& x);
  const BulkEnergy<Dim>& bulk() const { return *bulk_; }
  const std::vector<BarrierEnergy<Dim>*>& barriers() const { return barriers_; }
  double barrier_distance() const { return barrier_distance_; }

  double neighbor_seconds() const { return state_.neighbor_seconds + probe_.neighbor_seconds; }
  long neighbor_rebuilds() const { return state_.rebuilds + probe_.rebuilds; }
  double assembly_seconds() const { return assembly_seconds_; }

 private:
  /// A term and whether h^2 weights it (all but inertia).
  struct WeightedTerm {
    std::unique_ptr<EnergyTerm<Dim>> term;
    bool step_squared;
  };
  double weight(const WeightedTerm& t) const { return t.step_squared ? dt_ * dt_ : 1.0; }
  void hessian_at(const ParticleState<Dim>& state, StructuredHessian& hessian);
  /// The gradient at the state; the bulk term's from the rows of `hessian` (made at this state)
  /// where it can, the pair loop without one.
  void gradient_at(const ParticleState<Dim>& state, const StructuredHessian* hessian, Eigen::VectorXd& gradient);
  /// sum_k w_k Psi_k(x), or with potential_only the unweighted sum of the h^2 terms; +inf
  /// where a term is infeasible.
  double sum_of_values(const Points<Dim>& x, bool potential_only);
  double sum_of_values(const ParticleState<Dim>& s, bool potential_only) const;
  bool feasible(const Points<Dim>& x) const;  // every term accepts x (barriers: inside)
  template <class Term>
  Term* add_term(std::unique_ptr<Term> term, bool step_squared);

  const World<Dim>& world_;
  PotentialSettings settings_;
  double dt_ = 0, barrier_distance_ = 0;
  Points<Dim> prediction_;
  std::vector<WeightedTerm> terms_;
  BulkEnergy<Dim>* bulk_ = nullptr;          // in terms_, or standalone_bulk_
  std::unique_ptr<BulkEnergy<Dim>> standalone_bulk_;  // the pressure model of the linearized term
  std::vector<BarrierEnergy<Dim>*> barriers_;  // in terms_
  ParticleState<Dim> state_, probe_, near_;
  Eigen::VectorXd weighted_gradient_;  // scratch: the gradient of one weight group
  double assembly_seconds_ = 0;
};

}  // namespace ipsph
