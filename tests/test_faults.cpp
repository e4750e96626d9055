// Runs that meet faults (issue 11): the real reason of a failure reaches summary.json and the
// terminal, the failing step has its row, every started run writes a summary (failed writes,
// SIGINT, SIGTERM), a used folder is cleared first, kill -9 leaves only complete files, cap
// hits are "degraded" and a step cut by the output interval is said.
#include <gtest/gtest.h>

#include <csignal>
#include <fstream>
#include <random>

#include "app/run.hpp"
#include "app/stress_report.hpp"
#include "app/vtu.hpp"
#include "tests/run_process.hpp"
#include "tests/test_support.hpp"

namespace ipsph {
namespace {

namespace fs = std::filesystem;
using testing_support::IpsphProcess;
using testing_support::read_text;
using testing_support::TempFolder;

/// A coarse dam break (200 particles), 0.05 s: a second or two.
RunOptions small_dam_break(const fs::path& out, const std::string& solver = "ip") {
  RunOptions options;
  options.scene_path = "scenes/dam_break_2d.json";
  options.solver = solver;
  options.out_dir = out.string();
  options.end_time = 0.05;
  options.threads = 1;
  options.quiet = true;
  options.overrides = {"particle_spacing=0.005715"};
  return options;
}

nlohmann::json read_summary(const fs::path& folder) {
  return nlohmann::json::parse(read_text(folder / "summary.json"));
}

TEST(RunFaults, AThrowingStepKeepsItsReasonAndItsRow) {
  TempFolder folder;
  RunOptions options = small_dam_break(folder.path() / "out");
  // The tank moving at 5 m/s leaves particles outside it at once: the IP step throws.
  options.overrides.push_back("colliders.0.velocity=[5,0]");
  const RunOutcome outcome = run_scene(options);
  EXPECT_EQ(outcome.exit_code, exit_failed);
  const nlohmann::json s = read_summary(options.out_dir);
  EXPECT_EQ(s["status"], "failed");
  const std::string message = s["message"];
  EXPECT_EQ(message.find("a row has"), std::string::npos) << message;
  EXPECT_FALSE(message.empty());
  const SteppedColumns steps = read_steps_csv(fs::path(options.out_dir) / "steps.csv");
  ASSERT_FALSE(steps.values.empty());
  EXPECT_EQ(static_cast<long>(steps.values[0].size()), s["steps"].get<long>());
  EXPECT_GE(steps.values[0].size(), 1u);  // the failing step's row is there
}

TEST(RunFaults, AFailedFirstFrameStillWritesTheSummary) {
  TempFolder folder;
  const RunOptions options = small_dam_break(folder.path() / "out");
  fs::create_directories(folder.path() / "out" / "frames" / "frame_000000.vtu");  // not a file
  const RunOutcome outcome = run_scene(options);
  EXPECT_EQ(outcome.exit_code, exit_failed);
  const nlohmann::json s = read_summary(options.out_dir);
  EXPECT_EQ(s["status"], "failed");
  EXPECT_NE(s["message"].get<std::string>().find("first frame"), std::string::npos) << s["message"];
  EXPECT_EQ(s["steps"], 0);
}

TEST(RunFaults, AFailedStepsCsvWriteStillWritesTheSummary) {
  TempFolder folder;
  const RunOptions options = small_dam_break(folder.path() / "out");
  fs::create_directories(folder.path() / "out" / "steps.csv");  // a folder: every flush fails
  const RunOutcome outcome = run_scene(options);
  EXPECT_EQ(outcome.exit_code, exit_failed);
  const nlohmann::json s = read_summary(options.out_dir);
  EXPECT_EQ(s["status"], "failed");
  EXPECT_NE(s["message"].get<std::string>().find("steps.csv"), std::string::npos) << s["message"];
}

TEST(RunFaults, ARunIntoAUsedFolderClearsWhatTheEarlierRunWrote) {
  TempFolder folder;
  const fs::path out = folder.path() / "out";
  RunOptions first = small_dam_break(out);
  ASSERT_EQ(run_scene(first).exit_code, exit_ok);
  ASSERT_TRUE(fs::exists(out / "frames" / "frame_000005.vtu"));
  std::ofstream(out / "notes.txt") << "mine";
  RunOptions second = small_dam_break(out, "wcsph");
  second.write_frames = false;
  second.end_time = 0.02;
  ASSERT_EQ(run_scene(second).exit_code, exit_ok);
  EXPECT_TRUE(!fs::exists(out / "frames") || fs::is_empty(out / "frames"));
  EXPECT_FALSE(fs::exists(out / "particles.pvd"));
  EXPECT_TRUE(fs::exists(out / "notes.txt"));  // not a run's file: kept
  const nlohmann::json s = read_summary(out);
  EXPECT_EQ(s["solver"], "wcsph");
  EXPECT_GT(s["cleared_earlier_outputs"].get<long>(), 5);
}

class RunSignal : public ::testing::TestWithParam<int> {};

TEST_P(RunSignal, EndsTheRunWithASummarySayingInterrupted) {
  TempFolder folder;
  const fs::path out = folder.path() / "out";
  IpsphProcess run({"run", "scenes/dam_break_2d.json", "--threads", "1", "--out", out.string(),
                    "--end-time", "5", "--quiet"},
                   folder.path() / "log.txt");
  ASSERT_TRUE(IpsphProcess::wait_for(out / "steps.csv", 60));
  run.signal(GetParam());
  EXPECT_EQ(run.wait(), 128 + GetParam());
  const nlohmann::json s = read_summary(out);
  EXPECT_EQ(s["status"], "interrupted");
  EXPECT_NE(s["message"].get<std::string>().find(GetParam() == SIGINT ? "SIGINT" : "SIGTERM"),
            std::string::npos);
  EXPECT_LT(s["simulated_time"].get<double>(), 5.0);
  // steps.csv holds every step the summary counts.
  const SteppedColumns steps = read_steps_csv(out / "steps.csv");
  EXPECT_EQ(static_cast<long>(steps.values.at(0).size()), s["steps"].get<long>());
  EXPECT_NE(read_text(folder.path() / "log.txt").find("interrupted"), std::string::npos);
}

INSTANTIATE_TEST_SUITE_P(IntAndTerm, RunSignal, ::testing::Values(SIGINT, SIGTERM));

/// Every run file in `out` is complete: summary.json parses, steps.csv rows are whole, every
/// frame parses and particles.pvd lists only frames that exist.
void expect_complete_files(const fs::path& out) {
  if (fs::exists(out / "summary.json")) {
    EXPECT_FALSE(nlohmann::json::parse(read_text(out / "summary.json"), nullptr, false).is_discarded());
  }
  if (fs::exists(out / "steps.csv")) {
    EXPECT_NO_THROW(read_steps_csv(out / "steps.csv"));
  }
  if (fs::exists(out / "frames")) {
    for (const fs::directory_entry& e : fs::directory_iterator(out / "frames")) {
      if (e.path().extension() == ".vtu") {
        EXPECT_NO_THROW(read_vtu_frame(e.path())) << e.path();
      }
    }
  }
  if (fs::exists(out / "particles.pvd")) {
    EXPECT_NO_THROW(read_frame_series(out));
  }
}

TEST(RunFaults, KillNineAtRandomMomentsLeavesOnlyCompleteFiles) {
  TempFolder folder;
  std::mt19937 random(11);
  std::uniform_int_distribution<int> delay_ms(50, 1500);
  for (int trial = 0; trial < 6; ++trial) {
    const fs::path out = folder.path() / ("out" + std::to_string(trial));
    IpsphProcess run({"run", "scenes/dam_break_2d.json", "--solver", trial % 2 ? "wcsph" : "ip",
                      "--threads", "1", "--out", out.string(), "--quiet", "--checkpoint-every",
                      "0.01"},
                     folder.path() / "log.txt");
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms(random)));
    run.signal(SIGKILL);
    EXPECT_EQ(run.wait(), 128 + SIGKILL);
    expect_complete_files(out);
  }
}

