// Tests of the pair slopes W'(r)/r that a state keeps from its density's kernel evaluations
// (compute_density_and_slopes, sph/density.hpp) and the bulk rows read (energy/pair_slopes.hpp):
// the densities are compute_density's bit for bit, slope times r is Kernel::gradient's vector
// bit for bit, and the rows dJ/dx built from the slopes are those built from the kernel, on the
// state's exact lists and on a pattern's wider ones, in 2D and 3D.

#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <memory>
#include <random>
#include <vector>

#include "energy/bulk_energy.hpp"
#include "energy/particle_state.hpp"
#include "tests/tank_world.hpp"

namespace ipsph {
namespace {

using testing_support::tank_world;

/// The same state without its slopes: the rows then take every gradient from the kernel.
template <int Dim>
ParticleState<Dim> without_slopes(const ParticleState<Dim>& state) {
  ParticleState<Dim> plain = state;
  plain.fluid_slope.clear();
  plain.boundary_slope.clear();
  return plain;
}

/// The boundary samples with fluid neighbours (those that carry rows).
template <int Dim>
std::vector<int> samples_with_fluid(const ParticleState<Dim>& state) {
  std::vector<int> samples;
  for (int b = 0; b < state.boundary().size(); ++b)
    if (state.sample_density[b] > 0) samples.push_back(b);
  return samples;
}

/// A compressed, jittered block in a tank: every particle has fluid and most have sample
/// neighbours.
template <int Dim>
struct SlopeCase {
  World<Dim> world = tank_world<Dim>(0.01, 10, 2.2e9);
  std::unique_ptr<ParticleState<Dim>> state;

  SlopeCase() {
    const std::vector<int> counts = Dim == 2 ? std::vector<int>{8, 7} : std::vector<int>{5, 4, 4};
    world.fluid.position = testing_support::corner_block<Dim>(0.01, counts, 0.93, 0.08, 5);
    state = std::make_unique<ParticleState<Dim>>(world);
    state->update(world.fluid.position);
  }

