// Tests of the DFSPH solver (solvers/dfsph/time_step_dfsph.hpp): the still tank, the mean
// density error of every step recomputed from the positions, one-thread determinism, no
// particle outside the tank over the whole dam break, and the scene section.

#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "app/metrics.hpp"
#include "app/run.hpp"
#include "scenes/build_world.hpp"
#include "scenes/scene_parser.hpp"
#include "solvers/dfsph/time_step_dfsph.hpp"
#include "sph/density.hpp"
#include "sph/neighbor_search.hpp"
#include "tank_world.hpp"
#include "test_support.hpp"

namespace ipsph {
namespace {

using testing_support::read_text;
using testing_support::still_tank_scene;
using testing_support::TempFolder;

class OneThread {
 public:
  OneThread() { omp_set_num_threads(1); }
  ~OneThread() { omp_set_num_threads(saved_); }

 private:
  int saved_ = omp_get_max_threads();
};

/// A 2D tank `width` wide with water up to `depth`, at rest (the layout of test_wcsph's tank).
Scene still_tank(double width, double depth, double spacing) {
  Scene scene = still_tank_scene("test_dfsph tank", width, depth, 1.6 * depth, spacing);
  scene.output_interval = 0.01;
  return scene;
}

/// The mean compression of the world's positions, from a neighbour search of its own.
template <int Dim>
double recomputed_mean_compression(const World<Dim>& world, double t) {
  const Points<Dim>& x = world.fluid.position;
  CellGrid<Dim> fluid_grid, sample_grid;
  fluid_grid.build(x, world.support_radius());
  BoundarySamples<Dim> samples;
  world.boundary_at(t, samples);
  sample_grid.build(samples.position, world.support_radius());
  const NeighborList fluid = fluid_grid.query(x, true), boundary = sample_grid.query(x, false);
  std::vector<double> density;
  compute_density(world.kernel, x, world.fluid.mass, fluid, samples, &boundary, world.rest_density,
                  density);
  double max = 0, mean = 0;
  density_error(density, world.rest_density, max, mean);
  return mean;
}

TEST(Dfsph, StillTankPressureAgainstHydrostatic) {
  // 20 x 20 particles in a 0.05 m tank, 0.5 s, steps of at most 1 ms, laminar viscosity
  // 5e-4 m^2/s to damp the lattice rearranging, both tolerances 1e-4 (at the default 1e-3 the
  // written field is at 2.5 %). The pressure is the mean over the last 0.05 s, kernel-averaged
  // (what the frames report, time_step_dfsph.hpp). The bound: an RMS error of 2 %
  // against rho0 g (H - y). The per-particle value before the average is at 4-5 %: its floor
  // rows swing +-10 % from particle to particle while the particles rest (docs/solver.md).
  OneThread threads;
  const double width = 0.05, depth = 0.05, rho0 = 1000, g = 9.81;
  Scene scene = still_tank(width, depth, 0.0025);
  scene.fluid.viscosity = 5e-4;
  scene.dfsph.max_dt = 1e-3;
  scene.dfsph.max_density_error = 1e-4;
  scene.dfsph.max_divergence_error = 1e-4;
  World<2> world = build_world<2>(scene);
  ASSERT_EQ(world.fluid.size(), 400);
  TimeStepDfsph<2> dfsph(world, scene.dfsph, scene.output_interval);
  const double height =
      fluid_height_from_volume(world.fluid.size(), world.fluid.rest_volume, width);
  std::vector<double> density, pressure, particle_pressure;
  double t = 0;
  bool averaging = false;
  while (t < 0.5 - 1e-12) {
    if (!averaging && t >= 0.45) {
      dfsph.evaluate(density, pressure);  // starts the average over the last 0.05 s
      averaging = true;
    }
    const double dt = std::min(dfsph.stable_dt(), 0.5 - t);
    const DfsphStepStats stats = dfsph.step(t, dt);
    ASSERT_TRUE(stats.finite) << "t = " << t;
    EXPECT_FALSE(stats.pressure_cap_hit) << "t = " << t;
    t += dt;
  }
  dfsph.evaluate(density, pressure, &particle_pressure);
  const Points<2>& x = world.fluid.position;
  const double error = hydrostatic_pressure_rms_error<2>(x, pressure, rho0, g, height, 0.0);
  const double particle_error =
      hydrostatic_pressure_rms_error<2>(x, particle_pressure, rho0, g, height, 0.0);
  const double max_speed = world.fluid.velocity.colwise().norm().maxCoeff();
  RecordProperty("pressure_rms_error", std::to_string(error));
  RecordProperty("particle_pressure_rms_error", std::to_string(particle_error));
  RecordProperty("max_speed", std::to_string(max_speed));
  EXPECT_LT(error, 0.02);
  // The average smooths: it does not shift the column's load. Both fields carry the weight of
  // the water above the floor rows to within 2 %.
  double sum = 0, particle_sum = 0;
  for (size_t i = 0; i < pressure.size(); ++i) sum += pressure[i], particle_sum += particle_pressure[i];
  EXPECT_NEAR(sum / particle_sum, 1.0, 0.02);
  EXPECT_LT(max_speed, 0.02);
  EXPECT_GT(x.row(1).minCoeff(), 0.0);
  EXPECT_LT(x.row(1).maxCoeff(), 1.6 * depth);
}

TEST(Dfsph, StillTankColumnBesideASideWallStaysAtRest) {
  // The samples' stiffness is extrapolated from the fluid around them (time_step_dfsph.cpp,
  // weigh_samples). Mirroring the particle's own stiffness instead carried no pressure
  // gradient along a wall: the column beside each side wall lacked 15 % of its support and
  // slid down, 5.6 cm/s after 0.05 s here at tight tolerances (max speed 8.4 cm/s),
  // against 0.3 mm/s and 7 mm/s with the extrapolation.
  OneThread threads;
  const double width = 0.05, depth = 0.05;
  Scene scene = still_tank(width, depth, 0.0025);
  scene.dfsph.max_density_error = 1e-5;
  scene.dfsph.max_divergence_error = 1e-5;
  scene.dfsph.max_iterations = 1000;
  scene.dfsph.max_divergence_iterations = 1000;
  World<2> world = build_world<2>(scene);
  TimeStepDfsph<2> dfsph(world, scene.dfsph, scene.output_interval);
  const double dt = 1e-4;
  for (int step = 0; step < 500; ++step) ASSERT_TRUE(dfsph.step(step * dt, dt).finite);
  double wall_column = 0;
  int count = 0;
  for (int i = 0; i < world.fluid.size(); ++i) {
    const double x = world.fluid.position(0, i);
    if (std::min(x, width - x) > world.spacing) continue;
    wall_column += world.fluid.velocity(1, i);
    ++count;
  }
  ASSERT_EQ(count, 40);
  EXPECT_LT(std::abs(wall_column / count), 0.005);
  EXPECT_LT(world.fluid.velocity.colwise().norm().maxCoeff(), 0.02);
}

TEST(Dfsph, EveryStepMeetsItsToleranceOrReportsTheCap) {
  // The coarse dam break (200 particles, 0.15 s): after every step the mean compression of the
  // positions, from a neighbour search of the test's own, is at most the tolerance unless
  // the step reports that the iteration cap was hit.
  OneThread threads;
  Scene scene = load_scene("scenes/dam_break_2d.json", {"particle_spacing=0.005715"});
  World<2> world = build_world<2>(scene);
  TimeStepDfsph<2> dfsph(world, scene.dfsph, scene.output_interval);
  double t = 0;
  int steps = 0, capped = 0;
  while (t < 0.15) {
    const double dt = dfsph.stable_dt();
    const DfsphStepStats stats = dfsph.step(t, dt);
    ASSERT_TRUE(stats.finite);
    t += dt;
    ++steps;
    const double mean = recomputed_mean_compression(world, t);
    EXPECT_NEAR(mean, stats.mean_density_error, 1e-12) << "step " << steps;
    if (stats.pressure_cap_hit) {
      ++capped;
      continue;
    }
    EXPECT_LE(mean, scene.dfsph.max_density_error) << "step " << steps << ", t = " << t;
  }
  EXPECT_LT(capped, steps / 10) << steps << " steps";
  RecordProperty("steps", steps);
  RecordProperty("capped", capped);
}

TEST(Dfsph, DamBreakKeepsEveryParticleInTheTankAndMeetsItsTolerance) {
  // The whole dam break (800 particles, 0.3 s, about 400 steps). From rest the CFL step is the
  // free-fall one (10 ms), which the step halves until its positions meet the tolerance; the
  // front sliding on the floor and the splash at the far wall are held off the walls by the
  // contact condition (time_step_dfsph.cpp, keep_off_walls). Before either, the run ended
  // "degraded" (6 capped steps) with 1 197 particle-steps outside the tank.
  OneThread threads;
  TempFolder out;
  RunOptions options;
  options.scene_path = "scenes/dam_break_2d.json";
  options.solver = "dfsph";
  options.out_dir = out.path().string();
  options.quiet = true;
  options.write_frames = false;
  const RunOutcome outcome = run_scene(options);
  ASSERT_EQ(outcome.exit_code, exit_ok) << outcome.summary.dump(2);
  EXPECT_EQ(outcome.summary["status"], "ok") << outcome.summary["message"];
  EXPECT_EQ(outcome.summary["iteration_cap_hits"].get<long>(), 0);
  EXPECT_EQ(outcome.summary["penetrations"], 0);
  EXPECT_LE(outcome.summary["mean_density_error"].get<double>(), 1e-3);
  const nlohmann::json& dfsph = outcome.summary["dfsph"];
  EXPECT_GE(dfsph["mean_pressure_iterations"].get<double>(), 2.0);  // min_iterations
  EXPECT_GE(dfsph["mean_divergence_iterations"].get<double>(), 1.0);
  EXPECT_GT(dfsph["rejected_steps"].get<long>(), 0);  // the first step, from rest
  EXPECT_GT(dfsph["wall_contacts"].get<long>(), 0);   // the condition is needed here
  RecordProperty("steps", outcome.summary["steps"].get<int>());
  RecordProperty("wall_contacts", std::to_string(dfsph["wall_contacts"].get<long>()));
  const std::string header = read_text(out.path() / "steps.csv").substr(0, 400);
  for (const char* column : {"pressure_iterations", "divergence_iterations", "cfl",
                             "iteration_cap_hit", "substeps", "wall_contacts"})
    EXPECT_NE(header.find(column), std::string::npos) << column;
}

TEST(Dfsph, TwoRunsOnOneThreadWriteIdenticalFrames) {
  OneThread threads;
  std::vector<std::string> frames;
  for (int run = 0; run < 2; ++run) {
    TempFolder out;
    RunOptions options;
    options.scene_path = "scenes/dam_break_2d.json";
    options.solver = "dfsph";
    options.out_dir = out.path().string();
    options.end_time = 0.05;
    options.overrides = {"particle_spacing=0.005715"};
    options.quiet = true;
    ASSERT_EQ(run_scene(options).exit_code, exit_ok);
    frames.push_back(read_text(out.path() / "frames" / "frame_000005.vtu"));
    ASSERT_FALSE(frames.back().empty());
  }
  EXPECT_TRUE(frames[0] == frames[1]);
}

TEST(Dfsph, SceneSectionAndDefaults) {
  const Scene plain = load_scene("scenes/hydrostatic_2d.json");
  EXPECT_EQ(plain.dfsph.max_density_error, 1e-3);
  EXPECT_EQ(plain.dfsph.min_iterations, 2);
  EXPECT_TRUE(plain.dfsph.divergence_solver);
  const Scene set =
      load_scene("scenes/hydrostatic_2d.json",
                 {"solvers.dfsph.max_density_error=1e-5", "solvers.dfsph.warm_start=false",
                  "solvers.dfsph.max_iterations=7"});
  EXPECT_EQ(set.dfsph.max_density_error, 1e-5);
  EXPECT_FALSE(set.dfsph.warm_start);
  EXPECT_EQ(set.dfsph.max_iterations, 7);
  EXPECT_THROW(load_scene("scenes/hydrostatic_2d.json", {"solvers.dfsph.cfl=-1"}), SceneError);
  EXPECT_THROW(load_scene("scenes/hydrostatic_2d.json", {"solvers.dfsph.tolerance=1"}), SceneError);
}

}  // namespace
}  // namespace ipsph
