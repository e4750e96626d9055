#pragma once
// The incremental potential (energy/) seen as an optim::Problem: the glue between the
// potential and the minimizer, which know nothing of each other. Positions travel as flat
// vectors (Dim N) on the optim side and as Dim by N matrices on the energy side, mapped
// without copies.

#include "energy/incremental_potential.hpp"
#include "optim/problem.hpp"
#include "solvers/ip/newton_trace.hpp"

namespace ipsph {

template <int Dim>
Eigen::Map<const Points<Dim>> as_points(const Eigen::VectorXd& x) {
  return Eigen::Map<const Points<Dim>>(x.data(), Dim, x.size() / Dim);
}

template <int Dim>
class PotentialProblem : public Problem {
 public:
  /// density_tolerance > 0: Newton may stop only once a step changes no density by more than
  /// density_tolerance rho0 (docs/design.md §2a); with a compression-only bulk energy, no
  /// density's compressed part with the Gauss-Newton model
  /// (IncrementalPotential::max_density_change).
  PotentialProblem(IncrementalPotential<Dim>& potential, double density_tolerance)
      : potential_(potential), density_tolerance_(density_tolerance) {}
  /// Rows switched on along a Newton step (Problem::activations): those the step would
  /// compress by more than `fraction` of the density tolerance (of 1e-3 without one).
  void set_activation_fraction(double fraction) { activation_fraction_ = fraction; }

  double value(const Eigen::VectorXd& x) override { return potential_.value(as_points<Dim>(x)); }
  double value_near(const Eigen::VectorXd& x) override {
    return potential_.value_near(as_points<Dim>(x));
  }
  void gradient(const Eigen::VectorXd& x, Eigen::VectorXd& g) override {
    potential_.gradient(as_points<Dim>(x), g);
  }
  void hessian(const Eigen::VectorXd& x, StructuredHessian& h) override {
    potential_.hessian(as_points<Dim>(x), h);
    note_hessian(x, h);
  }
  void gradient_and_hessian(const Eigen::VectorXd& x, Eigen::VectorXd& g, StructuredHessian& h) override {
    potential_.gradient_and_hessian(as_points<Dim>(x), g, h);
    note_hessian(x, h);
  }
  /// What the minimizer's later questions need of the Hessian at x: its rows' owners and
  /// weights, the densities there, and (tracing) the active-set change.
  void note_hessian(const Eigen::VectorXd& x, const StructuredHessian& h) {
    row_owner_ = h.row_owner;
    row_active_.resize(h.row_owner.size());
    for (size_t k = 0; k < row_active_.size(); ++k) row_active_[k] = h.weights[static_cast<long>(k)] > 0;
    const ParticleState<Dim>& state = potential_.state_at(as_points<Dim>(x));
    linearization_density_ = state.density;
    if (tracing_) {
      std::vector<int> active;  // rows of weight 0 hold a pattern, not a constraint
      for (size_t k = 0; k < row_owner_.size(); ++k)
        if (row_active_[k]) active.push_back(row_owner_[k]);
      last_change_ = changes_.next(active, state.fluid_neighbors);
    }
  }
  /// Diagnostics: count active-set and neighbour changes between linearization points.
  void set_tracing(bool on) { tracing_ = on; }
  /// A new time step: the next linearization point has no predecessor.
  void begin_step() { changes_.reset(); }
  /// The change at the last Hessian (with tracing on).
  const IterateChange& last_change() const { return last_change_; }
  double max_step(const Eigen::VectorXd& x, const Eigen::VectorXd& p) override {
    return potential_.max_step(as_points<Dim>(x), as_points<Dim>(p));
  }
  void activations(const Eigen::VectorXd& x, const StructuredHessian& h, const Eigen::VectorXd& p,
                   std::vector<RowActivation>& out) override {
    const double tolerance = density_tolerance_ > 0 ? density_tolerance_ : 1e-3;
    potential_.activations(as_points<Dim>(x), h, p, activation_fraction_ * tolerance, out);
  }
  bool accept_stop(const Eigen::VectorXd& x, const Eigen::VectorXd& p) override {
    if (!(density_tolerance_ > 0)) return true;
    return potential_.max_density_change(as_points<Dim>(x), as_points<Dim>(p)) <= density_tolerance_;
  }
  /// Owner of each row of the last Hessian: the particle, or -1 - b for boundary sample b.
  const std::vector<int>& row_owner() const { return row_owner_; }
  /// Per row of the last Hessian: weight > 0 (a constraint), else a row the pattern holds.
  const std::vector<char>& row_active() const { return row_active_; }
  /// Densities at the point of the last Hessian (where the last multipliers belong).
  const std::vector<double>& linearization_density() const { return linearization_density_; }

 private:
  IncrementalPotential<Dim>& potential_;
  double density_tolerance_;
  double activation_fraction_ = 0.3;  // IpSettings::activation_threshold's default
  std::vector<int> row_owner_;
  std::vector<char> row_active_;
  std::vector<double> linearization_density_;
  bool tracing_ = false;
  IterateChangeCounter changes_;
  IterateChange last_change_;
};

}  // namespace ipsph
