// Tests of app/compare: the sweep a scene and options produce, the VTU reader, the position RMS
// against a reference run, the CSV / Markdown writers and a small end-to-end compare.

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "app/compare.hpp"
#include "app/compare_progress.hpp"
#include "app/output.hpp"
#include "app/vtu.hpp"
#include "tests/test_support.hpp"
#include "scenes/scene_parser.hpp"
#include "solvers/solver.hpp"

namespace ipsph {
namespace {

namespace fs = std::filesystem;

using testing_support::read_text;
using testing_support::TempFolder;

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::stringstream in(text);
  std::string line;
  while (std::getline(in, line)) lines.push_back(line);
  return lines;
}

/// A 2D dam break's sweep inputs, as sweep_inputs gives them for dam_break_2d.json at 10
/// particles across (c = 31.6 m/s, v_max = sqrt(2 g 2a) = 1.50 m/s, r_s = 0.01143 m).
SweepInputs dam_break_inputs() {
  SweepInputs in;
  in.dimension = 2;
  in.particles = 200;
  in.spacing = 0.005715;
  in.support_radius = 0.01143;
  in.rest_density = 1000;
  in.bulk_modulus = 1e6;
  in.sound_speed = std::sqrt(1e6 / 1000);
  in.max_speed = std::sqrt(2 * 9.81 * 0.1143);
  in.wcsph_cfl = 0.4;
  in.wcsph_cfl_dt = 0.4 * in.support_radius / (in.sound_speed + in.max_speed);
  in.output_interval = 0.01;
  in.end_time = 0.2;
  in.density_tolerance = 1e-3;
  return in;
}

int count_solver(const std::vector<PlannedRun>& plan, const std::string& solver) {
  int n = 0;
  for (const PlannedRun& r : plan) n += r.solver == solver;
  return n;
}

bool has_override(const PlannedRun& r, const std::string& text) {
  for (const std::string& o : r.overrides)
    if (o == text) return true;
  return false;
}

// --- the sweep ---------------------------------------------------------------------------

TEST(CompareSweep, DefaultIpStepsGoFromTheCflStepToTheOutputInterval) {
  const std::vector<double> steps = default_ip_steps(1.3786e-4, 0.01);
  ASSERT_EQ(steps.size(), 5u);
  EXPECT_DOUBLE_EQ(steps.front(), 1.38e-4);  // rounded to 3 digits
  EXPECT_DOUBLE_EQ(steps.back(), 0.01);
  for (std::size_t k = 1; k < steps.size(); ++k) {
    EXPECT_GE(steps[k] / steps[k - 1], 2.0);
    EXPECT_LE(steps[k] / steps[k - 1], 3.0);
  }
}

TEST(CompareSweep, DefaultIpStepsAtRealStiffnessArePowersOfThreeBelowTheInterval) {
  // Real water: c = 1483 m/s, the CFL step is some 3e-6 s, 3000 times below the interval.
  const std::vector<double> steps = default_ip_steps(3.1e-6, 0.01);
  const std::vector<double> expected = {1.23e-4, 3.7e-4, 1.11e-3, 3.33e-3, 0.01};
  ASSERT_EQ(steps.size(), expected.size());
  for (std::size_t k = 0; k < steps.size(); ++k) EXPECT_DOUBLE_EQ(steps[k], expected[k]) << k;
}

TEST(CompareSweep, DefaultIpStepsOnANarrowSpan) {
  EXPECT_EQ(default_ip_steps(0.004, 0.01), (std::vector<double>{0.004, 0.01}));  // span 2.5
  EXPECT_EQ(default_ip_steps(0.001, 0.01).size(), 4u);                   // span 10: factor 2.15
  EXPECT_EQ(default_ip_steps(0.02, 0.01), (std::vector<double>{0.01}));  // CFL step above
}

TEST(CompareSweep, DefaultPlanSweepsBothSolversOverTheirKnobs) {
  const SweepInputs in = dam_break_inputs();
  CompareOptions options;
  const std::vector<PlannedRun> plan = plan_compare(in, options);
  // IP: 5 steps at tolerance 1e-3, 2 at 1e-2; WCSPH: 3 CFL factors at 2 stiffnesses.
  ASSERT_EQ(plan.size(), 13u);
  EXPECT_EQ(count_solver(plan, "ip"), 7);
  EXPECT_EQ(count_solver(plan, "wcsph"), 6);

  std::set<std::string> names;
  for (const PlannedRun& r : plan) EXPECT_TRUE(names.insert(r.name).second) << r.name;

  // The reference is the finest IP run at the first tolerance, run first.
  EXPECT_TRUE(plan[0].reference);
  EXPECT_EQ(plan[0].solver, "ip");
  EXPECT_DOUBLE_EQ(plan[0].dt, 1.38e-4);
  EXPECT_DOUBLE_EQ(plan[0].density_tolerance, 1e-3);
  int references = 0;
  for (const PlannedRun& r : plan) references += r.reference;
  EXPECT_EQ(references, 1);

  // The loose tolerance at the middle step and the next larger one.
  const std::vector<double> steps = default_ip_steps(in.wcsph_cfl_dt, in.output_interval);
  EXPECT_DOUBLE_EQ(plan[5].density_tolerance, 1e-2);
  EXPECT_DOUBLE_EQ(plan[5].dt, steps[2]);
  EXPECT_DOUBLE_EQ(plan[6].dt, steps[3]);
  EXPECT_TRUE(has_override(plan[5], "solvers.ip.density_tolerance=0.01"));
  for (int k = 0; k < 7; ++k) {
    EXPECT_EQ(plan[k].stiffness, "scene");
    EXPECT_DOUBLE_EQ(plan[k].bulk_modulus, 1e6);
  }

  // WCSPH at the scene's stiffness (sound_speed 0: c from kappa), then at c = 10 v_max.
  const double cfls[] = {0.1, 0.2, 0.4};
  for (int k = 0; k < 3; ++k) {
    const PlannedRun& scene = plan[7 + k];
    EXPECT_EQ(scene.solver, "wcsph");
    EXPECT_EQ(scene.stiffness, "scene");
    EXPECT_DOUBLE_EQ(scene.cfl, cfls[k]);
    EXPECT_DOUBLE_EQ(scene.bulk_modulus, 1e6);
    EXPECT_TRUE(has_override(scene, "solvers.wcsph.sound_speed=0"));
    const PlannedRun& artificial = plan[10 + k];
    EXPECT_EQ(artificial.stiffness, "10 v_max");
    EXPECT_NEAR(artificial.sound_speed, 10 * in.max_speed, 1e-12);
    EXPECT_NEAR(artificial.bulk_modulus, 1000 * std::pow(10 * in.max_speed, 2), 1e-6);
    EXPECT_NE(artificial.series, scene.series);
  }
}

TEST(CompareSweep, ExplicitKnobsAndAnExtraReferenceRun) {
  CompareOptions options;
  options.dts = {0.004, 0.001, 0.05, 0.001};  // unsorted, a duplicate, one above the interval
  options.cfls = {0.3};
  options.tolerances = {1e-4};
  options.reference_dt = 2.5e-4;
  const std::vector<PlannedRun> plan = plan_compare(dam_break_inputs(), options);
  ASSERT_EQ(plan.size(), 1u + 3u + 2u);
  EXPECT_TRUE(plan[0].reference);
  EXPECT_DOUBLE_EQ(plan[0].dt, 2.5e-4);
  EXPECT_DOUBLE_EQ(plan[0].density_tolerance, 1e-4);
  EXPECT_DOUBLE_EQ(plan[1].dt, 0.001);
  EXPECT_DOUBLE_EQ(plan[2].dt, 0.004);
  EXPECT_DOUBLE_EQ(plan[3].dt, 0.01);  // capped at the output interval
  for (int k = 1; k < 4; ++k) EXPECT_FALSE(plan[k].reference);
  EXPECT_DOUBLE_EQ(plan[4].cfl, 0.3);
}

TEST(CompareSweep, WcsphOnlyStillRunsTheIpReference) {
  CompareOptions options;
  options.solvers = {"wcsph"};
  const std::vector<PlannedRun> plan = plan_compare(dam_break_inputs(), options);
  ASSERT_EQ(plan.size(), 7u);
  EXPECT_EQ(plan[0].solver, "ip");
  EXPECT_TRUE(plan[0].reference);
  EXPECT_DOUBLE_EQ(plan[0].dt, 1.38e-4);
  EXPECT_EQ(count_solver(plan, "wcsph"), 6);
}

TEST(CompareSweep, ArtificialStiffnessEqualToTheScenesIsNotRunTwice) {
  // The elliptical drop: c = 1000 m/s is already 10 times its largest speed, 100 m/s.
  SweepInputs in = dam_break_inputs();
  in.bulk_modulus = 1e9;
  in.sound_speed = 1000;
  in.max_speed = 100;
  CompareOptions options;
  options.solvers = {"wcsph"};
  EXPECT_EQ(count_solver(plan_compare(in, options), "wcsph"), 3);
  in.max_speed = 0;  // nothing moves: no artificial sound speed to derive
  EXPECT_EQ(count_solver(plan_compare(in, options), "wcsph"), 3);
}

TEST(CompareSweep, RejectsUnknownSolversAndNonPositiveKnobs) {
  const SweepInputs in = dam_break_inputs();
  CompareOptions options;
  options.solvers = {"ip", "sph"};
  EXPECT_THROW(plan_compare(in, options), std::invalid_argument);
  options = CompareOptions{};
  options.solvers = {};
  EXPECT_THROW(plan_compare(in, options), std::invalid_argument);
  options = CompareOptions{};
  options.dts = {0.001, 0};
  EXPECT_THROW(plan_compare(in, options), std::invalid_argument);
  options = CompareOptions{};
  options.cfls = {-0.1};
  EXPECT_THROW(plan_compare(in, options), std::invalid_argument);
  options = CompareOptions{};
  options.tolerances = {0};
  EXPECT_THROW(plan_compare(in, options), std::invalid_argument);
}

/// A 2D box of 10 x 10 particles (spacing 0.01 m) at rest in a tank under gravity.
std::string tiny_tank_scene(double end_time) {
  return R"({
  "name": "tiny_tank",
  "dimension": 2,
  "particle_spacing": 0.01,
  "gravity": [0, -9.81],
  "end_time": )" +
         std::to_string(end_time) + R"(,
  "output_interval": 0.01,
  "fluid": {"rest_density": 1000, "bulk_modulus": 1.0e6},
  "blocks": [{"shape": "box", "min": [0, 0], "max": [0.1, 0.1]}],
  "colliders": [{"type": "box", "min": [0, 0], "max": [0.1, 0.15]}],
  "solvers": {"wcsph": {"cfl": 0.4, "artificial_viscosity": 0.1}, "ip": {"dt": 0.01}},
  "validation": {"type": "hydrostatic"}
})";
}

