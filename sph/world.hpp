#pragma once
// Everything a solver sees of a scene: particles, boundary samples, colliders, kernel,
// material and gravity. Built by scenes/ from a scene file; solvers take it explicitly.

#include <optional>
#include <vector>

#include "sph/colliders.hpp"
#include "sph/kernel.hpp"
#include "sph/particles.hpp"

namespace ipsph {

template <int Dim>
struct World {
  Kernel<Dim> kernel{KernelType::cubic_spline, 1.0};
  double spacing = 0;           // s
  double rest_density = 1000;   // rho0
  double bulk_modulus = 2.2e9;  // kappa
  double viscosity = 0;         // kinematic, m^2/s
  Vec<Dim> gravity = Vec<Dim>::Zero();
  bool has_gravity() const { return gravity.squaredNorm() > 0; }

  FluidParticles<Dim> fluid;
  BoundarySamples<Dim> boundary;       // empty without colliders
  std::vector<Collider<Dim>> colliders;

  double support_radius() const { return kernel.support_radius(); }

  /// True if any collider has a prescribed velocity (its boundary samples move with it).
  bool has_moving_colliders() const {
    for (const Collider<Dim>& c : colliders)
      if (c.velocity.squaredNorm() > 0) return true;
    return false;
  }
  /// Boundary samples at time t: each shifted by its collider's velocity times t.
  void boundary_at(double t, BoundarySamples<Dim>& out) const {
    out = boundary;
    for (int b = 0; b < boundary.size(); ++b)
      out.position.col(b) += t * colliders[boundary.collider[b]].velocity;
  }
};

/// Number of particles of x at or beyond a collider surface (distance <= 0) at time t.
template <int Dim>
int count_penetrations(const World<Dim>& world, const Points<Dim>& x, double t) {
  int count = 0;
  for (int i = 0; i < x.cols(); ++i) {
    for (const Collider<Dim>& c : world.colliders) {
      if (c.distance(x.col(i), t) <= 0) {
        ++count;
        break;
      }
    }
  }
  return count;
}

}  // namespace ipsph
