// Tests of the WCSPH baseline (solvers/wcsph/time_step_wcsph.hpp, docs/design.md §3) and of `ipsph run` with it
// (app/run.hpp): a hydrostatic tank settles to p = rho0 g (H - y) (docs/design.md §6), the coarse
// 2D dam break follows Martin & Moyce (1952), an exploding run fails with exit status 3 and
// still writes its summary, and runs are bit-for-bit reproducible.

#include <gtest/gtest.h>
#include <omp.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "app/metrics.hpp"
#include "app/run.hpp"
#include "scenes/build_world.hpp"
#include "solvers/wcsph/time_step_wcsph.hpp"
#include "tank_world.hpp"

namespace ipsph {
namespace {

namespace fs = std::filesystem;
using testing_support::still_tank_scene;

/// Sets the OpenMP thread count for a scope and restores it after.
class ThreadCount {
 public:
  explicit ThreadCount(int threads) { omp_set_num_threads(threads); }
  ~ThreadCount() { omp_set_num_threads(saved_); }

 private:
  int saved_ = omp_get_max_threads();
};

/// A fresh, empty output folder under the system temp dir, removed on scope exit.
class TempDir {
 public:
  explicit TempDir(const std::string& name)
      : path_(fs::temp_directory_path() /
              ("ipsph_test_wcsph_" + name + "_" + std::to_string(::getpid()))) {
    fs::remove_all(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

std::string read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

/// A 2D tank `width` wide and `tank_height` high with water up to `depth`, at rest.
Scene tank_scene(double width, double depth, double tank_height, double spacing,
                 double bulk_modulus, double artificial_viscosity) {
  Scene scene = still_tank_scene("test_wcsph tank", width, depth, tank_height, spacing);
  scene.fluid.bulk_modulus = bulk_modulus;
  scene.wcsph.artificial_viscosity = artificial_viscosity;
  return scene;
}

// --- (a) hydrostatic tank ---------------------------------------------------------------

TEST(Wcsph, HydrostaticTankSettles) {
  // 20 x 20 particles (0.05 m of water in a 0.05 m wide tank, s = 2.5 mm). kappa = 1e5 Pa
  // gives c = 10 m/s, 14 sqrt(g H) (compression rho0 g H / kappa = 0.5 %), and a CFL step of
  // 0.2 ms. The water starts uncompressed and falls into its hydrostatic state; what is left
  // is mostly the tank's lowest acoustic mode (velocity ~ c x 0.25 % = 2.5 cm/s). Monaghan's
  // viscosity damps a mode of wave number k at about alpha h c k^2 / 8: with the usual
  // alpha = 0.1 that mode lives ~8 s (measured: the error still swings between 5 % and 25 %
  // after 1 s), with alpha = 1 it is gone in ~0.15 s. The test uses alpha = 1 and 0.3 s.
  // One thread: 400 particles are too few for OpenMP to pay off on a shared machine.
  ThreadCount threads(1);
  const double width = 0.05, depth = 0.05, rho0 = 1000, g = 9.81;
  const Scene scene = tank_scene(width, depth, 0.08, 0.0025, 1e5, 1.0);
  World<2> world = build_world<2>(scene);
  ASSERT_EQ(world.fluid.size(), 400);
  TimeStepWcsph<2> wcsph(world, scene.wcsph);
  EXPECT_NEAR(wcsph.sound_speed(), 10.0, 1e-12);
  EXPECT_NEAR(wcsph.tait_stiffness(), 1e5 / 7, 1e-9);

  const double height =
      fluid_height_from_volume(world.fluid.size(), world.fluid.rest_volume, width);
  EXPECT_NEAR(height, depth, 1e-3 * depth);  // 400 V0 / width, V0 = s^2 up to the lattice sum
  std::vector<double> density, pressure;
  wcsph.evaluate(density, pressure);
  // At rest and uncompressed the pressure is 0 everywhere: the error of that is
  // rms(1 - y/H) = 1/sqrt(3) = 0.58, the scale the settled error is compared with.
  const double initial_error =
      hydrostatic_pressure_rms_error<2>(world.fluid.position, pressure, rho0, g, height, 0.0);
  EXPECT_NEAR(initial_error, 0.577, 0.01);

  const auto start = std::chrono::steady_clock::now();
  double t = 0;
  int steps = 0, penetrations = 0;
  while (t < 0.3) {
    const double dt = wcsph.stable_dt();
    const WcsphStepStats stats = wcsph.step(t, dt);
    ASSERT_TRUE(stats.finite) << "t = " << t;
    penetrations += stats.penetrations;
    t += dt;
    ++steps;
  }
  wcsph.evaluate(density, pressure);
  const double error =
      hydrostatic_pressure_rms_error<2>(world.fluid.position, pressure, rho0, g, height, 0.0);
  const double max_speed = world.fluid.velocity.colwise().norm().maxCoeff();
  // Measured: error 0.028 at 0.3 s, 0.026 - 0.036 from 0.15 to 0.35 s (WCSPH's known deficit: the
  // clamped free-surface layer and the particles beside the walls and corners), max speed
  // 5e-3 m/s. Bounds with a factor > 2 of margin: error 0.08 and 0.02 m/s (3 % of
  // sqrt(g H) = 0.7 m/s, the speed scale of the water falling into place).
  EXPECT_LT(error, 0.08) << "after " << steps << " steps";
  EXPECT_LT(max_speed, 0.02);
  // Compression close to rho0 g H / kappa = 0.5 % at the floor, and no particle left the tank.
  double max_error = 0, mean_error = 0;
  density_error(density, rho0, max_error, mean_error);
  EXPECT_GT(max_error, 0.002);
  EXPECT_LT(max_error, 0.02);
  EXPECT_EQ(penetrations, 0);
  EXPECT_EQ(count_penetrations<2>(world, world.fluid.position, t), 0);
  EXPECT_GT(world.fluid.position.row(0).minCoeff(), 0.0);
  EXPECT_LT(world.fluid.position.row(0).maxCoeff(), width);
  EXPECT_GT(world.fluid.position.row(1).minCoeff(), 0.0);
  EXPECT_LT(world.fluid.position.row(1).maxCoeff(), depth + 0.5 * world.spacing);  // no splash
  RecordProperty("pressure_rms_error", std::to_string(error));
  RecordProperty("max_speed", std::to_string(max_speed));
  RecordProperty("max_compression", std::to_string(max_error));
  RecordProperty("top", std::to_string(world.fluid.position.row(1).maxCoeff()));
  RecordProperty("wall_time_s", std::to_string(seconds_since(start)));
}

// --- (b) dam break ----------------------------------------------------------------------

TEST(Wcsph, CoarseDamBreakFollowsMartinMoyce) {
  // The shipped 2D dam break at 10 particles across the column (s = a / 10 = 5.715 mm; the
  // column 0.05715 x 0.1143 m is 10 x 20 of them; the tank 0.32 x 0.16 m is 55.99 x 28.0, so
  // the far wall's samples are 0.006 s off the fluid lattice, which the front never
  // reaches before 0.2 s). 200 particles, t = 0.2 s (T = 3.7 in Martin & Moyce's units).
  // Martin & Moyce (1952), Phil. Trans. R. Soc. A 244, n^2 = 2 (shared/data).
  ThreadCount threads(1);
  TempDir out("dam_break");
  RunOptions options;
  options.scene_path = "scenes/dam_break_2d.json";
  options.solver = "wcsph";
  options.out_dir = out.path().string();
  options.end_time = 0.2;
  options.overrides = {"particle_spacing=0.005715"};
  options.quiet = true;
  options.write_frames = false;
  const RunOutcome outcome = run_scene(options);
  const nlohmann::json& summary = outcome.summary;
  ASSERT_EQ(outcome.exit_code, exit_ok) << summary.dump(2);
  EXPECT_EQ(summary["status"], "ok");
  EXPECT_EQ(summary["finite"], true);
  EXPECT_EQ(summary["particles"], 200);
  EXPECT_NEAR(summary["simulated_time"].get<double>(), 0.2, 1e-12);
  EXPECT_EQ(summary["penetrations"], 0);
  EXPECT_TRUE(fs::is_regular_file(out.path() / "summary.json"));
  const nlohmann::json& metrics = summary["metrics"];
  ASSERT_TRUE(metrics["front_rms_error"].is_number()) << metrics.dump(2);
  // Measured (t <= 0.2 s, all 15 front and 11 height points of the experiment): front RMS
  // 0.100 a (best constant shift -0.035 in T, shifted RMS 0.093 a: this coarse run is not
  // ahead of the experiment, it is off in shape), height RMS 0.044 (in units of n^2 a). The
  // default 20 across gives 0.084 a and 0.040. Bounds with 50 % margin: 0.15 a and 0.07 —
  // far below what a broken run gives (a column that does not collapse: Z = 1 against
  // Z_exp up to 4.1 has a front RMS of 1.83 a).
  const double front = metrics["front_rms_error"].get<double>();
  const double height = metrics["height_rms_error"].get<double>();
  EXPECT_LT(front, 0.15);
  EXPECT_LT(height, 0.07);
  EXPECT_EQ(metrics["front_points"].get<int>(), 15);
  EXPECT_EQ(metrics["height_points"].get<int>(), 11);
  RecordProperty("front_rms_error", std::to_string(front));
  RecordProperty("height_rms_error", std::to_string(height));
  RecordProperty("wall_time_s", std::to_string(summary["wall_time_s"].get<double>()));
}

// --- (c) a run that explodes ------------------------------------------------------------

TEST(Wcsph, ExplodingRunFailsWithStatusThreeAndASummary) {
  // The hydrostatic scene at s = 5 mm (400 particles) has a CFL step of 0.4 r_s / c =
  // 0.13 ms; a fixed step of 5 ms is 40 times that: the wall and pressure forces overshoot
  // and the density error passes solvers.wcsph.max_density_error (0.5) within a few steps.
  ThreadCount threads(1);
  TempDir out("explode");
  RunOptions options;
  options.scene_path = "scenes/hydrostatic_2d.json";
  options.solver = "wcsph";
  options.out_dir = out.path().string();
  options.dt = 5e-3;
  options.overrides = {"particle_spacing=0.005"};
  options.quiet = true;
  options.write_frames = false;
  const RunOutcome outcome = run_scene(options);
  EXPECT_EQ(outcome.exit_code, exit_failed);
  EXPECT_EQ(exit_failed, 3);
  const nlohmann::json& summary = outcome.summary;
  EXPECT_EQ(summary["status"], "failed");
  const std::string message = summary["message"].get<std::string>();
  EXPECT_FALSE(message.empty());
  EXPECT_LT(summary["simulated_time"].get<double>(), 0.5) << "it must stop early";
  EXPECT_GT(summary["steps"].get<long>(), 0);
  // summary.json is on disk and says the same; steps.csv has the rows up to the failure.
  const fs::path summary_path = out.path() / "summary.json";
  ASSERT_TRUE(fs::is_regular_file(summary_path));
  const nlohmann::json on_disk = nlohmann::json::parse(read_file(summary_path));
  EXPECT_EQ(on_disk["status"], "failed");
  EXPECT_EQ(on_disk["message"], message);
  EXPECT_EQ(on_disk["wcsph"]["fixed_dt"], 5e-3);
  EXPECT_TRUE(fs::is_regular_file(out.path() / "steps.csv"));
  RecordProperty("message", message);

  // The executable reports the same failure as its exit status (docs/design.md §5).
  TempDir cli_out("explode_cli");
  const std::string command = std::string(IPSPH_BINARY) +
                              " run scenes/hydrostatic_2d.json --solver wcsph --dt 5e-3"
                              " --set particle_spacing=0.005 --threads 1 --no-frames --quiet"
                              " --out " +
                              cli_out.path().string() + " > /dev/null 2>&1";
  const int status = std::system(command.c_str());
  ASSERT_TRUE(WIFEXITED(status)) << command;
  EXPECT_EQ(WEXITSTATUS(status), 3) << command;
  EXPECT_TRUE(fs::is_regular_file(cli_out.path() / "summary.json"));
}

// --- (d) determinism --------------------------------------------------------------------

/// Positions and velocities after `steps` CFL steps of a small dam break (10 x 10 water
/// particles in a tank 2.5 times wider and 1.5 times higher), thrown at the floor and to the
/// right at 0.3 m/s so that pressure, viscosity and walls act from the first step, with
/// `threads` OpenMP threads.
std::pair<Points<2>, Points<2>> small_dam_break_state(int threads, int steps) {
  ThreadCount count(threads);
  Scene scene = tank_scene(0.05, 0.05, 0.075, 0.005, 1e5, 0.05);
  scene.colliders[0].max[0] = 0.125;
  scene.blocks[0].velocity = {0.3, -0.3};
  World<2> world = build_world<2>(scene);
  TimeStepWcsph<2> wcsph(world, scene.wcsph);
  double t = 0;
  for (int k = 0; k < steps; ++k) {
    const double dt = wcsph.stable_dt();
    wcsph.step(t, dt);
    t += dt;
  }
  return {world.fluid.position, world.fluid.velocity};
}

TEST(Wcsph, BitIdenticalRepeatedAndAcrossThreadCounts) {
  const auto first = small_dam_break_state(2, 50);
  const auto second = small_dam_break_state(2, 50);
  const auto serial = small_dam_break_state(1, 50);
  const Points<2> start = small_dam_break_state(1, 0).first;
  // 50 steps (20 ms) only: with 2 threads on a loaded machine every parallel region can cost
  // a scheduler slice. The particles did move, under pressure and gravity, so that equality
  // is not trivial ...
  ASSERT_GT((first.first - start).colwise().norm().maxCoeff(), 0.5 * 0.005);
  ASSERT_GT((first.second.colwise().norm().array() - 0.3 * std::sqrt(2.0)).abs().maxCoeff(), 0.1);
  // ... and identically: neighbour lists are sorted, every sum runs in index order, and the
  // OpenMP loops only split independent per-particle work.
  EXPECT_TRUE(first.first == second.first);
  EXPECT_TRUE(first.second == second.second);
  EXPECT_TRUE(first.first == serial.first);
  EXPECT_TRUE(first.second == serial.second);
}

TEST(Wcsph, RunsOfTheSameSceneWriteIdenticalFrames) {
  // End to end: two `run`s of the same scene write byte-identical frames (positions,
  // velocities, density, pressure at full precision) and the same steps.csv apart from the
  // wall-time column.
  ThreadCount threads(1);
  std::vector<std::string> frames, steps;
  for (int run = 0; run < 2; ++run) {
    TempDir out("repeat" + std::to_string(run));
    RunOptions options;
    options.scene_path = "scenes/dam_break_2d.json";
    options.out_dir = out.path().string();
    options.end_time = 0.02;
    options.overrides = {"particle_spacing=0.005715", "output_interval=0.01"};
    options.quiet = true;
    const RunOutcome outcome = run_scene(options);
    ASSERT_EQ(outcome.exit_code, exit_ok);
    const fs::path last = out.path() / "frames" / "frame_000002.vtu";
    ASSERT_TRUE(fs::is_regular_file(last));
    frames.push_back(read_file(last));
    // steps.csv without its wall-time column (the 8th).
    std::ifstream csv(out.path() / "steps.csv");
    std::string line, kept;
    while (std::getline(csv, line)) {
      int column = 0;
      std::string row;
      size_t begin = 0;
      while (true) {
        const size_t comma = line.find(',', begin);
        const std::string cell =
            line.substr(begin, comma == std::string::npos ? comma : comma - begin);
        if (column != 7) row += cell + ",";
        ++column;
        if (comma == std::string::npos) break;
        begin = comma + 1;
      }
      kept += row + "\n";
    }
    steps.push_back(kept);
  }
  EXPECT_FALSE(frames[0].empty());
  EXPECT_TRUE(frames[0] == frames[1]) << "frames differ";
  EXPECT_GT(steps[0].size(), 100u);
  EXPECT_EQ(steps[0], steps[1]);
}

}  // namespace
}  // namespace ipsph