TEST(CompareSweep, SweepInputsOfATank) {
  TempFolder folder;
  const fs::path scene_file = folder.path() / "tank.json";
  std::ofstream(scene_file) << tiny_tank_scene(0.02);
  const SweepInputs in = sweep_inputs(load_scene(scene_file.string()));
  EXPECT_EQ(in.particles, 100);
  EXPECT_DOUBLE_EQ(in.spacing, 0.01);
  EXPECT_DOUBLE_EQ(in.support_radius, 0.02);
  EXPECT_NEAR(in.sound_speed, std::sqrt(1e6 / 1000), 1e-12);
  // Free fall over the fluid's height: the lattice spans 0.09 m, plus one spacing.
  EXPECT_NEAR(in.max_speed, std::sqrt(2 * 9.81 * 0.1), 1e-12);
  EXPECT_NEAR(in.wcsph_cfl_dt, 0.4 * 0.02 / (in.sound_speed + in.max_speed), 1e-15);
  EXPECT_DOUBLE_EQ(in.output_interval, 0.01);
  EXPECT_DOUBLE_EQ(in.end_time, 0.02);
  EXPECT_DOUBLE_EQ(in.density_tolerance, 1e-3);
}

// --- frames and the reference error ------------------------------------------------------

ParticleFrame frame(double time, std::vector<int> id, std::vector<double> position) {
  ParticleFrame f;
  f.time = time;
  f.id = std::move(id);
  f.position = std::move(position);
  return f;
}

