// The pressure field the IP solver writes (solvers/ip/ip_solver.cpp, update_pressure): with
// the compression-only bulk energy it is never a tension, and where the water is compressed
// it carries the column's weight.

#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <vector>

#include "scenes/build_world.hpp"
#include "scenes/scene_parser.hpp"
#include "solvers/solver.hpp"

namespace ipsph {
namespace {

TEST(IpPressure, CompressionOnlyWritesNoTension) {
  // The real-water dam break (800 particles, h = 1 ms), 60 steps: on the old field, 1-9 % of
  // the particles (floor row, free surface) had -100 to -330 Pa, the multipliers of the rows
  // the model holds for uncompressed particles.
  omp_set_num_threads(1);
  const Scene scene = load_scene("scenes/dam_break_2d.json", {"fluid.bulk_modulus=2.2e9"});
  World<2> world = build_world<2>(scene);
  auto solver = make_solver<2>("ip", world, scene, 1e-3);
  std::vector<double> density, pressure;
  const double weight = world.rest_density * 9.81 * 2 * 0.05715;  // rho0 g H at the floor
  double t = 0, highest = 0;
  for (int step = 0; step < 60; ++step) {
    const StepResult r = solver->step(t, 1e-3);
    ASSERT_FALSE(r.failed) << r.message;
    t += 1e-3;
    solver->fields(density, pressure);
    ASSERT_EQ(pressure.size(), world.fluid.size());
    EXPECT_GE(*std::min_element(pressure.begin(), pressure.end()), 0.0) << "step " << step;
    highest = std::max(highest, *std::max_element(pressure.begin(), pressure.end()));
  }
  // The clamp only removes tension: the compressed floor still carries about the weight.
  EXPECT_GT(highest, 0.5 * weight);
}

}  // namespace
}  // namespace ipsph
