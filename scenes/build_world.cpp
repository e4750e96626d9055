#include "scenes/build_world.hpp"

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "scenes/json_reader.hpp"
#include "scenes/scene_error.hpp"
#include "sph/sampling.hpp"

namespace ipsph {

namespace {

template <int Dim>
Vec<Dim> to_vec(const std::vector<double>& v) {
  if (v.empty()) return Vec<Dim>::Zero();
  if (static_cast<int>(v.size()) != Dim) throw std::invalid_argument("vector of wrong dimension");
  Vec<Dim> out;
  for (int d = 0; d < Dim; ++d) out[d] = v[d];
  return out;
}

template <int Dim>
void set_kernel_and_material(const Scene& scene, World<Dim>& world) {
  const double s = scene.particle_spacing;
  world.spacing = s;
  world.kernel =
      Kernel<Dim>(kernel_type_from_string(scene.kernel), scene.support_radius_factor * s);
  world.rest_density = scene.fluid.rest_density;
  world.bulk_modulus = scene.fluid.bulk_modulus;
  world.viscosity = scene.fluid.viscosity;
  world.gravity = to_vec<Dim>(scene.gravity);
}

/// Flow around an obstacle: lattice points inside (or within s/4 of) a sphere are skipped.
template <int Dim>
bool inside_obstacle(const Scene& scene, const Vec<Dim>& p) {
  for (const ColliderSpec& c : scene.colliders)
    if (c.type == "sphere" &&
        (p - to_vec<Dim>(c.center)).norm() < c.radius + 0.25 * scene.particle_spacing)
      return true;
  return false;
}

/// Appends the lattice points of one block and their initial velocities v0 + L (x - centre).
template <int Dim>
void sample_block(const Scene& scene, const FluidBlock& block, std::vector<Vec<Dim>>& x,
                  std::vector<Vec<Dim>>& v) {
  // A finer block spacing than the scene's starts the block compressed (the mass is the
  // scene's): rho / rho0 = (s / s_block)^d.
  const double s = block.spacing > 0 ? block.spacing : scene.particle_spacing;
  std::vector<Vec<Dim>> points;
  Vec<Dim> center;
  if (block.shape == "sphere") {
    center = to_vec<Dim>(block.center);
    points = sample_ball<Dim>(center, block.radius, s);
  } else {
    const Vec<Dim> lo = to_vec<Dim>(block.min), hi = to_vec<Dim>(block.max);
    center = 0.5 * (lo + hi);
    points = sample_box<Dim>(lo, hi, s);
  }
  const Vec<Dim> v0 = to_vec<Dim>(block.velocity);
  Mat<Dim> grad = Mat<Dim>::Zero();
  if (!block.velocity_gradient.empty())
    for (int r = 0; r < Dim; ++r)
      for (int c = 0; c < Dim; ++c) grad(r, c) = block.velocity_gradient[r * Dim + c];
  for (const Vec<Dim>& p : points) {
    if (inside_obstacle(scene, p)) continue;
    x.push_back(p);
    v.push_back(v0 + grad * (p - center));
  }
}

/// Fluid: lattice blocks; mass from the lattice kernel sum so an interior particle has rho0.
template <int Dim>
void add_fluid(const Scene& scene, World<Dim>& world) {
  std::vector<Vec<Dim>> x, v;
  for (const FluidBlock& block : scene.blocks) sample_block(scene, block, x, v);
  const int n = static_cast<int>(x.size());
  if (n == 0)
    throw SceneError(scene.file, "blocks", "blocks holding at least one particle",
                     "none left outside the sphere obstacles");
  world.fluid.position.resize(Dim, n);
  world.fluid.velocity.resize(Dim, n);
  world.fluid.id.resize(n);
  for (int i = 0; i < n; ++i) {
    world.fluid.position.col(i) = x[i];
    world.fluid.velocity.col(i) = v[i];
    world.fluid.id[i] = i;
  }
  world.fluid.mass = world.rest_density / lattice_kernel_sum(world.kernel, scene.particle_spacing);
  world.fluid.rest_volume = world.fluid.mass / world.rest_density;
}

template <int Dim>
Collider<Dim> make_collider(const Scene& scene, const ColliderSpec& spec) {
  Collider<Dim> c;
  c.velocity = to_vec<Dim>(spec.velocity);
  if (spec.type == "box") {
    c.type = ColliderType::box_container;
    c.min = to_vec<Dim>(spec.min);
    c.max = to_vec<Dim>(spec.max);
  } else if (spec.type == "sphere") {
    c.type = ColliderType::sphere;
    c.center = to_vec<Dim>(spec.center);
    c.radius = spec.radius;
  } else if (spec.type == "half_space") {
    c.type = ColliderType::half_space;
    c.normal = to_vec<Dim>(spec.normal).normalized();
    c.point = to_vec<Dim>(spec.point);
  } else {
    throw std::invalid_argument(scene.file + ": unknown collider type '" + spec.type + "'");
  }
  return c;
}

/// A collider's boundary samples: the fluid lattice continued `layers` deep into the wall.
template <int Dim>
std::vector<Vec<Dim>> collider_samples(const Collider<Dim>& c, const World<Dim>& world,
                                       int layers) {
  const double s = world.spacing;
  switch (c.type) {
    case ColliderType::box_container:
      return sample_box_container<Dim>(c.min, c.max, s, layers);
    case ColliderType::sphere:
      return sample_sphere_obstacle<Dim>(c.center, c.radius, s, layers);
    case ColliderType::half_space: {
      // Sampled under the region the fluid can reach: its bounding box grown by its own size.
      const Vec<Dim> fluid_lo = world.fluid.position.rowwise().minCoeff();
      const Vec<Dim> fluid_hi = world.fluid.position.rowwise().maxCoeff();
      const Vec<Dim> grow = (fluid_hi - fluid_lo).cwiseMax(Vec<Dim>::Constant(s)) +
                            Vec<Dim>::Constant(2 * world.support_radius());
      return sample_half_space<Dim>(c.normal, c.point, fluid_lo - grow, fluid_hi + grow, s, layers);
    }
  }
  return {};
}

/// Colliders and their boundary samples (lattice continuation, volume = rest volume).
template <int Dim>
void add_colliders(const Scene& scene, World<Dim>& world) {
  const int layers =
      static_cast<int>(std::ceil(world.support_radius() / scene.particle_spacing - 1e-9));
  std::vector<Vec<Dim>> samples;
  std::vector<int> owner;
  for (const ColliderSpec& spec : scene.colliders) {
    const Collider<Dim> c = make_collider<Dim>(scene, spec);
    if (spec.boundary_samples)
      for (const Vec<Dim>& p : collider_samples(c, world, layers)) {
        samples.push_back(p);
        owner.push_back(static_cast<int>(world.colliders.size()));
      }
    world.colliders.push_back(c);
  }
  world.boundary.position.resize(Dim, static_cast<int>(samples.size()));
  world.boundary.volume.assign(samples.size(), world.fluid.rest_volume);
  world.boundary.collider = owner;
  for (size_t b = 0; b < samples.size(); ++b) world.boundary.position.col(b) = samples[b];
}

/// The barrier is infinite at d <= 0 (docs/design.md §1): a particle starting on or inside a
/// collider has no finite energy. d = d_hat (the shipped scenes' s / 2 from a wall) is valid.
template <int Dim>
void check_particles_clear_of_colliders(const Scene& scene, const World<Dim>& world) {
  for (int i = 0; i < world.fluid.size(); ++i)
    for (std::size_t c = 0; c < world.colliders.size(); ++c) {
      const Vec<Dim> x = world.fluid.position.col(i);
      const double d = world.colliders[c].distance(x, 0.0);
      if (d > 0) continue;
      const std::vector<double> at(x.data(), x.data() + Dim);
      throw SceneError(scene.file, "colliders[" + std::to_string(c) + "]",
                       "every initial particle strictly on the fluid side (distance > 0)",
                       "particle " + std::to_string(world.fluid.id[i]) + " at " +
                           scene_json::format_vector(at) + " at distance " +
                           scene_json::format_number(d));
    }
}

}  // namespace

template <int Dim>
World<Dim> build_world(const Scene& scene) {
  World<Dim> world;
  set_kernel_and_material(scene, world);
  add_fluid(scene, world);
  add_colliders(scene, world);
  check_particles_clear_of_colliders(scene, world);
  // Fluid particles along a space-filling curve (locality of neighbour loops and matrices).
  world.fluid.permute(morton_order<Dim>(world.fluid.position, world.support_radius()));
  return world;
}

template World<2> build_world<2>(const Scene&);
template World<3> build_world<3>(const Scene&);

}  // namespace ipsph