TEST(ComparePositionRms, HandComputedCaseMatchesParticlesById) {
  // Three particles; the other frame lists them in another order. Particle 0 moved by
  // (3, 4, 0) (|d|^2 = 25), particle 1 not at all, particle 2 by (0, 0, 1) (|d|^2 = 1).
  const ParticleFrame a = frame(0.1, {0, 1, 2}, {0, 0, 0, 1, 0, 0, 2, 0, 0});
  const ParticleFrame b = frame(0.1, {2, 0, 1}, {2, 0, 1, 3, 4, 0, 1, 0, 0});
  EXPECT_NEAR(position_rms(a, b), std::sqrt(26.0 / 3.0), 1e-14);
  EXPECT_NEAR(position_rms(b, a), std::sqrt(26.0 / 3.0), 1e-14);
  EXPECT_EQ(position_rms(a, a), 0.0);
}

TEST(ComparePositionRms, DifferentParticlesAreAnError) {
  const ParticleFrame a = frame(0, {0, 1}, {0, 0, 0, 1, 0, 0});
  EXPECT_THROW(position_rms(a, frame(0, {0}, {0, 0, 0})), std::invalid_argument);
  EXPECT_THROW(position_rms(a, frame(0, {0, 7}, {0, 0, 0, 1, 0, 0})), std::invalid_argument);
}

TEST(CompareReferenceError, OverFramesMatchedByTimeAndAtTheEnd) {
  // Two particles. Reference and run agree at t = 0; at t = 0.1 particle 1 is 0.3 off
  // (rms^2 = 0.09 / 2), at t = 0.2 both are 0.4 off (rms^2 = 0.16).
  const std::vector<ParticleFrame> reference = {frame(0.0, {0, 1}, {0, 0, 0, 1, 0, 0}),
                                                frame(0.1, {0, 1}, {0, 0, 0, 1, 0, 0}),
                                                frame(0.2, {0, 1}, {0, 0, 0, 1, 0, 0})};
  const std::vector<ParticleFrame> run = {frame(0.0, {1, 0}, {1, 0, 0, 0, 0, 0}),
                                          frame(0.1 + 1e-12, {1, 0}, {1.3, 0, 0, 0, 0, 0}),
                                          frame(0.2, {1, 0}, {1, 0.4, 0, 0, 0.4, 0})};
  const ReferenceError e = reference_error(run, reference, 0.2, 1e-8);
  EXPECT_EQ(e.frames_used, 2);  // t = 0 left out
  EXPECT_NEAR(e.frames, std::sqrt((0.045 + 0.16) / 2), 1e-14);
  EXPECT_NEAR(e.end, 0.4, 1e-14);

  // A reference that stopped early (over budget): no end-time error, the frames it has.
  const std::vector<ParticleFrame> early(reference.begin(), reference.begin() + 2);
  const ReferenceError partial = reference_error(run, early, 0.2, 1e-8);
  EXPECT_TRUE(std::isnan(partial.end));
  EXPECT_EQ(partial.frames_used, 1);
  EXPECT_NEAR(partial.frames, std::sqrt(0.045), 1e-14);
}

TEST(CompareVtu, Base64DecodesWhatOutputEncodes) {
  const unsigned char bytes[] = {0, 1, 2, 250, 251, 252, 253};
  for (std::size_t n = 0; n <= sizeof bytes; ++n) {
    const std::vector<unsigned char> decoded = base64_decode(base64_encode(bytes, n));
    EXPECT_EQ(decoded, std::vector<unsigned char>(bytes, bytes + n)) << n;
  }
  EXPECT_THROW(base64_decode("AB*C"), std::runtime_error);
}

TEST(CompareVtu, ReadsTheFramesOutputWrites) {
  Points<2> x(2, 3), v(2, 3);
  x << 0.1, -0.25, 3.5, 1e-7, 2.0, 1.0 / 3.0;
  v.setOnes();
  const std::vector<int> id = {7, 3, 5};
  const std::vector<double> rho = {1000, 1001, 999}, p = {0, 1, 2};
  const ParticleFrame f = parse_vtu_frame(vtu_document<2>(x, v, id, rho, p, 0.125));
  EXPECT_EQ(f.time, 0.125);
  EXPECT_EQ(f.id, id);
  ASSERT_EQ(f.position.size(), 9u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(f.position[3 * i], x(0, i));
    EXPECT_EQ(f.position[3 * i + 1], x(1, i));
    EXPECT_EQ(f.position[3 * i + 2], 0.0);
  }
  EXPECT_THROW(parse_vtu_frame("<VTKFile type=\"UnstructuredGrid\"></VTKFile>", "x.vtu"),
               std::runtime_error);

  // A series read back through particles.pvd, in time order.
  TempFolder folder;
  FrameSeries series(folder.path());
  series.write_frame<2>(0.0, x, v, id, rho, p);
  x(0, 0) += 1;
  series.write_frame<2>(0.01, x, v, id, rho, p);
  const std::vector<ParticleFrame> frames = read_frame_series(folder.path());
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(frames[1].time, 0.01);
  EXPECT_NEAR(position_rms(frames[0], frames[1]), std::sqrt(1.0 / 3.0), 1e-14);
  EXPECT_TRUE(read_frame_series(folder.path() / "none").empty());
}

// --- the CSV and Markdown writers --------------------------------------------------------

CompareResult result(const std::string& name, const std::string& solver, const std::string& status,
                     double wall, double front_error, bool reference, double reference_rms) {
  CompareResult r;
  r.run.name = name;
  r.run.solver = solver;
  r.run.registry_solver = solver;
  r.run.series = solver == "ip" ? "ip, tol 0.001" : "wcsph, scene stiffness (c = 31.6 m/s)";
  r.run.stiffness = "scene";
  r.run.dt = solver == "ip" ? 0.002 : 0;
  r.run.cfl = solver == "ip" ? std::nan("") : 0.4;
  r.run.density_tolerance = solver == "ip" ? 1e-3 : std::nan("");
  r.run.bulk_modulus = 1e6;
  r.run.sound_speed = 31.6;
  r.run.reference = reference;
  r.summary = {{"status", status},
               {"wall_time_s", wall},
               {"steps", 100},
               {"simulated_time", 0.2},
               {"max_density_error", 0.01},
               {"mean_density_error", 1e-4},
               {"penetrations", 0},
               {"message", status == "ok" ? "" : "stopped, early"},
               {"metrics", {{"front_rms_error", front_error}, {"front_points", 15}}}};
  if (solver == "ip") r.summary["newton_iterations_total"] = 300;
  r.reference.end = reference_rms;
  r.reference.frames = reference_rms / 2;
  r.reference.frames_used = 20;
  return r;
}

