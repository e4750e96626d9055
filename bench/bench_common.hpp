#pragma once
// Shared set-up for the benchmarks: a square (cube) block of water of n particles in a box
// container, spacing 1 cm, built through the same path as a scene file.

#include <cmath>

#include "scenes/build_world.hpp"

namespace ipsph::bench {

/// A block of about `particles` particles in a container twice as wide as the block.
template <int Dim>
World<Dim> water_block(int particles, double bulk_modulus = 2.2e9) {
  const double s = 0.01;
  const int across = static_cast<int>(std::lround(std::pow(particles, 1.0 / Dim)));
  Scene scene;
  scene.file = "bench";
  scene.dimension = Dim;
  scene.particle_spacing = s;
  scene.fluid.bulk_modulus = bulk_modulus;
  scene.gravity.assign(Dim, 0.0);
  scene.gravity[1] = -9.81;
  FluidBlock block;
  block.min.assign(Dim, 0.0);
  block.max.assign(Dim, across * s);
  scene.blocks.push_back(block);
  ColliderSpec box;
  box.type = "box";
  box.min.assign(Dim, 0.0);
  box.max.assign(Dim, 2 * across * s);
  box.max[1] = 1.5 * across * s;
  scene.colliders.push_back(box);
  return build_world<Dim>(scene);
}

/// The block squeezed toward the floor by `factor` (< 1): every particle compressed, so the
/// bulk term is active everywhere (the expensive case for the Newton step).
template <int Dim>
Points<Dim> squeezed(const World<Dim>& world, double factor) {
  Points<Dim> x = world.fluid.position;
  const Vec<Dim> lo = x.rowwise().minCoeff();
  x = ((x.colwise() - lo) * factor).colwise() + lo;
  return x;
}

}  // namespace ipsph::bench
