#pragma once
// One potential term Psi(x) of the incremental potential (DESIGN §1): value, gradient and a
// Hessian added into the structured parts, plus the largest feasible step for terms that
// restrict motion. Terms see the evaluation point through a ParticleState.

#include <Eigen/Core>
#include <limits>
#include <string>

#include "energy/hessian_parts.hpp"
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

template <int Dim>
class EnergyTerm {
 public:
  virtual ~EnergyTerm() = default;
  virtual std::string name() const = 0;
  virtual double value(const ParticleState<Dim>& state) const = 0;
  /// Adds dPsi/dx (flat, Dim N) into gradient.
  virtual void add_gradient(const ParticleState<Dim>& state, Eigen::VectorXd& gradient) const = 0;
  /// Adds weight * d2Psi/dx2 into the structured parts.
  virtual void add_hessian(const ParticleState<Dim>& state, double weight, HessianMode mode,
                           HessianParts<Dim>& parts) const = 0;
  /// Largest alpha such that state.position + alpha * direction stays feasible for this term.
  virtual double max_step(const ParticleState<Dim>& /*state*/,
                          const Points<Dim>& /*direction*/) const {
    return std::numeric_limits<double>::infinity();
  }
};

}  // namespace ipsph