TEST(CompareTables, CsvHasOneRowPerRunAndEveryColumn) {
  const std::vector<CompareResult> results = {
      result("ip_a", "ip", "ok", 2.0, 0.10, true, 0.0),
      result("ip_b", "ip", "ok", 1.0, 0.05, false, 0.002),
      result("wcsph_a", "wcsph", "over_budget", 9.0, 0.01, false, 0.001)};
  const CompareTable table = make_compare_table(results, 0.01);
  const std::string csv = compare_csv(table);
  const std::vector<std::string> lines = lines_of(csv);
  ASSERT_EQ(lines.size(), 4u);
  for (const char* column :
       {"solver", "dt", "bulk_modulus", "cfl", "density_tolerance", "wall_time_s", "steps",
        "newton_iterations_total", "front_rms_error", "front_points", "max_density_error",
        "mean_density_error", "penetrations", "status", "reference_position_rms",
        "reference_position_rms_per_spacing", "reference_position_rms_frames", "message"})
    EXPECT_GE(table.column(column), 0) << column;
  EXPECT_EQ(lines[0].rfind("name,solver,series,", 0), 0u) << lines[0];
  EXPECT_NE(lines[1].find(",\"ip, tol 0.001\","), std::string::npos) << lines[1];  // quoted
  EXPECT_NE(lines[2].find(",0.002,0.2,0.001,0.1,20,"), std::string::npos)
      << lines[2];  // rms, per s
  EXPECT_NE(lines[3].find(",over_budget,"), std::string::npos);
  EXPECT_NE(lines[3].find("\"stopped, early\""), std::string::npos);
  // A run that did not finish has no reference error; WCSPH has no Newton iterations.
  const auto& wcsph = table.rows[2];
  EXPECT_EQ(wcsph[table.column("reference_position_rms")].kind, CompareCell::empty);
  EXPECT_EQ(wcsph[table.column("newton_iterations_total")].kind, CompareCell::empty);
  EXPECT_EQ(table.rows[1][table.column("newton_iterations_total")].number_value, 300);
}

TEST(CompareTables, MarkdownMarksTheBestOfEachSolver) {
  const std::vector<CompareResult> results = {
      result("ip_ref", "ip", "ok", 5.0, 0.2, true, 0.0),
      result("ip_fine", "ip", "ok", 2.0, 0.0123, false, 0.004),
      result("ip_coarse", "ip", "ok", 1.0, 0.0456, false, 0.006),
      result("wcsph_fast", "wcsph", "ok", 0.5, 0.0789, false, 0.009),
      result("wcsph_slow", "wcsph", "ok", 0.9, 0.0987, false, 0.008),
      result("wcsph_stopped", "wcsph", "over_budget", 9.0, 0.001, false, 0.0001)};
  const CompareTable table = make_compare_table(results, 0.01);
  const auto best = best_cells(table);
  const int front = table.column("front_rms_error"), rms = table.column("reference_position_rms");
  EXPECT_TRUE(best[1][front]);   // ip's lowest front error
  EXPECT_TRUE(best[3][front]);   // wcsph's, among its finished runs
  EXPECT_FALSE(best[5][front]);  // over budget: lower, but not a result to mark
  EXPECT_TRUE(best[1][rms]);     // the reference's own zero does not count
  EXPECT_FALSE(best[0][rms]);
  EXPECT_TRUE(best[4][rms]);
  EXPECT_FALSE(best[1][table.column("wall_time_s")]);  // not an error column

  const std::string md = markdown_table(table);
  const std::vector<std::string> lines = lines_of(md);
  ASSERT_EQ(lines.size(), 2u + results.size());
  EXPECT_NE(lines[3].find("| **0.0123** |"), std::string::npos) << lines[3];
  EXPECT_NE(lines[5].find("| **0.0789** |"), std::string::npos) << lines[5];
  EXPECT_NE(lines[7].find("| over budget |"), std::string::npos) << lines[7];
  EXPECT_EQ(lines[7].find("**"), std::string::npos) << lines[7];
  EXPECT_EQ(md.find("stopped, early"), std::string::npos);  // messages are notes, not cells
  EXPECT_NE(text_table(table).find("0.0123*"), std::string::npos);
}

// --- end to end --------------------------------------------------------------------------

bool python_has_matplotlib() {
  return std::system("/usr/bin/python3 -c 'import matplotlib' > /dev/null 2>&1") == 0;
}

/// Options of a compare of the tiny tank, written into `folder` (out: folder/out, one thread,
/// quiet).
CompareOptions tiny_tank_options(const TempFolder& folder, double end_time) {
  const fs::path scene_file = folder.path() / "tank.json";
  std::ofstream(scene_file) << tiny_tank_scene(end_time);
  CompareOptions options;
  options.scene_path = scene_file.string();
  options.out_dir = (folder.path() / "out").string();
  options.threads = 1;
  options.quiet = true;
  return options;
}

