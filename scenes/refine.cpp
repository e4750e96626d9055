#include "scenes/refine.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace ipsph {

namespace {

/// The smallest extent of a block: a box's smallest side, a sphere's radius.
double smallest_extent(const FluidBlock& block) {
  if (block.shape == "sphere") return block.radius;
  double extent = std::numeric_limits<double>::infinity();
  for (std::size_t d = 0; d < block.min.size() && d < block.max.size(); ++d)
    extent = std::min(extent, block.max[d] - block.min[d]);
  return extent;
}

const FluidBlock* first_sphere_block(const Scene& scene) {
  for (const FluidBlock& b : scene.blocks)
    if (b.shape == "sphere") return &b;
  return nullptr;
}

const ColliderSpec* first_box_collider(const Scene& scene) {
  for (const ColliderSpec& c : scene.colliders)
    if (c.type == "box" && !c.min.empty() && !c.max.empty()) return &c;
  return nullptr;
}

void check_positive(double value, const char* what) {
  if (!(value > 0) || !std::isfinite(value))
    throw std::invalid_argument(std::string(what) + ": expected a positive number, got " +
                                nlohmann::json(value).dump());
}

}  // namespace

double validation_length(const Scene& scene) {
  const std::string& type = scene.validation.type;
  if (type == "martin_moyce" && scene.validation.column_width > 0)
    return scene.validation.column_width;
  if (type == "elliptical_drop")
    if (const FluidBlock* drop = first_sphere_block(scene)) return drop->radius;
  if (type == "hydrostatic")
    if (const ColliderSpec* tank = first_box_collider(scene)) return tank->max[0] - tank->min[0];
  if (scene.blocks.empty())
    throw std::invalid_argument("validation_length: the scene '" + scene.name + "' has no block");
  return smallest_extent(scene.blocks.front());
}

double particles_across(const Scene& scene) {
  return validation_length(scene) / scene.particle_spacing;
}

double spacing_for_resolution(const Scene& scene, double particles) {
  check_positive(particles, "particles across");
  return validation_length(scene) / particles;
}

Scene refine_to_spacing(const Scene& scene, double spacing) {
  check_positive(spacing, "particle spacing");
  Scene refined = scene;
  refined.particle_spacing = spacing;
  return refined;
}

Scene refine_to_resolution(const Scene& scene, double particles) {
  return refine_to_spacing(scene, spacing_for_resolution(scene, particles));
}

std::string spacing_override(double spacing) {
  return "particle_spacing=" + nlohmann::json(spacing).dump();
}

}  // namespace ipsph
