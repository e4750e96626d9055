#pragma once
// One evaluation point of the incremental potential: positions, neighbour lists and
// densities, computed once and shared by every term evaluated there.

#include <chrono>
#include <limits>
#include <vector>

#include "sph/density.hpp"
#include "sph/neighbor_search.hpp"
#include "sph/world.hpp"

namespace ipsph {

template <int Dim>
class ParticleState {
 public:
  explicit ParticleState(const World<Dim>& world) : world_(&world) {
    if (world.boundary.size() > 0)
      boundary_grid_.build(world.boundary.position, world.support_radius());
  }

  /// Moves the state to positions x (Dim by N), rebuilding neighbours and densities.
  void update(const Points<Dim>& x) {
    const auto start = std::chrono::steady_clock::now();
    position = x;
    grid_.build(position, world_->support_radius());
    fluid_neighbors = grid_.query(position, true);
    if (world_->boundary.size() > 0) boundary_neighbors = boundary_grid_.query(position, false);
    compute_density(world_->kernel, position, world_->fluid.mass, fluid_neighbors,
                    world_->boundary, has_boundary() ? &boundary_neighbors : nullptr,
                    world_->rest_density, density);
    neighbor_seconds +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    valid = true;
  }

  bool has_boundary() const { return world_->boundary.size() > 0; }
  const World<Dim>& world() const { return *world_; }
  int size() const { return static_cast<int>(position.cols()); }

  Points<Dim> position;
  NeighborList fluid_neighbors, boundary_neighbors;
  std::vector<double> density;
  bool valid = false;
  double time = 0;               // the time the colliders are evaluated at (t^{n+1})
  double neighbor_seconds = 0;   // accumulated cost of update()

 private:
  const World<Dim>* world_;
  CellGrid<Dim> grid_, boundary_grid_;
};

}  // namespace ipsph
