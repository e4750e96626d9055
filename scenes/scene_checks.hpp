#pragma once
// Checks of a parsed scene across its sections that keep a run from starting in a state it
// cannot leave: a kernel reach outside the range the sampling assumes, fluid blocks that
// overlap (coincident particles), a block wholly inside a sphere obstacle. Internal to
// scenes/ (the parser calls it last); each failure is a SceneError naming the fields.

#include "scenes/scene.hpp"

namespace ipsph {

/// support_radius_factor range: the kernel must reach the nearest lattice neighbours, and a
/// reach beyond 6 spacings makes neighbour lists (and set-up) grow without bound.
inline constexpr double min_support_radius_factor = 1.0;
inline constexpr double max_support_radius_factor = 6.0;

/// Throws SceneError for the first problem found.
void check_scene_consistency(const Scene& scene);

}  // namespace ipsph
