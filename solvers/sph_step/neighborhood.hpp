#pragma once
// What the explicit SPH solvers (WCSPH, DFSPH) rebuild at the start of a step: the boundary
// samples where their colliders are at time t, the fluid-fluid and fluid-sample neighbour
// lists, and the density of docs/design.md §3 (sph/density.hpp).

#include <vector>

#include "sph/density.hpp"
#include "sph/neighbor_search.hpp"
#include "sph/world.hpp"

namespace ipsph {

template <int Dim>
class Neighborhood {
 public:
  explicit Neighborhood(const World<Dim>& world) : samples_(world.boundary) {
    if (samples_.size() > 0) boundary_grid_.build(samples_.position, world.support_radius());
  }
  // The grids keep pointers into this object's point sets.
  Neighborhood(const Neighborhood&) = delete;
  Neighborhood& operator=(const Neighborhood&) = delete;

  /// Neighbour lists of the fluid positions x, with the samples moved to time t.
  void update(const World<Dim>& world, const Points<Dim>& x, double t) {
    const double radius = world.support_radius();
    if (world.has_moving_colliders() && samples_.size() > 0) {
      world.boundary_at(t, samples_);
      boundary_grid_.build(samples_.position, radius);
    }
    fluid_grid_.build(x, radius);
    fluid_ = fluid_grid_.query(x, true);
    if (has_walls()) boundary_ = boundary_grid_.query(x, false);
  }

  /// rho_i of the fluid positions x the lists were built for.
  void density(const World<Dim>& world, const Points<Dim>& x, std::vector<double>& out) const {
    compute_density(world.kernel, x, world.fluid.mass, fluid_, samples_,
                    has_walls() ? &boundary_ : nullptr, world.rest_density, out);
  }

  bool has_walls() const { return samples_.size() > 0; }
  const NeighborList& fluid() const { return fluid_; }
  const NeighborList& boundary() const { return boundary_; }  // empty without walls
  const BoundarySamples<Dim>& samples() const { return samples_; }

 private:
  BoundarySamples<Dim> samples_;  // where they are now (they move with their colliders)
  CellGrid<Dim> fluid_grid_, boundary_grid_;
  NeighborList fluid_, boundary_;
};

}  // namespace ipsph
