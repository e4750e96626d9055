#pragma once
// One evaluation point of the incremental potential: positions, neighbour lists and
// densities, computed once and shared by every term evaluated there.

#include <chrono>
#include <limits>
#include <memory>
#include <vector>

#include "sph/density.hpp"
#include "sph/neighbor_search.hpp"
#include "sph/world.hpp"

namespace ipsph {

/// Neighbour candidates within r_s + skin of the positions they were searched at, shared by
/// the states of one potential. While no particle has moved 0.45 of the skin from there, every
/// pair within r_s is among them: a state's exact lists are the candidates filtered by
/// distance (filter_within, the same lists as a fresh search, bit for bit), without a search.
template <int Dim>
struct NeighborCandidates {
  Points<Dim> searched_at;
  NeighborList fluid, boundary;
  bool valid = false;
};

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
    if (skin_ == 0 && candidates_ && !moving) {
      lists_from_candidates(x);
      refresh_densities(start);
      valid = true;
      return;
    }
    if (!lists_valid_ || moved(x, built_at_, 0.5 * skin_)) {
      search(x, radius, fluid_neighbors, boundary_neighbors);
      built_at_ = x;
      lists_valid_ = true;
      if (has_boundary()) transpose_boundary_lists();
    }
    refresh_densities(start);
    valid = true;
  }

  /// Moves to x keeping the neighbour lists as they are (no search), for a point within a hair
  /// of the last update: a pair that would enter the support on the way is left out, and the
  /// cubic spline is C^2 there, so its share is of third order in the move. Only estimates may
  /// use such a state (the line search's curvature probe), never an accepted energy.
  void update_keeping_lists(const Points<Dim>& x) {
    const auto start = std::chrono::steady_clock::now();
    position = x;
    refresh_densities(start);
  }

  /// Density of every boundary sample that has fluid neighbours (0 for the others): its
  /// share from the other samples (fixed, computed once) plus sum_k m W(x_b - x_k). With the
  /// lattice-continuation volumes the first sample layer has exactly rho0 at rest.
  std::vector<double> sample_density;
  /// Fluid neighbours of every boundary sample (the transpose of boundary_neighbors).
  NeighborList sample_neighbors;

  /// Skin of the Verlet lists in metres (0: exact lists rebuilt at every update).
  void set_skin(double skin) {
    skin_ = skin;
    lists_valid_ = false;
  }
  double skin() const { return skin_; }
  /// Exact lists (skin 0) taken from candidates shared with other states, searched again with a
  /// radius of r_s + search_skin (metres) when a particle has moved 0.45 of search_skin.
  void share_candidates(std::shared_ptr<NeighborCandidates<Dim>> candidates, double search_skin) {
    candidates_ = std::move(candidates);
    search_skin_ = search_skin;
  }

  /// Fluid neighbours within `radius` (>= r_s) of every particle, and the fluid neighbours of
  /// every boundary sample within it, at the state's positions: the shared candidates filtered
  /// at `radius` (pairs the candidates miss are left out), or the state's own lists where it has
  /// no candidates. A superset of the exact lists, for structures that should outlive them.
  void lists_within(double radius, NeighborList& fluid, NeighborList& sample_fluid) const {
    if (!candidates_ || !candidates_->valid || skin_ != 0) {
      fluid = fluid_neighbors;
      sample_fluid = sample_neighbors;
      return;
    }
    fluid = filter_within<Dim>(candidates_->fluid, position, position, radius);
    if (has_boundary())
      sample_fluid = transposed(filter_within<Dim>(candidates_->boundary, position, boundary().position, radius),
                                boundary().size());
    else
      sample_fluid = NeighborList{};
  }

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
  /// W'(r)/r of every pair of fluid_neighbors and of boundary_neighbors (aligned with their
  /// index arrays), from the density's kernel evaluations: grad W = slope r, bit for bit
  /// Kernel::gradient's (compute_density_and_slopes), for the bulk rows.
  std::vector<double> fluid_slope, boundary_slope;
  bool valid = false;
  double time = 0;               // the time the colliders are evaluated at (t^{n+1})
  double neighbor_seconds = 0;   // accumulated cost of update()
  long rebuilds = 0;             // neighbour searches (cell-grid queries) made by this state

 private:
  /// Whether lists searched at `from` may miss a pair at x: a particle has moved `limit` or
  /// more, the particle count changed, or a position is not finite (a NaN displacement would
  /// compare as small; the search then reports it, as the grid does).
  static bool moved(const Points<Dim>& x, const Points<Dim>& from, double limit) {
    if (from.cols() != x.cols() || !x.allFinite()) return true;
    return (x - from).colwise().squaredNorm().maxCoeff() >= limit * limit;
  }

  /// The fluid and boundary-sample neighbours of x within `radius` (one cell-grid search).
  void search(const Points<Dim>& x, double radius, NeighborList& fluid, NeighborList& samples) {
    grid_.build(x, radius);
    fluid = grid_.query(x, true);
    if (has_boundary()) {
      if (boundary_radius_ != radius) boundary_grid_.build(boundary().position, radius);
      boundary_radius_ = radius;
      samples = boundary_grid_.query(x, false);
    }
    ++rebuilds;
  }

  /// fluid_neighbors and boundary_neighbors at x from the shared candidates (searched again
  /// at x first when they no longer cover every pair within r_s).
  void lists_from_candidates(const Points<Dim>& x) {
    NeighborCandidates<Dim>& c = *candidates_;
    const double support = world_->support_radius();
    // Half the skin each, less a margin for the rounding of the distances compared.
    if (!c.valid || moved(x, c.searched_at, 0.45 * search_skin_)) {
      search(x, support + search_skin_, c.fluid, c.boundary);
      c.searched_at = x;
      c.valid = true;
    }
    fluid_neighbors = filter_within<Dim>(c.fluid, x, x, support);
    if (has_boundary()) {
      boundary_neighbors = filter_within<Dim>(c.boundary, x, boundary().position, support);
      transpose_boundary_lists();
    }
  }

  /// Densities of the fluid and the samples at `position` on the current lists; the time
  /// since `start` goes to neighbor_seconds.
  void refresh_densities(std::chrono::steady_clock::time_point start) {
    compute_density_and_slopes(world_->kernel, position, world_->fluid.mass, fluid_neighbors, boundary(),
                               has_boundary() ? &boundary_neighbors : nullptr, world_->rest_density, density,
                               fluid_slope, boundary_slope);
    if (has_boundary()) compute_sample_density();
    neighbor_seconds +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }

  void transpose_boundary_lists() { sample_neighbors = transposed(boundary_neighbors, boundary().size()); }

  /// The lists of `samples` sources from per-query lists (ascending queries per source).
  static NeighborList transposed(const NeighborList& lists, int samples) {
    NeighborList t;
    t.offset.assign(samples + 1, 0);
    for (int j : lists.index) ++t.offset[j + 1];
    for (int b = 0; b < samples; ++b) t.offset[b + 1] += t.offset[b];
    t.index.resize(lists.index.size());
    std::vector<int> fill(t.offset.begin(), t.offset.end() - 1);
    for (int k = 0; k < lists.size(); ++k) lists.for_each(k, [&](int b) { t.index[fill[b]++] = k; });
    return t;
  }

  void compute_sample_density() {
    const BoundarySamples<Dim>& samples = boundary();
    const int count = samples.size();
    const Kernel<Dim>& kernel = world_->kernel;
    const double rho0 = world_->rest_density;
    if (static_cast<int>(sample_self_density_.size()) != count) {
      // The samples' own share: fixed, since each collider's samples move rigidly together.
      CellGrid<Dim> grid;
      grid.build(samples.position, world_->support_radius());
      const NeighborList list = grid.query(samples.position, false);
      sample_self_density_.assign(count, 0.0);
      for (int b = 0; b < count; ++b)
        list.for_each(b, [&](int c) {
          if (samples.collider[c] == samples.collider[b])
            sample_self_density_[b] +=
                rho0 * samples.volume[c] * kernel.value(samples.position.col(b) - samples.position.col(c));
        });
    }
    sample_density.assign(count, 0.0);
    const double m = world_->fluid.mass;
#pragma omp parallel for schedule(static)
    for (int b = 0; b < count; ++b) {
      if (sample_neighbors.count(b) == 0) continue;
      double rho = sample_self_density_[b];
      sample_neighbors.for_each(b, [&](int k) {
        rho += m * kernel.value(samples.position.col(b) - position.col(k));
      });
      sample_density[b] = rho;
    }
  }

  std::vector<double> sample_self_density_;
  const World<Dim>* world_;
  CellGrid<Dim> grid_, boundary_grid_;
  double skin_ = 0, boundary_radius_ = -1;
  std::shared_ptr<NeighborCandidates<Dim>> candidates_;  // null: a search at every update
  double search_skin_ = 0;
  BoundarySamples<Dim> moving_boundary_;
  Points<Dim> built_at_;
  bool lists_valid_ = false;
};

}  // namespace ipsph
