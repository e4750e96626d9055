#pragma once
// The energy inequality of one implicit Euler step (docs/design.md §2), checked afresh outside
// the minimizer. The step minimizes E(x) = 1/2 |x - x^n - h v^n|_M^2 + h^2 Psi(x), and x^n is
// a candidate of the same potential (feasible unless a moving collider has taken its place),
// so the minimizer x^{n+1} must satisfy E(x^{n+1}) <= E(x^n), i.e. divided by h^2
//   Psi(x^{n+1}) + 1/2 |v^{n+1} - v^n|_M^2  <=  Psi(x^n) + 1/2 |v^n|_M^2,
// with v^n the velocity that enters the potential (after the viscosity solve) and Psi at the
// step's barrier stiffness and collider time. A step that stops early, or in a worse local
// minimum than x^n, fails it. The margin (right minus left) is compared with the energy the
// stop tolerance allows: 1/2 sum_i m_i u^2 with u the velocity bound of the stop rule.
//
// The second figure is the step-to-step change of the total energy
// 1/2 |v|_M^2 + Psi(x), from (x^n, v^n before viscosity) to (x^{n+1}, v^{n+1}), with the same
// Psi. Implicit Euler dissipates it for a convex Psi; the SPH bulk energy is not convex, so
// an increase is possible and is reported, not asserted.

#include <cmath>
#include <limits>

#include "sph/types.hpp"

namespace ipsph {

struct StepEnergy {
  double margin = std::numeric_limits<double>::quiet_NaN();     // NaN: x^n infeasible
  double tolerance = 0;                                         // what the stop rule allows
  double total_change = std::numeric_limits<double>::quiet_NaN();

  bool checked() const { return std::isfinite(margin); }
  bool violated() const { return checked() && margin < -tolerance; }
};

/// 1/2 sum_i m |v_i|^2 for one particle mass m.
template <int Dim>
double kinetic_energy(double mass, const Points<Dim>& v) {
  return 0.5 * mass * v.squaredNorm();
}

/// The step's energy figures from Psi at both ends and the three velocities.
template <int Dim>
StepEnergy step_energy(double mass, double psi_start, double psi_end, const Points<Dim>& v_actual,
                       const Points<Dim>& v_potential, const Points<Dim>& v_next,
                       double velocity_bound) {
  StepEnergy e;
  e.tolerance = 0.5 * mass * static_cast<double>(v_next.cols()) * velocity_bound * velocity_bound;
  if (std::isfinite(psi_start) && std::isfinite(psi_end)) {
    e.margin = (psi_start + kinetic_energy<Dim>(mass, v_potential)) -
               (psi_end + kinetic_energy<Dim>(mass, Points<Dim>(v_next - v_potential)));
    e.total_change = (kinetic_energy<Dim>(mass, v_next) + psi_end) -
                     (kinetic_energy<Dim>(mass, v_actual) + psi_start);
  }
  return e;
}

}  // namespace ipsph
