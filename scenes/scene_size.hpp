#pragma once
// How large a scene's world will be, estimated from the scene alone (before anything is
// built), and the limits a run is held to so that a spacing or an extent typed wrong is an
// error within a second rather than a set-up that exhausts the machine (docs/scenes.md,
// "Size limits").

#include "scenes/scene.hpp"

namespace ipsph {

struct SizeEstimate {
  double fluid = 0;            // particles of the blocks (sphere obstacles' carving ignored)
  double boundary = 0;         // boundary samples of the colliders (lattice points visited)
  double neighbour_pairs = 0;  // (fluid + boundary) x lattice points within the kernel reach
  double bytes = 0;            // memory: per particle and per neighbour pair, see the .cpp
  double extent_spacings = 0;  // the scene's largest extent along an axis, in spacings
  std::string largest;         // the block or collider contributing the most points
  std::string widest;          // the block or collider reaching farthest from the others
  double particles() const { return fluid + boundary; }
};

/// Estimates the world build_world(scene) would make; exact for boxes, by volume for spheres.
SizeEstimate estimate_size(const Scene& scene);

/// The default particle limit: 5e6 in 2D, 2e6 in 3D (fluid and boundary samples).
double default_max_particles(int dimension);
inline constexpr double default_max_memory_gib = 16;
/// The scene's blocks and colliders must fit in this many spacings along every axis (the
/// neighbour grid's cell count must stay representable).
inline constexpr double max_extent_spacings = 1e6;

struct SizeLimits {
  double max_particles = 0;                        // 0: default_max_particles(dimension)
  double max_memory_gib = default_max_memory_gib;  // the estimate's bytes / 2^30
};

/// Throws SceneError naming the field and the option that raises the limit when the
/// estimate is over a limit.
void check_scene_size(const Scene& scene, const SizeLimits& limits);

}  // namespace ipsph