TEST(CompareEndToEnd, TinyTankWritesEveryFileWithConsistentNumbers) {
  TempFolder folder;
  CompareOptions options = tiny_tank_options(folder, 0.02);
  options.dts = {0.005, 0.01};
  options.cfls = {0.2, 0.4};
  options.budget = 60;
  std::vector<CompareResult> results;
  ASSERT_EQ(run_compare(options, &results), 0);
  // IP: 2 steps + the loose tolerance at the larger; WCSPH: 2 CFL factors x 2 stiffnesses.
  ASSERT_EQ(results.size(), 7u);

  const fs::path out = options.out_dir;
  ASSERT_TRUE(fs::exists(out / "compare.csv"));
  ASSERT_TRUE(fs::exists(out / "compare.md"));
  if (python_has_matplotlib()) {
    EXPECT_TRUE(fs::exists(out / "compare.png"));
  }
  const std::vector<std::string> lines = lines_of(read_text(out / "compare.csv"));
  ASSERT_EQ(lines.size(), 1 + results.size());
  const std::string md = read_text(out / "compare.md");
  EXPECT_NE(md.find("# Work-precision comparison: tiny_tank"), std::string::npos);
  EXPECT_NE(md.find("](compare.png)"), std::string::npos);

  for (const CompareResult& r : results) {
    const fs::path run = out / "runs" / r.run.name;
    EXPECT_TRUE(fs::exists(run / "summary.json")) << r.run.name;
    EXPECT_TRUE(fs::exists(run / "steps.csv")) << r.run.name;
    EXPECT_TRUE(fs::exists(run / "particles.pvd")) << r.run.name;
    const std::string status = r.summary.value("status", std::string());
    EXPECT_EQ(status, "ok") << r.run.name << ": " << r.summary.value("message", std::string());
    EXPECT_NE(md.find("| " + r.run.name + " |"), std::string::npos) << r.run.name;
    EXPECT_EQ(r.reference.frames_used, 2) << r.run.name;  // t = 0.01 and 0.02
    EXPECT_TRUE(std::isfinite(r.reference.end)) << r.run.name;
    const nlohmann::json summary = nlohmann::json::parse(read_text(run / "summary.json"));
    EXPECT_EQ(summary["solver"], r.run.solver);
    EXPECT_EQ(summary["threads"], 1);
    EXPECT_EQ(summary["wall_time_s"], r.summary["wall_time_s"]);
  }
  EXPECT_TRUE(results[0].run.reference);
  EXPECT_EQ(results[0].reference.end, 0.0);
  EXPECT_EQ(results[0].summary["ip"]["dt"], 0.005);
  EXPECT_EQ(results[2].summary["ip"]["density_tolerance"], 0.01);
  EXPECT_DOUBLE_EQ(results[3].summary["wcsph"]["cfl_factor"].get<double>(), 0.2);
  EXPECT_NEAR(results[5].summary["wcsph"]["sound_speed"].get<double>(),
              10 * std::sqrt(2 * 9.81 * 0.1), 1e-9);

  // Each CSV row: its name and status, and the summary's step count.
  const CompareTable table = make_compare_table(results, 0.01);
  for (std::size_t k = 0; k < results.size(); ++k) {
    EXPECT_EQ(lines[k + 1].rfind(results[k].run.name + ",", 0), 0u) << lines[k + 1];
    EXPECT_NE(lines[k + 1].find(",ok,"), std::string::npos) << lines[k + 1];
    EXPECT_EQ(table.rows[k][table.column("steps")].number_value,
              results[k].summary["steps"].get<double>());
  }
}

TEST(CompareEndToEnd, RunsOverBudgetAreReportedNotRun) {
  TempFolder folder;
  const fs::path scene_file = folder.path() / "tank.json";
  std::ofstream(scene_file) << tiny_tank_scene(0.5);
  CompareOptions options;
  options.scene_path = scene_file.string();
  options.out_dir = (folder.path() / "out").string();
  options.solvers = {"wcsph"};
  options.cfls = {0.4};
  options.threads = 1;
  options.quiet = true;
  options.plot = false;
  options.budget = 1e-9;  // every run stops after its first step
  std::vector<CompareResult> results;
  ASSERT_EQ(run_compare(options, &results), 0);
  ASSERT_EQ(results.size(), 3u);  // the IP reference and WCSPH at two stiffnesses
  for (const CompareResult& r : results)
    EXPECT_EQ(r.summary["status"], "over_budget") << r.run.name;
  const std::string md = read_text(fs::path(options.out_dir) / "compare.md");
  EXPECT_NE(md.find("| over budget |"), std::string::npos);
  EXPECT_NE(md.find("Runs that did not finish"), std::string::npos);
  EXPECT_FALSE(fs::exists(fs::path(options.out_dir) / "compare.png"));
  EXPECT_EQ(lines_of(read_text(fs::path(options.out_dir) / "compare.csv")).size(), 4u);
}

TEST(CompareEndToEnd, BadInputThrowsBeforeAnyRun) {
  TempFolder folder;
  CompareOptions options;
  options.scene_path = (folder.path() / "missing.json").string();
  options.out_dir = (folder.path() / "out").string();
  EXPECT_THROW(run_compare(options), SceneError);
  EXPECT_FALSE(fs::exists(options.out_dir));
  const fs::path scene_file = folder.path() / "tank.json";
  std::ofstream(scene_file) << tiny_tank_scene(0.02);
  options.scene_path = scene_file.string();
  options.solvers = {"sph"};
  EXPECT_THROW(run_compare(options), std::invalid_argument);
  EXPECT_FALSE(fs::exists(options.out_dir));
}

// --- resolutions -------------------------------------------------------------------------

ResolutionLevel level(const std::string& tag, double across, double spacing) {
  ResolutionLevel l;
  l.tag = tag;
  l.label = "n = " + tag.substr(1);
  l.particles_across = across;
  l.overrides = {"particle_spacing=" + std::to_string(spacing)};
  l.inputs = dam_break_inputs();
  l.inputs.spacing = spacing;
  l.inputs.support_radius = 2 * spacing;
  l.inputs.wcsph_cfl_dt =
      0.4 * l.inputs.support_radius / (l.inputs.sound_speed + l.inputs.max_speed);
  return l;
}

TEST(CompareResolutions, EachLevelRunsTheWholeSweepWithItsOwnReference) {
  CompareOptions options;
  options.dts = {0.001, 0.004};
  options.cfls = {0.4};
  const std::vector<ResolutionLevel> levels = {level("n10", 10, 0.005715),
                                               level("n20", 20, 0.0028575)};
  const std::vector<PlannedRun> plan = plan_compare(levels, options);
  // Per level: IP at 2 steps + the loose tolerance at the larger one, WCSPH at 2 stiffnesses.
  ASSERT_EQ(plan.size(), 2u * 5u);
  std::set<std::string> names;
  int references = 0;
  for (std::size_t k = 0; k < plan.size(); ++k) {
    const PlannedRun& r = plan[k];
    const bool coarse = k < 5;
    EXPECT_TRUE(names.insert(r.name).second) << r.name;
    EXPECT_EQ(r.name.rfind(coarse ? "n10_" : "n20_", 0), 0u) << r.name;
    EXPECT_EQ(r.resolution, coarse ? "n10" : "n20");
    EXPECT_EQ(r.particles_across, coarse ? 10 : 20);
    EXPECT_DOUBLE_EQ(r.spacing, coarse ? 0.005715 : 0.0028575);
    EXPECT_NE(r.series.find(coarse ? ", n = 10" : ", n = 20"), std::string::npos) << r.series;
    // The spacing first, so the run's own knobs come after it.
    ASSERT_FALSE(r.overrides.empty());
    EXPECT_EQ(r.overrides.front(), levels[coarse ? 0 : 1].overrides.front());
    EXPECT_GT(r.work, 0);
    references += r.reference;
  }
  EXPECT_EQ(references, 2);
  EXPECT_TRUE(plan[0].reference);
  EXPECT_TRUE(plan[5].reference);
  EXPECT_EQ(plan[5].name, "n20_ip_h0.001_tol0.001");
}

