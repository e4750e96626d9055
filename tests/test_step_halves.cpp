// Steps taken again as halves (solvers.ip.step_cuts): a step whose Newton solve ends at the
// iteration cap is discarded and taken from its start as two halves, so no accepted solve
// breaks the stop rule while the halving depth lasts. Checked against the Newton trace, which
// records every solve (discarded or not) independently of the counters.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "app/compare.hpp"
#include "app/run.hpp"
#include "app/vtu.hpp"
#include "tests/test_support.hpp"

namespace ipsph {
namespace {

using testing_support::read_text;
using testing_support::TempFolder;

double number_or_nan(const std::string& cell) {
  char* end = nullptr;
  const double v = std::strtod(cell.c_str(), &end);
  return end != cell.c_str() ? v : std::nan("");
}

/// A CSV file's columns by name (a cell that is not a number reads as NaN).
std::map<std::string, std::vector<double>> read_columns(const std::filesystem::path& path) {
  std::istringstream in(read_text(path));
  std::string line;
  std::getline(in, line);
  std::vector<std::string> names;
  std::istringstream header(line);
  for (std::string name; std::getline(header, name, ',');) names.push_back(name);
  std::map<std::string, std::vector<double>> columns;
  while (std::getline(in, line)) {
    std::istringstream row(line);
    std::string cell;
    for (size_t k = 0; k < names.size() && std::getline(row, cell, ','); ++k)
      columns[names[k]].push_back(number_or_nan(cell));
  }
  return columns;
}

/// The real-water dam break at h = 5 ms to 0.03 s (six steps, output every step) with the
/// Newton cap at `cap`: the first steps converge in 3-4 iterations, the later ones need more.
/// `cuts` < 0 leaves step_cuts at its default.
RunOutcome capped_dam_break(const std::filesystem::path& out, int cap, int cuts,
                            const std::vector<std::string>& extra = {}) {
  RunOptions options;
  options.scene_path = "scenes/dam_break_2d.json";
  options.solver = "ip";
  options.out_dir = out.string();
  options.dt = 0.005;
  options.end_time = 0.03;
  options.threads = 1;
  options.quiet = true;
  options.write_frames = false;
  options.overrides = {"fluid.bulk_modulus=2.2e9", "output_interval=0.005",
                       "solvers.ip.max_iterations=" + std::to_string(cap),
                       "solvers.ip.trace_newton=true"};
  if (cuts >= 0) options.overrides.push_back("solvers.ip.step_cuts=" + std::to_string(cuts));
  options.overrides.insert(options.overrides.end(), extra.begin(), extra.end());
  return run_scene(options);
}

/// Newton solves in the trace, by (start time, step): how many ended on an accepted stop and
/// how many did not (at the cap), and their iterations.
struct TracedSolves {
  int accepted = 0, unaccepted = 0;
  long iterations = 0;
  std::set<long> steps;  // the step lengths the solves were run at, in microseconds
};

TracedSolves traced_solves(const std::filesystem::path& out) {
  const auto trace = read_columns(out / "newton_trace.csv");
  TracedSolves s;
  const std::vector<double>& time = trace.at("time");
  const std::vector<double>& dt = trace.at("dt");
  const std::vector<double>& stop = trace.at("stop_accepted");
  for (size_t k = 0; k < time.size(); ++k) {
    ++s.iterations;
    s.steps.insert(std::lround(dt[k] * 1e6));
    const bool last_of_solve = k + 1 == time.size() || time[k + 1] != time[k] || dt[k + 1] != dt[k] ||
                               trace.at("iteration")[k + 1] <= trace.at("iteration")[k];
    if (last_of_solve) ++(stop[k] > 0 ? s.accepted : s.unaccepted);
  }
  return s;
}

TEST(StepHalves, AStepThatHitsTheCapIsTakenAgainAsTwoHalves) {
  TempFolder out;
  const RunOutcome run = capped_dam_break(out.path(), 4, 2);
  ASSERT_EQ(run.exit_code, exit_ok) << run.summary["message"];
  const nlohmann::json& s = run.summary;
  EXPECT_EQ(s["status"], "ok");
  EXPECT_EQ(s["iteration_cap_hits"], 0);
  EXPECT_LE(s["max_density_error"].get<double>(), 1e-3);
  EXPECT_EQ(s["energy_check"]["violations"], 0);

  const TracedSolves solves = traced_solves(out.path());
  const long halved = s["halved_steps"]["discarded_solves"].get<long>();
  ASSERT_EQ(s["line_search_failures"], 0);  // else a solve could end unaccepted below the cap
  EXPECT_GE(solves.unaccepted, 2);  // the condition is met in this run
  EXPECT_EQ(halved, solves.unaccepted);
  EXPECT_EQ(s["halved_steps"]["discarded_iterations"].get<long>(), 4 * solves.unaccepted);
  EXPECT_EQ(s["newton_iterations_total"].get<long>(), solves.iterations);
  EXPECT_TRUE(solves.steps.count(2500));  // halves were taken

  // Each step's row: its substeps are the accepted solves, its iterations all of them.
  const auto steps = read_columns(out.path() / "steps.csv");
  double substeps = 0, iterations = 0;
  for (size_t k = 0; k < steps.at("substeps").size(); ++k) {
    substeps += steps.at("substeps")[k];
    iterations += steps.at("newton_iterations")[k];
    EXPECT_EQ(steps.at("iteration_cap_hit")[k], 0.0);
    EXPECT_NEAR(steps.at("dt")[k], 0.005, 1e-12);  // the row is the step asked for
  }
  EXPECT_EQ(substeps, solves.accepted);
  EXPECT_EQ(iterations, solves.iterations);
  EXPECT_EQ(steps.at("substeps").size() + static_cast<size_t>(halved), static_cast<size_t>(substeps));
}

TEST(StepHalves, AHalfThatHitsTheCapIsHalvedAgain) {
  TempFolder out;
  const RunOutcome run = capped_dam_break(out.path(), 2, 2);
  ASSERT_EQ(run.exit_code, exit_ok) << run.summary["message"];
  EXPECT_EQ(run.summary["status"], "ok");
  const TracedSolves solves = traced_solves(out.path());
  EXPECT_TRUE(solves.steps.count(1250));  // a quarter step
  EXPECT_EQ(run.summary["halved_steps"]["discarded_solves"].get<long>(), solves.unaccepted);
  EXPECT_NEAR(run.summary["halved_steps"]["shortest_dt"].get<double>(), 0.00125, 1e-12);
}

TEST(StepHalves, WithoutCutsTheSameRunIsDegraded) {
  TempFolder out;
  const RunOutcome run = capped_dam_break(out.path(), 4, 0);
  ASSERT_EQ(run.exit_code, exit_ok) << run.summary["message"];
  EXPECT_EQ(run.summary["status"], "degraded");
  EXPECT_GT(run.summary["iteration_cap_hits"].get<int>(), 0);
  EXPECT_EQ(run.summary["halved_steps"]["discarded_solves"], 0);
  EXPECT_GT(run.summary["max_density_error"].get<double>(), 1e-3);  // measured 3.8e-3
  const TracedSolves solves = traced_solves(out.path());
  EXPECT_EQ(solves.unaccepted, run.summary["iteration_cap_hits"].get<int>());
  EXPECT_EQ(solves.steps.size(), 1u);
}

TEST(StepHalves, WhenTheDepthIsSpentTheHalfEndsAtTheCap) {
  // One halving allowed, and a cap of 1 that no 2.5 ms half meets: the halves end at the cap,
  // the run says so.
  TempFolder out;
  const RunOutcome run = capped_dam_break(out.path(), 1, 1);
  ASSERT_EQ(run.exit_code, exit_ok) << run.summary["message"];
  EXPECT_EQ(run.summary["status"], "degraded");
  const TracedSolves solves = traced_solves(out.path());
  const nlohmann::json& h = run.summary["halved_steps"];
  EXPECT_EQ(h["capped_solves"].get<int>() + h["discarded_solves"].get<int>(), solves.unaccepted);
  // Both halves of every step end at the cap: the run counts steps, the solver solves.
  EXPECT_EQ(run.summary["iteration_cap_hits"], 6);
  EXPECT_EQ(h["capped_solves"], 12);
  EXPECT_EQ(solves.steps, (std::set<long>{2500, 5000}));
}

TEST(StepHalves, ByDefaultFourLevelsAndNoneForTheLinearizedModel) {
  TempFolder out;
  const RunOutcome nonlinear = capped_dam_break(out.path() / "nonlinear", 4, -1);
  ASSERT_EQ(nonlinear.exit_code, exit_ok) << nonlinear.summary["message"];
  EXPECT_EQ(nonlinear.summary["ip"]["step_cuts"], 4);
  EXPECT_EQ(nonlinear.summary["status"], "ok");
  EXPECT_GT(nonlinear.summary["halved_steps"]["discarded_solves"].get<long>(), 0);
  // The linearized model's cap hits are its own model error at large steps: not halved.
  const RunOutcome linearized =
      capped_dam_break(out.path() / "linearized", 1, -1, {"solvers.ip.bulk_model=linearized"});
  ASSERT_EQ(linearized.exit_code, exit_ok) << linearized.summary["message"];
  EXPECT_EQ(linearized.summary["ip"]["step_cuts"], 0);
  EXPECT_EQ(linearized.summary["status"], "degraded");
  EXPECT_EQ(linearized.summary["halved_steps"]["discarded_solves"], 0);
}

// A halved step starts again from the step's start, colliders included: on the piston (a wall
// moving at 0.25 m/s, with the split viscosity solve) a 2 ms step halved into 1 ms halves is
// the 1 ms run to round-off. When the halves' viscosity solve saw the piston where the
// discarded solve had left it (at t + h), the positions differed by 3.3e-5 m after 10 ms.
TEST(StepHalves, HalvesStartAtTheStepsStartWithMovingColliders) {
  TempFolder out;
  auto run = [&](const std::string& name, double dt) {
    RunOptions options;
    options.scene_path = "scenes/extreme/piston_half_volume.json";
    options.solver = "ip";
    options.out_dir = (out.path() / name).string();
    options.dt = dt;
    options.end_time = 0.01;
    options.threads = 1;
    options.quiet = true;
    // Five iterations: every 2 ms step reaches the cap, every 1 ms step converges within it.
    options.overrides = {"output_interval=0.002", "solvers.ip.max_iterations=5"};
    return run_scene(options);
  };
  const RunOutcome halved = run("halved", 0.002);
  const RunOutcome direct = run("direct", 0.001);
  ASSERT_EQ(halved.exit_code, exit_ok) << halved.summary["message"];
  ASSERT_EQ(direct.exit_code, exit_ok) << direct.summary["message"];
  EXPECT_EQ(halved.summary["halved_steps"]["discarded_solves"], 5);  // the condition is met
  EXPECT_NEAR(halved.summary["halved_steps"]["shortest_dt"].get<double>(), 0.001, 1e-12);
  EXPECT_EQ(direct.summary["iteration_cap_hits"], 0);
  const auto a = read_frame_series(out.path() / "halved");
  const auto b = read_frame_series(out.path() / "direct");
  ASSERT_EQ(a.size(), 6u);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_LT(position_rms(a.back(), b.back()), 1e-12);
}

}  // namespace
}  // namespace ipsph
