#include "scenes/scene_size.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "scenes/json_reader.hpp"
#include "scenes/scene_error.hpp"

namespace ipsph {

namespace {

constexpr double pi = 3.14159265358979323846;
// Memory per particle (state, fields, solver vectors, output) and per neighbour pair (the
// list entry and a Dim x Dim Hessian block with its index): a rough figure, the limit is a
// guard against typos rather than a prediction.
constexpr double bytes_per_particle = 1024;
double bytes_per_pair(int dimension) { return 8.0 * (dimension * dimension + 2); }

/// Lattice points per axis of a box, as sample_box counts them (in double: no overflow).
double lattice_count(double extent, double spacing) {
  return std::max(0.0, std::floor(extent / spacing + 1e-9));
}

/// The axis-aligned bounds of everything with a position: blocks, box and sphere colliders.
struct Bounds {
  std::vector<double> lo, hi;
  void add(const std::vector<double>& a, const std::vector<double>& b) {
    if (lo.empty()) {
      lo = a;
      hi = b;
      return;
    }
    for (std::size_t d = 0; d < lo.size(); ++d) {
      lo[d] = std::min(lo[d], a[d]);
      hi[d] = std::max(hi[d], b[d]);
    }
  }
  void add_ball(const std::vector<double>& center, double radius) {
    std::vector<double> a = center, b = center;
    for (std::size_t d = 0; d < a.size(); ++d) {
      a[d] -= radius;
      b[d] += radius;
    }
    add(a, b);
  }
};

double ball_volume(int dimension, double radius) {
  return dimension == 2 ? pi * radius * radius : 4.0 / 3.0 * pi * radius * radius * radius;
}

double block_points(const Scene& scene, const FluidBlock& block) {
  const double s = scene.particle_spacing;
  if (block.shape == "sphere")
    return ball_volume(scene.dimension, block.radius) / std::pow(s, scene.dimension);
  double count = 1;
  for (std::size_t d = 0; d < block.min.size(); ++d)
    count *= lattice_count(block.max[d] - block.min[d], s);
  return count;
}

/// Mirrors the samplers of sph/sampling.hpp (the points they visit, an upper bound of those
/// they keep) with `layers` of samples; `fluid` bounds the blocks (for a half-space).
double collider_points(const Scene& scene, const ColliderSpec& c, int layers, const Bounds& fluid) {
  if (!c.boundary_samples) return 0;
  const double s = scene.particle_spacing;
  const int dim = scene.dimension;
  if (c.type == "box") {
    double outer = 1, inner = 1;
    for (int d = 0; d < dim; ++d) {
      const double inside = lattice_count(c.max[d] - c.min[d], s);
      outer *= inside + 2.0 * layers;
      inner *= inside;
    }
    return outer - inner;
  }
  if (c.type == "sphere") {
    double count = 0;
    for (int k = 0; k < layers; ++k) {
      const double r = c.radius - (k + 0.5) * s;
      if (r <= 0) break;
      count += std::max(1.0, std::round(dim == 2 ? 2 * pi * r / s : 4 * pi * r * r / (s * s)));
    }
    return count;
  }
  // Half-space: sampled under the fluid's bounding box grown by its size and 2 r_s.
  const double support = scene.support_radius_factor * s;
  double reach2 = 0;
  for (int d = 0; d < dim; ++d) {
    const double size = fluid.hi[d] - fluid.lo[d];
    const double span = size + 2 * (std::max(size, s) + 2 * support);
    reach2 += span * span;
  }
  const double n = std::ceil(std::sqrt(reach2) / s);
  return layers * std::pow(2 * n + 1, dim - 1);
}

/// A count as a message shows it: whole below 10^12, else in three significant digits.
std::string format_count(double count) {
  if (count >= 0 && count < 1e12)
    return std::to_string(static_cast<long long>(std::llround(count)));
  char text[32];
  std::snprintf(text, sizeof text, "%.3g", count);
  return text;
}

}  // namespace

double default_max_particles(int dimension) { return dimension == 2 ? 5e6 : 2e6; }

SizeEstimate estimate_size(const Scene& scene) {
  SizeEstimate estimate;
  double most = -1;
  const auto count = [&](double points, const std::string& name) {
    if (points > most) {
      most = points;
      estimate.largest = name;
    }
  };
  Bounds fluid, all;
  double widest = 0;
  const auto reach = [&](const std::vector<double>& lo, const std::vector<double>& hi,
                         const std::string& name) {
    all.add(lo, hi);
    for (std::size_t d = 0; d < all.lo.size(); ++d)
      if (all.hi[d] - all.lo[d] > widest) {
        widest = all.hi[d] - all.lo[d];
        estimate.widest = name;
      }
  };
  for (std::size_t b = 0; b < scene.blocks.size(); ++b) {
    const FluidBlock& block = scene.blocks[b];
    Bounds bounds;
    if (block.shape == "sphere")
      bounds.add_ball(block.center, block.radius);
    else
      bounds.add(block.min, block.max);
    const std::string name = "blocks[" + std::to_string(b) + "]";
    fluid.add(bounds.lo, bounds.hi);
    reach(bounds.lo, bounds.hi, name);
    const double points = block_points(scene, block);
    estimate.fluid += points;
    count(points, name);
  }
  const int layers = static_cast<int>(std::ceil(scene.support_radius_factor - 1e-9));
  for (std::size_t c = 0; c < scene.colliders.size(); ++c) {
    const ColliderSpec& collider = scene.colliders[c];
    const std::string name = "colliders[" + std::to_string(c) + "]";
    if (collider.type == "box") reach(collider.min, collider.max, name);
    if (collider.type == "sphere") {
      Bounds ball;
      ball.add_ball(collider.center, collider.radius);
      reach(ball.lo, ball.hi, name);
    }
    const double points = collider_points(scene, collider, layers, fluid);
    estimate.boundary += points;
    count(points, name);
  }
  for (std::size_t d = 0; d < all.lo.size(); ++d)
    estimate.extent_spacings =
        std::max(estimate.extent_spacings, (all.hi[d] - all.lo[d]) / scene.particle_spacing);
  const double neighbours = ball_volume(scene.dimension, scene.support_radius_factor);
  estimate.neighbour_pairs = estimate.particles() * neighbours;
  estimate.bytes = estimate.particles() * bytes_per_particle +
                   estimate.neighbour_pairs * bytes_per_pair(scene.dimension);
  return estimate;
}

void check_scene_size(const Scene& scene, const SizeLimits& limits) {
  using scene_json::format_number;
  const SizeEstimate estimate = estimate_size(scene);
  const double max_particles =
      limits.max_particles > 0 ? limits.max_particles : default_max_particles(scene.dimension);
  // NaN compares false: an estimate that is not finite is refused as well.
  if (!(estimate.extent_spacings <= max_extent_spacings))
    throw SceneError(scene.file, "particle_spacing",
                     "blocks and colliders within " + format_count(max_extent_spacings) +
                         " particle spacings along every axis",
                     "an extent of " + format_count(estimate.extent_spacings) +
                         " spacings (reached with " + estimate.widest + ")");
  const std::string where = " (the most in " + estimate.largest + ")";
  if (!(estimate.particles() <= max_particles))
    throw SceneError(scene.file, "particle_spacing",
                     "at most " + format_count(max_particles) +
                         " particles, fluid and boundary samples (raise with --max-particles)",
                     "an estimated " + format_count(estimate.fluid) + " fluid particles and " +
                         format_count(estimate.boundary) + " boundary samples" + where);
  const double gib = estimate.bytes / double(1u << 30);
  if (!(gib <= limits.max_memory_gib))
    throw SceneError(scene.file, "particle_spacing",
                     "a memory estimate of at most " + format_number(limits.max_memory_gib) +
                         " GiB (raise with --max-memory)",
                     "an estimated " + format_number(gib) + " GiB for " +
                         format_count(estimate.particles()) + " particles with " +
                         format_count(estimate.neighbour_pairs) + " neighbour pairs" + where);
}

}  // namespace ipsph