TEST(CompareResolutions, LevelsFromTheSceneCoarseFirst) {
  TempFolder folder;
  const fs::path scene_file = folder.path() / "tank.json";
  std::ofstream(scene_file) << tiny_tank_scene(0.02);
  CompareOptions options;
  options.scene_path = scene_file.string();
  // No list: the scene's own spacing, no tag, 10 particles across the 0.1 m tank.
  std::vector<ResolutionLevel> levels = resolution_levels(options);
  ASSERT_EQ(levels.size(), 1u);
  EXPECT_EQ(levels[0].tag, "");
  EXPECT_TRUE(levels[0].overrides.empty());
  EXPECT_NEAR(levels[0].particles_across, 10, 1e-12);
  EXPECT_EQ(levels[0].inputs.particles, 100);

  options.resolutions = {10, 5};
  levels = resolution_levels(options);
  ASSERT_EQ(levels.size(), 2u);
  EXPECT_EQ(levels[0].tag, "n5");
  EXPECT_EQ(levels[0].inputs.particles, 25);
  EXPECT_DOUBLE_EQ(levels[0].inputs.spacing, 0.02);
  EXPECT_EQ(levels[0].overrides, (std::vector<std::string>{"particle_spacing=0.02"}));
  EXPECT_EQ(levels[1].tag, "n10");
  EXPECT_EQ(levels[1].inputs.particles, 100);

  options.resolutions.clear();
  options.spacings = {0.01, 0.02};
  levels = resolution_levels(options);
  ASSERT_EQ(levels.size(), 2u);
  EXPECT_EQ(levels[0].tag, "s0.02");
  EXPECT_EQ(levels[1].label, "s = 0.01 m");
  EXPECT_NEAR(levels[1].particles_across, 10, 1e-12);

  options.resolutions = {10};
  EXPECT_THROW(resolution_levels(options), std::invalid_argument);  // both lists
  options.spacings.clear();
  options.resolutions = {0};
  EXPECT_THROW(resolution_levels(options), std::invalid_argument);
  options.resolutions = {0.5};  // s = 0.2 m: wider than the 0.1 m block
  EXPECT_THROW(resolution_levels(options), SceneError);
}

// --- solver variants ---------------------------------------------------------------------

bool in_registry(const std::string& name) {
  const std::vector<std::string> names = solver_names();
  return std::find(names.begin(), names.end(), name) != names.end();
}

TEST(CompareSolvers, VariantsMapToARegistrySolverAndOverrides) {
  const SolverVariant lbfgs = solver_variant("ip-lbfgs");
  EXPECT_EQ(lbfgs.registry_name, "ip");
  EXPECT_EQ(lbfgs.overrides, (std::vector<std::string>{"solvers.ip.minimizer=lbfgs"}));
  EXPECT_EQ(lbfgs.sweep, SweepKind::ip);
  EXPECT_EQ(solver_variant("ip-linearized").overrides,
            (std::vector<std::string>{"solvers.ip.bulk_model=linearized"}));
  EXPECT_EQ(solver_variant("wcsph").sweep, SweepKind::wcsph);
  EXPECT_TRUE(solver_variant("ip").overrides.empty());
  EXPECT_THROW(solver_variant("sph"), std::invalid_argument);
  // Every variant's solver and every registry solver is known; a variant whose solver this
  // build lacks is a clear error.
  for (const SolverVariant& v : solver_variants()) {
    if (in_registry(v.registry_name)) {
      EXPECT_NE(known_compare_solvers().find(v.name), std::string::npos) << v.name;
    } else {
      try {
        solver_variant(v.name);
        ADD_FAILURE() << v.name;
      } catch (const std::invalid_argument& e) {
        EXPECT_NE(std::string(e.what()).find("this build does not have"), std::string::npos);
      }
    }
  }
  for (const std::string& name : solver_names())
    EXPECT_EQ(solver_variant(name).registry_name, name);
}

TEST(CompareSolvers, AnIpVariantHasItsOwnRunsAndThePlainIpIsTheReference) {
  CompareOptions options;
  options.solvers = {"ip-lbfgs"};
  options.dts = {0.001, 0.004};
  options.tolerances = {1e-3};
  const std::vector<PlannedRun> plan = plan_compare(dam_break_inputs(), options);
  ASSERT_EQ(plan.size(), 3u);  // the extra plain IP reference, then the variant's two steps
  EXPECT_EQ(plan[0].solver, "ip");
  EXPECT_TRUE(plan[0].reference);
  for (int k = 1; k < 3; ++k) {
    EXPECT_EQ(plan[k].solver, "ip-lbfgs");
    EXPECT_EQ(plan[k].registry_solver, "ip");
    EXPECT_EQ(plan[k].name.rfind("ip-lbfgs_h", 0), 0u) << plan[k].name;
    EXPECT_EQ(plan[k].series, "ip-lbfgs, tol 0.001");
    EXPECT_TRUE(has_override(plan[k], "solvers.ip.minimizer=lbfgs"));
    EXPECT_TRUE(has_override(plan[k], "solvers.ip.density_tolerance=0.001"));
  }
  options.solvers = {"ip", "ip-lbfgs", "ip"};  // each once
  EXPECT_EQ(plan_compare(dam_break_inputs(), options).size(), 4u);
}

TEST(CompareSolvers, DfsphSweepsItsCflFactorAndTolerance) {
  if (!in_registry("dfsph")) GTEST_SKIP() << "this build has no dfsph solver";
  CompareOptions options;
  options.solvers = {"dfsph"};
  options.cfls = {0.2, 0.4, 0.8};
  options.dfsph_tolerances = {1e-3, 1e-2};
  const std::vector<PlannedRun> plan = plan_compare(dam_break_inputs(), options);
  EXPECT_EQ(count_solver(plan, "dfsph"), 3 + 2);  // every factor, the loose tolerance at two
  for (const PlannedRun& r : plan)
    if (r.solver == "dfsph") {
      EXPECT_TRUE(std::isfinite(r.cfl)) << r.name;
    }
}

