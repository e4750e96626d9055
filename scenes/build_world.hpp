#pragma once
// Builds the World a solver runs on from a parsed Scene: fluid particles on a lattice with
// calibrated mass, colliders, and boundary samples only where the scene has colliders.

#include "scenes/scene.hpp"
#include "sph/neighbor_search.hpp"  // morton_order: callers reorder the world the same way
#include "sph/world.hpp"

namespace ipsph {

/// The world of `scene` (Dim = scene.dimension), fluid particles along a space-filling curve.
/// Throws SceneError if the blocks hold no particle or a particle starts on or inside a
/// collider (distance <= 0).
template <int Dim>
World<Dim> build_world(const Scene& scene);

extern template World<2> build_world<2>(const Scene&);
extern template World<3> build_world<3>(const Scene&);

}  // namespace ipsph