  std::vector<int> all_particles() const {
    std::vector<int> particles(state->size());
    for (int i = 0; i < state->size(); ++i) particles[i] = i;
    return particles;
  }

};

/// Every fluid pair and every (sample, fluid) pair within `radius`, ascending: wider lists than
/// the state's, as a pattern's are.
template <int Dim>
void brute_force_lists(const ParticleState<Dim>& s, double radius, NeighborList& fluid, NeighborList& sample_fluid) {
  const double r2 = radius * radius;
  fluid.offset.assign(1, 0);
  fluid.index.clear();
  for (int i = 0; i < s.size(); ++i) {
    for (int j = 0; j < s.size(); ++j)
      if (j != i && (s.position.col(i) - s.position.col(j)).squaredNorm() < r2) fluid.index.push_back(j);
    fluid.offset.push_back(static_cast<int>(fluid.index.size()));
  }
  sample_fluid.offset.assign(1, 0);
  sample_fluid.index.clear();
  for (int b = 0; b < s.boundary().size(); ++b) {
    for (int j = 0; j < s.size(); ++j)
      if ((s.position.col(j) - s.boundary().position.col(b)).squaredNorm() < r2) sample_fluid.index.push_back(j);
    sample_fluid.offset.push_back(static_cast<int>(sample_fluid.index.size()));
  }
}

template <class Matrix>
void expect_same_rows(const Matrix& got, const Matrix& expected) {
  ASSERT_EQ(got.rows(), expected.rows());
  ASSERT_EQ(got.nonZeros(), expected.nonZeros());
  ASSERT_TRUE(std::equal(got.outerIndexPtr(), got.outerIndexPtr() + got.rows() + 1, expected.outerIndexPtr()));
  ASSERT_TRUE(std::equal(got.innerIndexPtr(), got.innerIndexPtr() + got.nonZeros(), expected.innerIndexPtr()));
  // Bits, not ==: a -0 where the kernel gives +0 would be another row.
  for (long k = 0; k < got.nonZeros(); ++k)
    ASSERT_EQ(std::memcmp(got.valuePtr() + k, expected.valuePtr() + k, sizeof(double)), 0) << "entry " << k;
}

template <int Dim>
void check_densities_and_slopes() {
  const SlopeCase<Dim> c;
  const ParticleState<Dim>& s = *c.state;
  const Kernel<Dim>& kernel = c.world.kernel;
  std::vector<double> density;
  compute_density(kernel, s.position, c.world.fluid.mass, s.fluid_neighbors, s.boundary(), &s.boundary_neighbors,
                  c.world.rest_density, density);
  ASSERT_EQ(density.size(), s.density.size());
  for (size_t i = 0; i < density.size(); ++i) ASSERT_EQ(s.density[i], density[i]) << i;
  ASSERT_EQ(s.fluid_slope.size(), s.fluid_neighbors.index.size());
  ASSERT_EQ(s.boundary_slope.size(), s.boundary_neighbors.index.size());
  long nonzero = 0;
  for (int i = 0; i < s.size(); ++i) {
    for (int q = s.fluid_neighbors.offset[i]; q < s.fluid_neighbors.offset[i + 1]; ++q) {
      const Vec<Dim> r = s.position.col(i) - s.position.col(s.fluid_neighbors.index[q]);
      const Vec<Dim> expected = kernel.gradient(r);
      const Vec<Dim> got = s.fluid_slope[q] * r;
      for (int d = 0; d < Dim; ++d) ASSERT_EQ(got[d], expected[d]) << "pair " << q;
      nonzero += expected.squaredNorm() > 0;
    }
    for (int q = s.boundary_neighbors.offset[i]; q < s.boundary_neighbors.offset[i + 1]; ++q) {
      const Vec<Dim> r = s.position.col(i) - s.boundary().position.col(s.boundary_neighbors.index[q]);
      const Vec<Dim> expected = kernel.gradient(r);
      const Vec<Dim> got = s.boundary_slope[q] * r;
      for (int d = 0; d < Dim; ++d) ASSERT_EQ(got[d], expected[d]) << "boundary pair " << q;
    }
  }
  EXPECT_GT(nonzero, 4L * s.size());  // not an empty case
  EXPECT_GT(s.boundary_neighbors.index.size(), 0u);
}

TEST(PairSlopes, DensitiesAndGradientsAreTheKernelsBitForBit2D) { check_densities_and_slopes<2>(); }
TEST(PairSlopes, DensitiesAndGradientsAreTheKernelsBitForBit3D) { check_densities_and_slopes<3>(); }

template <int Dim>
void check_rows() {
  const SlopeCase<Dim> c;
  const std::vector<int> particles = c.all_particles(), samples = samples_with_fluid(*c.state);
  ASSERT_FALSE(samples.empty());
  const ParticleState<Dim> plain = without_slopes(*c.state);
  // The state's exact lists.
  expect_same_rows(BulkEnergy<Dim>::volume_ratio_rows(*c.state, particles, samples),
                   BulkEnergy<Dim>::volume_ratio_rows(plain, particles, samples));
  // A pattern's lists: the pairs within r_s (1 + 0.2), some of them beyond r_s (grad W = 0,
  // from the kernel since the state does not list them).
  NeighborList fluid, sample_fluid;
  const double wide = 1.2 * c.world.support_radius();
  brute_force_lists(*c.state, wide, fluid, sample_fluid);
  ASSERT_GT(fluid.index.size(), c.state->fluid_neighbors.index.size());
  NeighborList sample_lists;  // the rows of `samples` only
  sample_lists.offset.push_back(0);
  for (const int b : samples) {
    sample_lists.index.insert(sample_lists.index.end(), sample_fluid.index.begin() + sample_fluid.offset[b],
                              sample_fluid.index.begin() + sample_fluid.offset[b + 1]);
    sample_lists.offset.push_back(static_cast<int>(sample_lists.index.size()));
  }
  const auto with_slopes = BulkEnergy<Dim>::volume_ratio_rows(*c.state, particles, fluid, samples, sample_lists);
  expect_same_rows(with_slopes, BulkEnergy<Dim>::volume_ratio_rows(plain, particles, fluid, samples, sample_lists));
  // The comparison can fail: slopes of the wrong pairs give other rows.
  ParticleState<Dim> shifted = *c.state;
  std::rotate(shifted.fluid_slope.begin(), shifted.fluid_slope.begin() + 1, shifted.fluid_slope.end());
  const auto wrong = BulkEnergy<Dim>::volume_ratio_rows(shifted, particles, samples);
  const auto right = BulkEnergy<Dim>::volume_ratio_rows(plain, particles, samples);
  long differ = 0;
  for (long k = 0; k < right.nonZeros(); ++k) differ += wrong.valuePtr()[k] != right.valuePtr()[k];
  EXPECT_GT(differ, 0);
  // And the boundary slopes are read too (by the particles' rows and the samples').
  ParticleState<Dim> scaled = *c.state;
  for (double& slope : scaled.boundary_slope) slope *= 1.0 + 1e-9;
  const auto wrong_boundary = BulkEnergy<Dim>::volume_ratio_rows(scaled, particles, samples);
  long boundary_differ = 0;
  for (long k = 0; k < right.nonZeros(); ++k)
    boundary_differ += wrong_boundary.valuePtr()[k] != right.valuePtr()[k];
  EXPECT_GT(boundary_differ, 0);
}

/// The rows on states reached the ways the solver reaches them: shared candidates moved along
/// a walk (the default), Verlet lists kept across updates, and lists kept for a nearby point.
template <int Dim>
void check_rows_after_moves() {
  SlopeCase<Dim> c;
  const std::vector<int> particles = c.all_particles();
  auto candidates = std::make_shared<NeighborCandidates<Dim>>();
  ParticleState<Dim> shared(c.world), verlet(c.world);
  shared.share_candidates(candidates, 0.1 * c.world.support_radius());
  verlet.set_skin(0.3 * c.world.support_radius());
  Points<Dim> x = c.world.fluid.position;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> step(-0.01 * c.world.support_radius(), 0.01 * c.world.support_radius());
  auto expect_kernel_rows = [&](const ParticleState<Dim>& state) {
    const std::vector<int> samples = samples_with_fluid(state);
    expect_same_rows(BulkEnergy<Dim>::volume_ratio_rows(state, particles, samples),
                     BulkEnergy<Dim>::volume_ratio_rows(without_slopes(state), particles, samples));
  };
  for (int k = 0; k < 6; ++k) {
    for (int i = 0; i < x.cols(); ++i)
      for (int d = 0; d < Dim; ++d) x(d, i) += step(rng);
    shared.update(x);
    verlet.update(x);
    expect_kernel_rows(shared);
    expect_kernel_rows(verlet);
    ParticleState<Dim> near = shared;
    near.update_keeping_lists(x + 1e-3 * Points<Dim>::Ones(Dim, x.cols()) * c.world.spacing);
    expect_kernel_rows(near);
  }
  EXPECT_GT(verlet.fluid_neighbors.index.size(), shared.fluid_neighbors.index.size());  // pairs beyond r_s
}

TEST(PairSlopes, RowsFromTheSlopesAreTheKernelsBitForBit2D) { check_rows<2>(); }
TEST(PairSlopes, RowsFromTheSlopesAreTheKernelsBitForBit3D) { check_rows<3>(); }
TEST(PairSlopes, RowsAfterMovesAreTheKernelsBitForBit2D) { check_rows_after_moves<2>(); }
TEST(PairSlopes, RowsAfterMovesAreTheKernelsBitForBit3D) { check_rows_after_moves<3>(); }

}  // namespace
}  // namespace ipsph
