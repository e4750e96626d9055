// The run loop's own contracts: reordering particles along the space-filling curve during a
// run changes nothing but the order (ids follow the particles).
#include <gtest/gtest.h>

#include <dlfcn.h>

#include <filesystem>
#include <string>

#include "app/compare.hpp"
#include "app/run.hpp"
#include "app/vtu.hpp"
#include "tests/test_support.hpp"

namespace ipsph {
namespace {

RunOutcome run_dam_break(const std::string& solver, int reorder_interval,
                         const std::filesystem::path& out) {
  RunOptions options;
  options.scene_path = "scenes/dam_break_2d.json";
  options.solver = solver;
  options.out_dir = out.string();
  options.end_time = 0.05;
  options.threads = 1;
  options.quiet = true;
  // 10 particles across: cheap, and the column has collapsed and mixed by t = 0.05 s.
  options.overrides = {"particle_spacing=0.005715",
                       "reorder_interval=" + std::to_string(reorder_interval)};
  return run_scene(options);
}

class RunReorder : public ::testing::TestWithParam<std::string> {};

TEST_P(RunReorder, ReorderingDuringARunKeepsEveryParticleWhereItWas) {
  testing_support::TempFolder folder;
  const RunOutcome plain = run_dam_break(GetParam(), 0, folder.path() / "plain");
  const RunOutcome sorted = run_dam_break(GetParam(), 3, folder.path() / "sorted");
  ASSERT_EQ(plain.exit_code, exit_ok);
  ASSERT_EQ(sorted.exit_code, exit_ok);
  EXPECT_EQ(plain.summary["steps"], sorted.summary["steps"]);
  const auto a = read_frame_series(folder.path() / "plain");
  const auto b = read_frame_series(folder.path() / "sorted");
  ASSERT_EQ(a.size(), b.size());
  ASSERT_GE(a.size(), 5u);
  // Matched by id; only the summation order differs (neighbours are visited in index order),
  // so positions agree to round-off amplified over ~50-700 steps, far below a spacing.
  const double rms = position_rms(a.back(), b.back());
  EXPECT_LT(rms, 1e-6 * 0.005715) << GetParam();
  // And the reorder did happen: the particle order in the last frame differs.
  EXPECT_NE(a.back().id, b.back().id);
}

INSTANTIATE_TEST_SUITE_P(EverySolver, RunReorder, ::testing::Values("ip", "wcsph", "dfsph"));

}  // namespace
}  // namespace ipsph

namespace ipsph {
namespace {

// blocks[i].spacing: a finer lattice than the scene's with the scene's particle mass starts
// the block compressed, rho / rho0 = (s / s_block)^d (1.2 here in 2D, up to the SPH sum).
// summary.json's "blas" names the library CHOLMOD's BLAS calls bind to: a mapped file that
// defines dgemm_, and the one whose dgemm_ the global lookup finds.
TEST(RunBlas, TheReportedBlasDefinesTheDgemmThatIsCalled) {
  const std::string blas = loaded_blas();
  ASSERT_NE(blas, "unknown");
  void* handle = dlopen(blas.c_str(), RTLD_NOW | RTLD_NOLOAD);
  ASSERT_NE(handle, nullptr) << blas << " is not loaded in this process";
  void* own = dlsym(handle, "dgemm_");
  EXPECT_NE(own, nullptr) << blas << " has no dgemm_";
  EXPECT_EQ(own, dlsym(RTLD_DEFAULT, "dgemm_")) << blas << " is not the dgemm_ that is called";
  dlclose(handle);
}

TEST(RunBlocks, AFinerBlockSpacingStartsTheBlockCompressed) {
  testing_support::TempFolder folder;
  RunOptions options;
  options.scene_path = "scenes/extreme/compressed_release.json";
  options.solver = "wcsph";
  options.out_dir = (folder.path() / "out").string();
  options.end_time = 1e-5;
  options.threads = 1;
  options.quiet = true;
  const RunOutcome outcome = run_scene(options);
  ASSERT_EQ(outcome.exit_code, exit_ok) << outcome.summary["message"];
  // WCSPH's max compression is that of the state each step starts from: here the initial one.
  EXPECT_NEAR(outcome.summary["max_density_error"].get<double>(), 0.2, 0.03);
}

}  // namespace
}  // namespace ipsph

