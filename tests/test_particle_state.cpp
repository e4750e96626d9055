// Tests of energy/particle_state.hpp's shared neighbour candidates: states that take their
// exact lists from candidates searched with a skin have, at every point of a moving sequence,
// bitwise the lists and densities of a state that searches afresh, they search only when a
// particle has moved 0.45 of the skin, and a non-finite position fails as a fresh search does. Also filter_within (sph/neighbor_search.hpp) against
// the brute-force definition.

#include <gtest/gtest.h>

#include <limits>
#include <memory>
#include <stdexcept>
#include <random>

#include "energy/particle_state.hpp"
#include "tests/tank_world.hpp"

namespace ipsph {
namespace {

using testing_support::tank_world;

/// Lattice fluid filling the lower part of the tank, jittered by a tenth of the spacing.
template <int Dim>
Points<Dim> jittered_block(double spacing, int per_axis, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> jitter(-0.1 * spacing, 0.1 * spacing);
  Points<Dim> x = testing_support::lattice<Dim>(per_axis, spacing, 0.5 * spacing);
  for (int i = 0; i < x.cols(); ++i)
    for (int d = 0; d < Dim; ++d) x(d, i) += jitter(rng);
  return x;
}

template <int Dim>
void expect_same_state(const ParticleState<Dim>& got, const ParticleState<Dim>& fresh) {
  ASSERT_EQ(got.fluid_neighbors.offset, fresh.fluid_neighbors.offset);
  ASSERT_EQ(got.fluid_neighbors.index, fresh.fluid_neighbors.index);
  ASSERT_EQ(got.boundary_neighbors.offset, fresh.boundary_neighbors.offset);
  ASSERT_EQ(got.boundary_neighbors.index, fresh.boundary_neighbors.index);
  ASSERT_EQ(got.sample_neighbors.index, fresh.sample_neighbors.index);
  for (int i = 0; i < fresh.size(); ++i) ASSERT_EQ(got.density[i], fresh.density[i]) << i;
  for (size_t b = 0; b < fresh.sample_density.size(); ++b)
    ASSERT_EQ(got.sample_density[b], fresh.sample_density[b]) << b;
}

/// Two states sharing candidates (as the potential's state and probe do), moved alternately
/// along a random walk, against a state that searches at every update.
template <int Dim>
void check_shared_candidates() {
  const double spacing = 0.01;
  const World<Dim> world = tank_world<Dim>(spacing, 12, 2.2e9);
  const double skin = 0.1 * world.support_radius();
  auto candidates = std::make_shared<NeighborCandidates<Dim>>();
  ParticleState<Dim> first(world), second(world), fresh(world);
  first.share_candidates(candidates, skin);
  second.share_candidates(candidates, skin);
  Points<Dim> x = jittered_block<Dim>(spacing, 8, 7);
  std::mt19937 rng(11);
  // Steps of up to 0.02 r_s per coordinate: several updates between searches.
  std::uniform_real_distribution<double> step(-0.02 * world.support_radius(), 0.02 * world.support_radius());
  long pairs = 0;
  for (int k = 0; k < 40; ++k) {
    for (int i = 0; i < x.cols(); ++i)
      for (int d = 0; d < Dim; ++d) x(d, i) += step(rng);
    ParticleState<Dim>& moved = k % 2 == 0 ? first : second;
    moved.update(x);
    fresh.update(x);
    expect_same_state(moved, fresh);
    pairs += static_cast<long>(fresh.fluid_neighbors.index.size());
  }
  EXPECT_GT(pairs, 40L * x.cols());  // not an empty case
  EXPECT_EQ(fresh.rebuilds, 40);
  const long searches = first.rebuilds + second.rebuilds;
  EXPECT_GE(searches, 2);   // the walk outgrows the skin ...
  EXPECT_LE(searches, 20);  // ... but not at every update
}

TEST(ParticleState, SharedCandidatesGiveTheListsAndDensitiesOfAFreshSearch2D) {
  check_shared_candidates<2>();
}
TEST(ParticleState, SharedCandidatesGiveTheListsAndDensitiesOfAFreshSearch3D) {
  check_shared_candidates<3>();
}

TEST(ParticleState, ANonFinitePositionFailsAsAFreshSearchDoes) {
  const double spacing = 0.01;
  const World<2> world = tank_world<2>(spacing, 12, 2.2e9);
  ParticleState<2> shared(world), fresh(world);
  shared.share_candidates(std::make_shared<NeighborCandidates<2>>(), 0.1 * world.support_radius());
  Points<2> x = jittered_block<2>(spacing, 8, 5);
  shared.update(x);
  fresh.update(x);
  for (int column : {0, 5, 63}) {
    Points<2> bad = x;
    bad(0, column) = std::numeric_limits<double>::quiet_NaN();
    EXPECT_THROW(fresh.update(bad), std::runtime_error) << column;
    EXPECT_THROW(shared.update(bad), std::runtime_error) << column;
  }
}

TEST(ParticleState, FilterWithinIsTheBruteForceListOfItsCandidates) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  Points<2> queries(2, 300), sources(2, 200);
  for (int i = 0; i < queries.cols(); ++i) queries.col(i) = Vec<2>(uniform(rng), uniform(rng));
  for (int j = 0; j < sources.cols(); ++j) sources.col(j) = Vec<2>(uniform(rng), uniform(rng));
  const NeighborList candidates = brute_force_neighbors<2>(queries, sources, 0.15, false);
  const NeighborList expected = brute_force_neighbors<2>(queries, sources, 0.1, false);
  const NeighborList got = filter_within<2>(candidates, queries, sources, 0.1);
  EXPECT_EQ(got.offset, expected.offset);
  EXPECT_EQ(got.index, expected.index);
  EXPECT_GT(expected.index.size(), 300u);
  EXPECT_LT(expected.index.size(), candidates.index.size());
}

}  // namespace
}  // namespace ipsph
