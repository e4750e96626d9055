#pragma once
// Particle sets: the fluid (the unknowns) and the fixed boundary samples of colliders.

#include <vector>

#include "sph/types.hpp"

namespace ipsph {

/// Fluid particles of equal mass. Arrays are indexed by the current (space-filling-curve)
/// order; `id` is the persistent particle id written to every output.
template <int Dim>
struct FluidParticles {
  Points<Dim> position;      // Dim by N
  Points<Dim> velocity;      // Dim by N
  std::vector<int> id;       // N persistent ids
  double mass = 0;           // kg, calibrated so an interior lattice particle has rest density
  double rest_volume = 0;    // m^d, mass / rest_density

  int size() const { return static_cast<int>(position.cols()); }

  /// Reorders every array by `perm` (perm[k] = old index of new particle k).
  void permute(const std::vector<int>& perm) {
    Points<Dim> x(Dim, size()), v(Dim, size());
    std::vector<int> ids(size());
    for (int k = 0; k < size(); ++k) {
      x.col(k) = position.col(perm[k]);
      v.col(k) = velocity.col(perm[k]);
      ids[k] = id[perm[k]];
    }
    position.swap(x);
    velocity.swap(v);
    id.swap(ids);
  }
};

/// Fixed boundary samples (ghost particles) with their volumes V_b; they contribute
/// rest_density * V_b * W to a fluid particle's density.
template <int Dim>
struct BoundarySamples {
  Points<Dim> position;
  std::vector<double> volume;
  std::vector<int> collider;  // index of the collider each sample belongs to

  int size() const { return static_cast<int>(position.cols()); }
};

}  // namespace ipsph
