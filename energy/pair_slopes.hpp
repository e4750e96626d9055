#pragma once
// Kernel gradients of the pairs of the bulk rows, read from the state's slopes (the density's own
// kernel evaluations) instead of evaluated again.

#include <algorithm>

#include "energy/particle_state.hpp"

namespace ipsph {

/// grad W of the pairs of a row, from the state's slopes (ParticleState::fluid_slope,
/// boundary_slope) where the pair is in its exact lists, else from the kernel: a row's columns
/// may be a pattern's (pairs within r_s (1 + skin), BulkEnergy::grow_pattern). Bit for bit
/// Kernel::gradient's vector either way.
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

  int fluid_begin(int i) const { return state_.fluid_neighbors.offset[i]; }

  /// grad W(x_i - x_j); `listed` walks i's exact list along ascending j.
  Vec<Dim> fluid_gradient(int i, int j, int& listed) const {
    const Vec<Dim> r = x_.col(i) - x_.col(j);
    if (fluid_) {
      const NeighborList& near = state_.fluid_neighbors;
      const int end = near.offset[i + 1];
      while (listed < end && near.index[listed] < j) ++listed;
      if (listed < end && near.index[listed] == j) return state_.fluid_slope[listed] * r;
    }
    return kernel_.gradient(r);
  }

  /// grad W(x_i - x_b) for entry q of i's boundary list.
  Vec<Dim> boundary_gradient(int i, int q) const {
    const Vec<Dim> r = x_.col(i) - state_.boundary().position.col(state_.boundary_neighbors.index[q]);
    return boundary_ ? Vec<Dim>(state_.boundary_slope[q] * r) : kernel_.gradient(r);
  }

  /// grad W(x_j - x_b) of fluid particle j and sample b.
  Vec<Dim> sample_gradient(int j, int b) const {
    const Vec<Dim> r = x_.col(j) - state_.boundary().position.col(b);
    if (boundary_) {
      const NeighborList& near = state_.boundary_neighbors;
      const int* first = near.index.data() + near.offset[j];
      const int* last = near.index.data() + near.offset[j + 1];
      const int* at = std::lower_bound(first, last, b);
      if (at != last && *at == b) return state_.boundary_slope[at - near.index.data()] * r;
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
