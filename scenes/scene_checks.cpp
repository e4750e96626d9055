#include "scenes/scene_checks.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "scenes/json_reader.hpp"

namespace ipsph {

namespace {

using scene_json::format_number;
using scene_json::format_vector;

std::string indexed(const char* key, std::size_t i) {
  return std::string(key) + "[" + std::to_string(i) + "]";
}

double distance(const std::vector<double>& a, const std::vector<double>& b) {
  double sum = 0;
  for (std::size_t d = 0; d < a.size(); ++d) sum += (a[d] - b[d]) * (a[d] - b[d]);
  return std::sqrt(sum);
}

/// Distance from `point` to the box [lo, hi] (0 inside).
double distance_to_box(const std::vector<double>& point, const std::vector<double>& lo,
                       const std::vector<double>& hi) {
  std::vector<double> nearest = point;
  for (std::size_t d = 0; d < point.size(); ++d) nearest[d] = std::clamp(point[d], lo[d], hi[d]);
  return distance(point, nearest);
}

/// How far two blocks overlap (> 0) or are apart (<= 0), in metres.
double overlap(const FluidBlock& a, const FluidBlock& b) {
  if (a.shape == "box" && b.shape == "box") {
    double depth = std::numeric_limits<double>::infinity();
    for (std::size_t d = 0; d < a.min.size(); ++d)
      depth = std::min(depth, std::min(a.max[d], b.max[d]) - std::max(a.min[d], b.min[d]));
    return depth;
  }
  if (a.shape == "sphere" && b.shape == "sphere")
    return a.radius + b.radius - distance(a.center, b.center);
  const FluidBlock& box = a.shape == "box" ? a : b;
  const FluidBlock& ball = a.shape == "box" ? b : a;
  return ball.radius - distance_to_box(ball.center, box.min, box.max);
}

std::string block_text(const FluidBlock& block) {
  if (block.shape == "box")
    return "a box from " + format_vector(block.min) + " to " + format_vector(block.max);
  return "a sphere at " + format_vector(block.center) + " of radius " + format_number(block.radius);
}

void check_support_radius_factor(const Scene& scene) {
  const double factor = scene.support_radius_factor;
  if (factor >= min_support_radius_factor && factor <= max_support_radius_factor) return;
  throw SceneError(scene.file, "support_radius_factor",
                   "a number from " + format_number(min_support_radius_factor) + " to " +
                       format_number(max_support_radius_factor),
                   format_number(factor));
}

/// Two blocks that overlap would place particles on (or nearly on) each other: the density
/// is then far above rest and the IP solver's first step cannot converge.
void check_blocks_apart(const Scene& scene) {
  const double tolerance = 1e-6 * scene.particle_spacing;  // blocks that share a face touch
  for (std::size_t a = 0; a < scene.blocks.size(); ++a)
    for (std::size_t b = a + 1; b < scene.blocks.size(); ++b) {
      const double depth = overlap(scene.blocks[a], scene.blocks[b]);
      if (depth <= tolerance) continue;
      throw SceneError(scene.file, indexed("blocks", b),
                       "a block that does not overlap " + indexed("blocks", a) + " (" +
                           block_text(scene.blocks[a]) + ")",
                       block_text(scene.blocks[b]) + ", overlapping it by " + format_number(depth));
    }
}

/// build_world leaves out the lattice points inside a sphere obstacle (and within s/4 of it):
/// a block wholly inside one would hold no particle.
void check_blocks_outside_obstacles(const Scene& scene) {
  const double carved = 0.25 * scene.particle_spacing;
  for (std::size_t c = 0; c < scene.colliders.size(); ++c) {
    const ColliderSpec& obstacle = scene.colliders[c];
    if (obstacle.type != "sphere") continue;
    for (std::size_t b = 0; b < scene.blocks.size(); ++b) {
      const FluidBlock& block = scene.blocks[b];
      double farthest = 0;  // from the obstacle's centre to the block's farthest point
      if (block.shape == "sphere") {
        farthest = distance(block.center, obstacle.center) + block.radius;
      } else {
        std::vector<double> corner(block.min.size());
        for (std::size_t d = 0; d < corner.size(); ++d)
          corner[d] = std::abs(block.min[d] - obstacle.center[d]) >
                              std::abs(block.max[d] - obstacle.center[d])
                          ? block.min[d]
                          : block.max[d];
        farthest = distance(corner, obstacle.center);
      }
      if (farthest >= obstacle.radius + carved) continue;
      throw SceneError(scene.file, indexed("blocks", b),
                       "a block reaching outside the sphere obstacle " + indexed("colliders", c) +
                           " (centre " + format_vector(obstacle.center) + ", radius " +
                           format_number(obstacle.radius) + ")",
                       block_text(block) + ", wholly inside its solid");
    }
  }
}

}  // namespace

void check_scene_consistency(const Scene& scene) {
  check_support_radius_factor(scene);
  check_blocks_apart(scene);
  check_blocks_outside_obstacles(scene);
}

}  // namespace ipsph
