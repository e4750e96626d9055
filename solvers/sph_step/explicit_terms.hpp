#pragma once
// The non-pressure parts the explicit SPH solvers share: Monaghan's (1992) artificial
// viscosity and the laminar viscosity of Morris et al. (1997) as pair terms, the position
// update with optional XSPH smoothing (Monaghan 1989), and the checks at the end of a step.

#include <algorithm>
#include <vector>

#include "solvers/sph_step/neighborhood.hpp"
#include "sph/world.hpp"

namespace ipsph {

/// The viscous pair terms of one step. h = r_s / 2 is the smoothing length of the AV term,
/// eps2 = 0.01 h^2 keeps 1 / r^2 finite.
template <int Dim>
struct ViscousPairs {
  double mass = 0;
  double alpha = 0;        // Monaghan alpha (0: off)
  double sound_speed = 0;  // c of the AV term
  double nu = 0;           // kinematic viscosity (0: off)
  double smoothing = 0, eps2 = 0;

  ViscousPairs(const World<Dim>& world, double artificial_viscosity, double c)
      : mass(world.fluid.mass),
        alpha(artificial_viscosity),
        sound_speed(c),
        nu(world.viscosity),
        smoothing(0.5 * world.support_radius()),
        eps2(0.01 * smoothing * smoothing) {}

  /// The AV coefficient Pi of a pair approaching with vr = (v_i - v_j) . r (0 when receding),
  /// added to p_i / rho_i^2 + p_j / rho_j^2; mean_density is that of the pair.
  double artificial(double vr, double r2, double mean_density) const {
    if (!(alpha > 0 && vr < 0)) return 0.0;
    const double mu = smoothing * vr / (r2 + eps2);
    return -alpha * sound_speed * mu / mean_density;
  }
  /// Morris et al.'s laminar acceleration on i from a fluid neighbour of density rho_j.
  Vec<Dim> laminar(double rho_j, double vr, double r2, const Vec<Dim>& grad) const {
    if (!(nu > 0)) return Vec<Dim>::Zero();
    return mass * 2.0 * (Dim + 2) * nu / rho_j * vr / (r2 + eps2) * grad;
  }
};

/// x += dt v, or with XSPH epsilon > 0 x += dt (v_i + eps sum_j m / rho_ij (v_j - v_i) W_ij)
/// (the velocities themselves stay unsmoothed).
template <int Dim>
void advance_positions(World<Dim>& world, const NeighborList& neighbors,
                       const std::vector<double>& density, double xsph, double dt) {
  FluidParticles<Dim>& fluid = world.fluid;
  if (!(xsph > 0)) {
    fluid.position += dt * fluid.velocity;
    return;
  }
  const int n = fluid.size();
  const Points<Dim>& x = fluid.position;
  const double m = fluid.mass;
  Points<Dim> smoothed = fluid.velocity;
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    Vec<Dim> correction = Vec<Dim>::Zero();
    neighbors.for_each(i, [&](int j) {
      correction += m / (0.5 * (density[i] + density[j])) *
                    (fluid.velocity.col(j) - fluid.velocity.col(i)) *
                    world.kernel.value(x.col(i) - x.col(j));
    });
    smoothed.col(i) += xsph * correction;
  }
  fluid.position += dt * smoothed;
}

/// What an explicit solver's step reports to the run loop (each solver says of which state
/// its density errors are).
struct ExplicitStepStats {
  double max_density_error = 0;  // compression rho / rho0 - 1 clamped at 0
  double mean_density_error = 0;
  double max_speed = 0;  // after the step
  int penetrations = 0;  // particles outside a collider after the step
  bool finite = true;
};

/// The state after a step: finite, the largest speed, particles outside a collider.
struct StepEnd {
  bool finite = true;
  double max_speed = 0;
  int penetrations = 0;
};

/// Checks the world after a step that ended at time t_end (colliders there).
template <int Dim>
StepEnd end_of_step(const World<Dim>& world, double t_end) {
  const FluidParticles<Dim>& fluid = world.fluid;
  StepEnd end;
  end.finite = fluid.position.allFinite() && fluid.velocity.allFinite();
  end.max_speed = fluid.size() > 0 && end.finite ? fluid.velocity.colwise().norm().maxCoeff() : 0.0;
  if (end.finite) end.penetrations = count_penetrations(world, fluid.position, t_end);
  return end;
}

}  // namespace ipsph