namespace ipsph {
namespace {

// The iterative linear solve (solvers.ip.linear = "pcg", docs/performance.md, "Iterative path") on
// real water: at its default tolerance Newton takes the iterations it takes with CHOLMOD
// (within 5 %) and the particles end where they do with CHOLMOD (to a small fraction of a
// spacing), over the first 20 steps of the dam break; and the run reports its CG iterations.
/// The real-water dam break at h = 1 ms, one thread, to `end_time` (one output at its end, frames
/// or not) on the linear path `linear`, into folder/linear.
RunOutcome water_dam_break(const std::filesystem::path& folder, const std::string& linear, double end_time,
                           bool frames) {
  RunOptions options;
  options.scene_path = "scenes/dam_break_2d.json";
  options.solver = "ip";
  options.out_dir = (folder / linear).string();
  options.dt = 0.001;
  options.end_time = end_time;
  options.threads = 1;
  options.quiet = true;
  options.write_frames = frames;
  options.overrides = {"fluid.bulk_modulus=2.2e9", "output_interval=" + std::to_string(end_time),
                       "solvers.ip.linear=" + linear};
  return run_scene(options);
}

TEST(RunLinearSolve, PcgFollowsTheCholmodRunOnTheWaterDamBreak) {
  testing_support::TempFolder folder;
  auto run = [&](const std::string& linear) { return water_dam_break(folder.path(), linear, 0.02, true); };
  // 800 particles: "auto" (the default) takes the direct path.
  const RunOutcome schur = run("auto");
  const RunOutcome pcg = run("pcg");
  ASSERT_EQ(schur.exit_code, exit_ok) << schur.summary["message"];
  ASSERT_EQ(pcg.exit_code, exit_ok) << pcg.summary["message"];
  EXPECT_EQ(schur.summary["ip"]["linear"], "schur");
  EXPECT_EQ(pcg.summary["ip"]["linear"], "pcg");
  const double its_schur = schur.summary["newton_iterations_total"].get<double>();
  const double its_pcg = pcg.summary["newton_iterations_total"].get<double>();
  EXPECT_NEAR(its_pcg, its_schur, 0.05 * its_schur);
  EXPECT_EQ(schur.summary["timing"]["cg_iterations"], 0);
  EXPECT_GE(pcg.summary["timing"]["cg_iterations"].get<long>(), its_pcg);
  EXPECT_EQ(pcg.summary["timing"]["cg_unconverged_solves"], 0);
  const auto a = read_frame_series(folder.path() / "auto");
  const auto b = read_frame_series(folder.path() / "pcg");
  ASSERT_EQ(a.size(), b.size());
  ASSERT_GE(a.size(), 2u);
  const double spacing = 0.0028575;
  EXPECT_LT(position_rms(a.back(), b.back()), 0.01 * spacing);
}

// Rows switched on along a step (solvers.ip.predict_activations) on both paths: through the
// dam break's impact (0.12 s at 1 ms, real water) the pcg path switches rows on in about as
// many directions as the direct path, and so takes its Newton iterations within 5 %. Without
// it the pcg path took 295 iterations against the direct path's 242 (docs/performance.md,
// "Rows switched on, on the pcg path").
TEST(RunLinearSolve, ThePcgPathSwitchesRowsOnAsTheDirectPathDoes) {
  testing_support::TempFolder folder;
  auto run = [&](const std::string& linear) { return water_dam_break(folder.path(), linear, 0.12, false); };
  const RunOutcome schur = run("schur");
  const RunOutcome pcg = run("pcg");
  ASSERT_EQ(schur.exit_code, exit_ok) << schur.summary["message"];
  ASSERT_EQ(pcg.exit_code, exit_ok) << pcg.summary["message"];
  EXPECT_EQ(pcg.summary["status"], "ok");
  const double directions_schur = schur.summary["activations"]["directions"].get<double>();
  const double directions_pcg = pcg.summary["activations"]["directions"].get<double>();
  EXPECT_GE(directions_schur, 20);
  EXPECT_NEAR(directions_pcg, directions_schur, 0.25 * directions_schur);
  EXPECT_EQ(pcg.summary["activations"]["fallbacks"], 0);
  // One CG solve per round of rows switched on: at most 3 rounds (ActivationSettings) for each
  // Newton direction.
  EXPECT_LE(pcg.summary["timing"]["switched_solves"].get<double>(),
            3 * pcg.summary["newton_iterations_total"].get<double>());
  EXPECT_GT(pcg.summary["timing"]["switched_solves"].get<double>(), 0);
  const double its_schur = schur.summary["newton_iterations_total"].get<double>();
  const double its_pcg = pcg.summary["newton_iterations_total"].get<double>();
  EXPECT_NEAR(its_pcg, its_schur, 0.05 * its_schur);
  EXPECT_LE(pcg.summary["max_density_error"].get<double>(), 1e-4);
}

// `linear = "auto"` takes pcg from the measured crossover of each dimension
// (solvers/ip/ip_solver.cpp): 12 000 fluid particles in 2D and in 3D. One short step from rest
// on each side of each threshold.
TEST(RunLinearSolve, AutoTakesPcgFromEachDimensionsCrossover) {
  testing_support::TempFolder folder;
  auto run = [&](const std::string& scene, double spacing) {
    RunOptions options;
    options.scene_path = scene;
    options.solver = "ip";
    options.out_dir = (folder.path() / std::to_string(spacing)).string();
    options.dt = 0.0002;
    options.end_time = 0.0002;
    options.threads = 1;
    options.quiet = true;
    options.write_frames = false;
    options.overrides = {"particle_spacing=" + std::to_string(spacing), "output_interval=0.0002"};
    const RunOutcome outcome = run_scene(options);
    EXPECT_EQ(outcome.exit_code, exit_ok) << outcome.summary["message"];
    return outcome.summary;
  };
  const nlohmann::json below = run("scenes/dam_break_2d.json", 7.5e-4);
  const nlohmann::json above = run("scenes/dam_break_2d.json", 7.2e-4);
  const nlohmann::json below_3d = run("scenes/dam_break_3d.json", 3.3e-3);
  const nlohmann::json above_3d = run("scenes/dam_break_3d.json", 3.0e-3);
  ASSERT_LT(below["particles"].get<long>(), 12000);
  ASSERT_GE(above["particles"].get<long>(), 12000);
  ASSERT_LT(below_3d["particles"].get<long>(), 12000);
  ASSERT_GE(above_3d["particles"].get<long>(), 12000);
  EXPECT_EQ(below["ip"]["linear"], "schur");
  EXPECT_EQ(above["ip"]["linear"], "pcg");
  EXPECT_EQ(below_3d["ip"]["linear"], "schur");
  EXPECT_EQ(above_3d["ip"]["linear"], "pcg");
  // The pcg path's preconditioner drop is the dimension's (solvers/ip/ip_solver.cpp).
  EXPECT_EQ(above["ip"]["pcg_preconditioner_drop"], 0.01);
  EXPECT_EQ(above_3d["ip"]["pcg_preconditioner_drop"], 0.1);
}

}  // namespace
}  // namespace ipsph