TEST(CompareSolvers, AVariantTheSceneFormatRejectsIsBadInputBeforeAnyRun) {
  TempFolder folder;
  const fs::path scene_file = folder.path() / "tank.json";
  std::ofstream(scene_file) << tiny_tank_scene(0.02);
  bool rejected = false;
  try {
    load_scene(scene_file.string(), solver_variant("ip-linearized").overrides);
  } catch (const SceneError&) {
    rejected = true;
  }
  if (!rejected) GTEST_SKIP() << "this build's scene format has solvers.ip.bulk_model";
  CompareOptions options;
  options.scene_path = scene_file.string();
  options.out_dir = (folder.path() / "out").string();
  options.solvers = {"ip", "ip-linearized"};
  options.quiet = true;
  try {
    run_compare(options);
    ADD_FAILURE() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("ip-linearized"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("bulk_model"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(options.out_dir));
}

// --- degraded runs, Pareto fronts, the headline ------------------------------------------

TEST(CompareTables, DegradedRunsStayInTheTablesMarked) {
  std::vector<CompareResult> results = {
      result("ip_ref", "ip", "ok", 5.0, 0.2, true, 0.0),
      result("ip_capped", "ip", "degraded", 1.0, 0.01, false, 0.003),
      result("ip_stopped", "ip", "over_budget", 9.0, 0.001, false, 0.001)};
  const CompareTable table = make_compare_table(results, 0.01);
  const int status = table.column("status"), front = table.column("front_rms_error");
  EXPECT_EQ(table.rows[1][status].value, "degraded");
  EXPECT_EQ(table.rows[1][table.column("reference_position_rms")].number_value, 0.003);
  EXPECT_EQ(table.rows[2][table.column("reference_position_rms")].kind, CompareCell::empty);
  EXPECT_TRUE(best_cells(table)[1][front]);
  EXPECT_EQ(pareto_front(table, "front_rms_error"), (std::vector<bool>{false, true, false}));
  EXPECT_NE(markdown_table(table).find("| degraded |"), std::string::npos);
  const std::string brief = short_table(table, "front_rms_error");
  EXPECT_NE(brief.find("| degraded |"), std::string::npos) << brief;
  EXPECT_NE(brief.find("◆"), std::string::npos) << brief;
}

/// A table of runs (solver, status, wall time, front error); the rest as result() sets it.
CompareTable runs_table(
    const std::vector<std::tuple<std::string, std::string, double, double>>& runs) {
  std::vector<CompareResult> results;
  int k = 0;
  for (const auto& [solver, status, wall, error] : runs)
    results.push_back(
        result(solver + "_" + std::to_string(k++), solver, status, wall, error, false, 0.001));
  return make_compare_table(results, 0.01);
}

TEST(CompareReport, ParetoFrontPerSolverOverAllItsRuns) {
  const CompareTable table = runs_table({{"ip", "ok", 1.0, 0.5},
                                         {"ip", "ok", 2.0, 0.3},
                                         {"ip", "ok", 3.0, 0.4},  // beaten by the 2 s run
                                         {"ip", "ok", 4.0, 0.1},
                                         {"ip", "ok", 4.0, 0.2},       // as slow, worse
                                         {"ip", "failed", 0.1, 0.01},  // not a result
                                         {"wcsph", "ok", 0.5, 0.9},    // alone on its front
                                         {"wcsph", "degraded", 0.7, 0.8},
                                         {"wcsph", "ok", 0.6, 0.95}});
  EXPECT_EQ(pareto_front(table, "front_rms_error"),
            (std::vector<bool>{true, true, false, true, false, false, true, true, false}));
  EXPECT_EQ(pareto_front(table, "no_such_column"), std::vector<bool>(9, false));
}

TEST(CompareReport, HeadlineNamesTheFastestSolverWithinTheTarget) {
  const CompareTable table = runs_table({{"ip", "ok", 4.0, 0.10},
                                         {"ip", "ok", 2.0, 0.14},
                                         {"wcsph", "ok", 1.0, 0.12},
                                         {"wcsph", "ok", 0.5, 0.30},
                                         {"ip-lbfgs", "ok", 9.0, 0.50}});
  ErrorTarget target{"front_rms_error", 0.15, "--error-target"};
  std::string h = headline(table, target);
  EXPECT_NE(h.find("**wcsph** is the fastest"), std::string::npos) << h;
  EXPECT_NE(h.find("`wcsph_2`"), std::string::npos) << h;
  EXPECT_NE(h.find("2× faster than ip"), std::string::npos) << h;  // 2 s against 1 s
  EXPECT_NE(h.find("ip, whose fastest run within it is `ip_1` in 2 s"), std::string::npos) << h;
  EXPECT_NE(h.find("ip-lbfgs's lowest is 0.5"), std::string::npos) << h;
  EXPECT_NE(h.find("(--error-target)"), std::string::npos) << h;

  target.value = 0.11;  // only ip's slow run
  h = headline(table, target);
  EXPECT_NE(h.find("only **ip** is within it"), std::string::npos) << h;
  EXPECT_NE(h.find("`ip_0`"), std::string::npos) << h;
  EXPECT_NE(h.find("wcsph's lowest is 0.12"), std::string::npos) << h;

  target.value = 0.05;
  h = headline(table, target);
  EXPECT_EQ(h.rfind("No run reaches", 0), 0u) << h;
  EXPECT_NE(h.find("ip's lowest is 0.1 (`ip_0`)"), std::string::npos) << h;

  target.value = 0;
  EXPECT_EQ(headline(table, target).rfind("No error target is set", 0), 0u);

  // One solver: its fastest run within the target; a degraded one says so.
  const CompareTable one = runs_table({{"ip", "degraded", 1.0, 0.1}, {"ip", "ok", 3.0, 0.1}});
  h = headline(one, {"front_rms_error", 0.15, "the scene's validation.error_target"});
  EXPECT_NE(h.find("the fastest ip run within it is `ip_0`"), std::string::npos) << h;
  EXPECT_NE(h.find("degraded"), std::string::npos) << h;
}

TEST(CompareReport, ErrorTargetFromTheOptionOrTheScene) {
  Scene scene;
  scene.validation.type = "martin_moyce";
  scene.validation.error_target = 0.15;
  CompareOptions options;
  ErrorTarget target = error_target(scene, options);
  EXPECT_EQ(target.metric, "front_rms_error");
  EXPECT_EQ(target.value, 0.15);
  options.error_target = 0.2;
  target = error_target(scene, options);
  EXPECT_EQ(target.value, 0.2);
  EXPECT_EQ(target.source, "--error-target");
  EXPECT_EQ(headline_metric("elliptical_drop"), "semi_axis_error");
  EXPECT_EQ(headline_metric("hydrostatic"), "pressure_rms_error");
  EXPECT_EQ(headline_metric(""), "reference_position_rms_frames_per_spacing");
  EXPECT_EQ(load_scene("scenes/dam_break_2d.json").validation.error_target, 0.15);
}

// --- progress ----------------------------------------------------------------------------

TEST(CompareProgress, EtaFromTheRatesOfFinishedRuns) {
  std::vector<PlannedRun> plan(4);
  const double work[] = {100, 100, 200, 1000};
  const char* solver[] = {"ip", "ip", "ip", "wcsph"};
  for (int k = 0; k < 4; ++k) {
    plan[k].name = "run" + std::to_string(k);
    plan[k].work = work[k];
    plan[k].registry_solver = solver[k];
  }
  SweepEta eta(plan, 0);
  EXPECT_TRUE(std::isnan(eta.remaining(0, 0.0, 0.0)));  // nothing measured yet
  // Half of the first run in 1 s: 1 s more, 2 s for the next, 4 s, and the WCSPH run at the
  // only rate known, 0.02 s per unit.
  EXPECT_NEAR(eta.remaining(0, 0.5, 1.0), 1 + 2 + 4 + 20, 1e-12);
  eta.finished(0, 2.0);
  EXPECT_NEAR(eta.remaining(1, 0.0, 0.0), 2 + 4 + 20, 1e-12);
  // The WCSPH run's own pace, once it has one.
  eta.finished(1, 2.0);
  eta.finished(2, 4.0);
  EXPECT_NEAR(eta.remaining(3, 0.5, 1.0), 1.0, 1e-12);
  SweepEta capped(plan, 3.0);  // the budget bounds each run
  capped.finished(0, 2.0);
  EXPECT_NEAR(capped.remaining(1, 0.0, 0.0), 2 + 3 + 3, 1e-12);

  EXPECT_EQ(duration_for_people(42.4), "42 s");
  EXPECT_EQ(duration_for_people(185), "3 min 05 s");
  EXPECT_EQ(duration_for_people(3720), "1 h 02 min");
  EXPECT_EQ(duration_for_people(std::nan("")), "?");
}

TEST(CompareProgress, PlainLinesWhenNotATerminal) {
  std::vector<PlannedRun> plan(2);
  plan[0].name = "n10_ip_h0.01_tol0.001";
  plan[1].name = "n10_wcsph_scene_cfl0.4";
  TempFolder folder;
  const fs::path log = folder.path() / "progress.txt";
  std::FILE* out = std::fopen(log.c_str(), "w");
  ASSERT_NE(out, nullptr);
  {
    SweepProgress progress(plan, 0, true, false, out);
    progress.start_run(0);
    progress.step(0.5, 1.0);
    EXPECT_EQ(progress.line().rfind("run 1 of 2: n10_ip_h0.01_tol0.001 (50%), elapsed ", 0), 0u)
        << progress.line();
    progress.finish_run("n10_ip_h0.01_tol0.001: ok");
    progress.start_run(1);
    EXPECT_NE(progress.line().find("ETA "), std::string::npos);
    progress.done();
  }
  std::fclose(out);
  const std::string text = read_text(log);
  EXPECT_EQ(text.find('\r'), std::string::npos) << text;  // no redrawing in a log
  EXPECT_NE(text.find("run 1 of 2 done: n10_ip_h0.01_tol0.001: ok\n"), std::string::npos) << text;
}

// --- a resolution sweep end to end -------------------------------------------------------

TEST(CompareEndToEnd, ResolutionSweepHasRowsForEverySolverAtEveryResolution) {
  TempFolder folder;
  CompareOptions options = tiny_tank_options(folder, 0.02);
  options.resolutions = {5, 10};
  options.dts = {0.01};
  options.tolerances = {1e-3};
  options.cfls = {0.4};
  options.error_target = 0.5;
  options.plot = python_has_matplotlib();
  std::vector<CompareResult> results;
  ASSERT_EQ(run_compare(options, &results), 0);
  // Per resolution: IP at one step (the reference), WCSPH at two stiffnesses.
  ASSERT_EQ(results.size(), 6u);
  const fs::path out = options.out_dir;
  const std::string csv = read_text(out / "compare.csv");
  const std::vector<std::string> lines = lines_of(csv);
  ASSERT_EQ(lines.size(), 7u);
  const CompareTable table = make_compare_table(results, 0.01);
  const int particles = table.column("particles"), across = table.column("particles_across");
  ASSERT_GE(particles, 0);
  for (std::size_t k = 0; k < results.size(); ++k) {
    const bool coarse = k < 3;
    EXPECT_EQ(table.rows[k][particles].number_value, coarse ? 25 : 100) << k;
    EXPECT_NEAR(table.rows[k][across].number_value, coarse ? 5 : 10, 1e-12) << k;
    const nlohmann::json summary =
        nlohmann::json::parse(read_text(out / "runs" / results[k].run.name / "summary.json"));
    EXPECT_EQ(summary["particles"], coarse ? 25 : 100) << results[k].run.name;
    EXPECT_EQ(results[k].reference.frames_used, 2) << results[k].run.name;  // its own reference
  }
  EXPECT_TRUE(results[0].run.reference);
  EXPECT_TRUE(results[3].run.reference);
  const std::string md = read_text(out / "compare.md");
  EXPECT_NE(md.find("At `pressure_rms_error` ≤ 0.5 (--error-target)"), std::string::npos) << md;
  EXPECT_NE(md.find("| solver | n | particles | setting |"), std::string::npos);
  EXPECT_NE(md.find("Sweep at n = 10"), std::string::npos);
  if (options.plot) {
    EXPECT_TRUE(fs::exists(out / "compare.png"));
  }
}

}  // namespace
}  // namespace ipsph
