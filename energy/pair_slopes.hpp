#pragma once
// Kernel gradients of the pairs of the bulk rows, read from the state's slopes (the density's own
// kernel evaluations) instead of evaluated again.

#include <algorithm>

#include "energy/particle_state.hpp"

namespace ipsph {

/// grad W of the pairs of a row, from the state's slopes (ParticleState::fluid_slope,
/// boundary_slope) where the pair is in its exact lists, else from the kernel: a row's columns
/// may be a pattern's (pairs within r_s (1 + skin), BulkEnergy::grow_pattern). Bit for bit
/// Kernel::gradient's vector either way: a slope of 0 (r = 0, or a pair at the support's edge)
/// goes to the kernel too, which gives +0 where 0 * r could give -0.
///
/// The slopes are those of the state's last update (ParticleState::refresh_densities); code that
/// changes a state's positions or lists without an update must not build rows on it (the sizes
/// are checked, not the values: tests/test_pair_slopes.cpp builds rows on corrupted slopes on
/// purpose).
template <int Dim>
class PairSlopes {
 public:
  explicit PairSlopes(const ParticleState<Dim>& state)
      : state_(state),
        kernel_(state.world().kernel),
        x_(state.position),
        fluid_(state.fluid_slope.size() == state.fluid_neighbors.index.size()),
        boundary_(state.has_boundary() &&
                  state.boundary_slope.size() == state.boundary_neighbors.index.size()) {}

  int fluid_begin(int i) const { return fluid_ ? state_.fluid_neighbors.offset[i] : 0; }

  /// grad W(x_i - x_j); `listed` walks i's exact list along ascending j.
  Vec<Dim> fluid_gradient(int i, int j, int& listed) const {
    const Vec<Dim> r = x_.col(i) - x_.col(j);
    if (fluid_) {
      const NeighborList& near = state_.fluid_neighbors;
      const int end = near.offset[i + 1];
      while (listed < end && near.index[listed] < j) ++listed;
      if (listed < end && near.index[listed] == j && state_.fluid_slope[listed] != 0.0)
        return state_.fluid_slope[listed] * r;
    }
    return kernel_.gradient(r);
  }

  /// grad W(x_i - x_b) for entry q of i's boundary list.
  Vec<Dim> boundary_gradient(int i, int q) const {
    const Vec<Dim> r = x_.col(i) - state_.boundary().position.col(state_.boundary_neighbors.index[q]);
    if (boundary_ && state_.boundary_slope[q] != 0.0) return state_.boundary_slope[q] * r;
    return kernel_.gradient(r);
  }

  /// grad W(x_j - x_b) of fluid particle j and sample b.
  Vec<Dim> sample_gradient(int j, int b) const {
    const Vec<Dim> r = x_.col(j) - state_.boundary().position.col(b);
    if (boundary_) {
      const NeighborList& near = state_.boundary_neighbors;
      const int* first = near.index.data() + near.offset[j];
      const int* last = near.index.data() + near.offset[j + 1];
      const int* at = std::lower_bound(first, last, b);
      if (at != last && *at == b && state_.boundary_slope[at - near.index.data()] != 0.0)
        return state_.boundary_slope[at - near.index.data()] * r;
    }
    return kernel_.gradient(r);
  }

 private:
  const ParticleState<Dim>& state_;
  const Kernel<Dim>& kernel_;
  const Points<Dim>& x_;
  bool fluid_, boundary_;
};

}  // namespace ipsph