TEST(RunFaults, CapHitsMakeTheRunDegradedNotOk) {
  TempFolder folder;
  RunOptions options = small_dam_break(folder.path() / "out");
  options.overrides.push_back("solvers.ip.max_iterations=1");
  const RunOutcome outcome = run_scene(options);
  EXPECT_EQ(outcome.exit_code, exit_ok);
  const nlohmann::json& s = outcome.summary;
  EXPECT_EQ(s["status"], "degraded");
  EXPECT_GT(s["iteration_cap_hits"].get<long>(), 0);
  EXPECT_TRUE(s.contains("worst_cap_compression"));
  EXPECT_NE(s["message"].get<std::string>().find("iteration cap"), std::string::npos);
}

TEST(RunFaults, AStepLongerThanTheOutputIntervalIsReportedAsCut) {
  TempFolder folder;
  RunOptions options = small_dam_break(folder.path() / "out");
  options.dt = 0.02;  // the output interval is 0.01
  const RunOutcome outcome = run_scene(options);
  ASSERT_EQ(outcome.exit_code, exit_ok);
  const nlohmann::json& s = outcome.summary;
  ASSERT_TRUE(s.contains("dt_cut"));
  EXPECT_DOUBLE_EQ(s["dt_cut"]["requested"].get<double>(), 0.02);
  EXPECT_DOUBLE_EQ(s["dt_cut"]["output_interval"].get<double>(), 0.01);
  EXPECT_EQ(s["dt_cut"]["steps_cut"], s["steps"]);
  EXPECT_LE(s["dt_max"].get<double>(), 0.01 + 1e-12);
}

TEST(RunFaults, TheBudgetCountsTheRunningStep) {
  TempFolder folder;
  RunOptions options = small_dam_break(folder.path() / "out");
  options.wall_time_budget = 1e-6;
  const RunOutcome outcome = run_scene(options);
  EXPECT_EQ(outcome.exit_code, exit_ok);
  EXPECT_EQ(outcome.summary["status"], "over_budget");
  EXPECT_EQ(outcome.summary["steps"], 1);  // stopped after the first step, not before it
}

TEST(RunFaults, AFailedRunSaysWhyOnTheTerminalEvenWhenQuiet) {
  TempFolder folder;
  const fs::path out = folder.path() / "out";
  IpsphProcess run({"run", "scenes/dam_break_2d.json", "--quiet", "--threads", "1", "--out",
                    out.string(), "--set", "particle_spacing=0.005715", "--set",
                    "colliders.0.velocity=[5,0]"},
                   folder.path() / "log.txt");
  EXPECT_EQ(run.wait(), exit_failed);
  const std::string log = read_text(folder.path() / "log.txt");
  EXPECT_EQ(log.find("failed: " + read_summary(out)["message"].get<std::string>()), 0u) << log;
}

}  // namespace
}  // namespace ipsph
