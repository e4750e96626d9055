#pragma once
// One potential term Psi(x) of the incremental potential (docs/design.md §1): value, gradient
// and a Hessian added into the structured parts, plus, for terms that restrict motion, a
// feasibility test and the largest feasible step. Terms see the evaluation point through a
// ParticleState; a term with state of its own across a time step (the barrier's stiffness,
// the bulk term's monotone active set) sets it in begin_step.

#include <Eigen/Core>
#include <limits>
#include <string>

#include "common/structured_hessian.hpp"
#include "energy/particle_state.hpp"

namespace ipsph {

/// How a term's Hessian is made positive semi-definite (an argument, never a global).
enum class HessianMode {
  exact,         // the true Hessian (for derivative tests)
  projected,     // each piece projected to PSD in closed form
  gauss_newton,  // bulk: rank-one terms only; others as projected
  lumped,        // bulk: rank-one terms + the projected pair blocks lumped onto the diagonal
                 // blocks (keeps H = block diagonal + R^T W R, so the Schur step applies)
};

/// What a term may need to know when a time step begins.
template <int Dim>
struct StepStart {
  const Points<Dim>& position;  // x^n, Dim by N
  const Points<Dim>& velocity;  // v^n entering the potential (after the viscosity solve)
  double dt;                    // h
  double time_next;             // t^{n+1}, where the colliders are evaluated
};

template <int Dim>
class EnergyTerm {
 public:
  virtual ~EnergyTerm() = default;
  virtual std::string name() const = 0;
  /// Called once per time step before any evaluation.
  virtual void begin_step(const StepStart<Dim>& /*step*/) {}
  virtual double value(const ParticleState<Dim>& state) const = 0;
  /// Adds dPsi/dx (flat, Dim N) into gradient.
  virtual void add_gradient(const ParticleState<Dim>& state, Eigen::VectorXd& gradient) const = 0;
  /// Adds weight * d2Psi/dx2 into the structured parts (Dim blocks). May update the term's
  /// per-step model (the bulk term's monotone active set remembers the rows it assembled).
  virtual void add_hessian(const ParticleState<Dim>& state, double weight, HessianMode mode,
                           StructuredHessian& hessian) = 0;
  /// False if positions x (at collider time `time`) lie where Psi is +inf.
  virtual bool feasible(const Points<Dim>& /*x*/, double /*time*/) const { return true; }
  /// Largest alpha such that x + alpha * direction stays feasible for this term.
  virtual double max_step(const Points<Dim>& /*x*/, const Points<Dim>& /*direction*/,
                          double /*time*/) const {
    return std::numeric_limits<double>::infinity();
  }
};

}  // namespace ipsph
