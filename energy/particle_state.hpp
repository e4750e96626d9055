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
  explicit ParticleState(const World<Dim>& world) : world_(&world) {}

  /// Moves the state to positions x (Dim by N): densities always, neighbour lists only when a
  /// particle has moved more than half the skin since they were built (Verlet lists of radius
  /// r_s + skin; pairs beyond r_s carry W = 0). A stable list keeps the sparsity pattern of
  /// the Newton matrices, so their symbolic analysis is reused.
  void update(const Points<Dim>& x) {
    const auto start = std::chrono::steady_clock::now();
    position = x;
    const double radius = world_->support_radius() + skin_;
    const bool moving = world_->has_moving_colliders();
    if (moving) {
      world_->boundary_at(time, moving_boundary_);
      boundary_radius_ = -1;  // the samples moved: rebuild their grid and lists
      lists_valid_ = false;
    }
    bool rebuild = !lists_valid_ || built_at_.cols() != x.cols();
    if (!rebuild) {
      const double limit = 0.25 * skin_ * skin_;
      rebuild = (x - built_at_).colwise().squaredNorm().maxCoeff() >= limit;
    }
    if (rebuild) {
      grid_.build(position, radius);
      fluid_neighbors = grid_.query(position, true);
      if (has_boundary()) {
        if (boundary_radius_ != radius) boundary_grid_.build(boundary().position, radius);
        boundary_radius_ = radius;
        boundary_neighbors = boundary_grid_.query(position, false);
      }
      built_at_ = x;
      lists_valid_ = true;
      ++rebuilds;
    }
    compute_density(world_->kernel, position, world_->fluid.mass, fluid_neighbors,
                    boundary(), has_boundary() ? &boundary_neighbors : nullptr,
                    world_->rest_density, density);
    neighbor_seconds +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    valid = true;
  }

  /// Skin of the Verlet lists in metres (0: exact lists rebuilt at every update).
  void set_skin(double skin) {
    skin_ = skin;
    lists_valid_ = false;
  }
  double skin() const { return skin_; }

  bool has_boundary() const { return world_->boundary.size() > 0; }
  /// Boundary samples where they are at `time` (moved with their colliders).
  const BoundarySamples<Dim>& boundary() const {
    return world_->has_moving_colliders() ? moving_boundary_ : world_->boundary;
  }
  const World<Dim>& world() const { return *world_; }
  int size() const { return static_cast<int>(position.cols()); }

  Points<Dim> position;
  NeighborList fluid_neighbors, boundary_neighbors;
  std::vector<double> density;
  bool valid = false;
  double time = 0;               // the time the colliders are evaluated at (t^{n+1})
  double neighbor_seconds = 0;   // accumulated cost of update()
  long rebuilds = 0;             // neighbour-list builds

 private:
  const World<Dim>* world_;
  CellGrid<Dim> grid_, boundary_grid_;
  double skin_ = 0, boundary_radius_ = -1;
  BoundarySamples<Dim> moving_boundary_;
  Points<Dim> built_at_;
  bool lists_valid_ = false;
};

}  // namespace ipsph
