#pragma once
// Weakly compressible SPH (the baseline, docs/design.md §3).
//
// Tait equation of state p = B ((rho/rho0)^gamma - 1), gamma = 7, clamped at p >= 0
// (Monaghan 1994; Becker & Teschner 2007), with B = rho0 c^2 / gamma: c from the bulk modulus
// (c^2 = kappa / rho0, so B = kappa / gamma) or an artificial sound speed. Symmetric pressure
// force, Monaghan (1992) artificial viscosity, optional XSPH (Monaghan 1989) and laminar
// viscosity (Morris et al. 1997), symplectic Euler, CFL step h <= lambda r_s / (c + |v|max).
// Boundary samples feel the particle's own pressure (pressure mirroring, Akinci et al. 2012).

#include <string>
#include <vector>

#include "scenes/scene.hpp"  // WcsphSettings: the scene's section solvers.wcsph
#include "solvers/sph_step/explicit_terms.hpp"
#include "solvers/sph_step/neighborhood.hpp"
#include "sph/world.hpp"

namespace ipsph {

/// The density errors are those of the state the step started from.
using WcsphStepStats = ExplicitStepStats;

template <int Dim>
class TimeStepWcsph {
 public:
  static constexpr double gamma = 7.0;

  TimeStepWcsph(World<Dim>& world, const WcsphSettings& settings);

  double sound_speed() const { return sound_speed_; }
  double tait_stiffness() const { return tait_stiffness_; }  // B, Pa

  /// The CFL step for the current velocities (the force criterion 0.25 sqrt(r_s/2 / |a|max)
  /// from the last step also applies, Monaghan 1992).
  double stable_dt() const;

  /// Advances the world by dt at simulated time t (colliders at t + dt for penetration counts).
  WcsphStepStats step(double t, double dt);

  /// What stable_dt and evaluate carry from the last step (for a checkpoint).
  double last_max_acceleration() const { return max_acceleration_; }
  double state_time() const { return time_; }
  void restore(double time, double max_acceleration) {
    time_ = time;
    max_acceleration_ = max_acceleration;
  }

  /// Density and pressure of the current state (recomputed).
  void evaluate(std::vector<double>& density, std::vector<double>& pressure);

 private:
  void compute_density_and_pressure(double t);

  World<Dim>& world_;
  WcsphSettings settings_;
  double sound_speed_ = 0, tait_stiffness_ = 0;
  Neighborhood<Dim> neighborhood_;
  std::vector<double> density_, pressure_;
  double time_ = 0;
  Points<Dim> acceleration_;
  double max_acceleration_ = 0;
};

}  // namespace ipsph
