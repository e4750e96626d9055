// Checkpoint and resume: a run resumed from its checkpoint is bitwise the uninterrupted run
// on one thread (positions, velocities, every steps.csv column but wall_time_s, the frames).
#include <gtest/gtest.h>

#include <csignal>

#include "app/checkpoint.hpp"
#include "app/output.hpp"
#include "app/run.hpp"
#include "app/stress_report.hpp"
#include "tests/run_process.hpp"
#include "tests/test_support.hpp"

namespace ipsph {
namespace {

namespace fs = std::filesystem;
using testing_support::IpsphProcess;
using testing_support::read_text;
using testing_support::TempFolder;

/// steps.csv without its wall_time_s column, line by line.
std::vector<std::string> steps_without_wall_time(const fs::path& folder) {
  const SteppedColumns table = read_steps_csv(folder / "steps.csv");
  std::vector<std::string> lines;
  for (std::size_t row = 0; !table.values.empty() && row < table.values[0].size(); ++row) {
    std::string line;
    for (std::size_t c = 0; c < table.names.size(); ++c)
      if (table.names[c] != "wall_time_s") line += format_csv_number(table.values[c][row]) + ",";
    lines.push_back(line);
  }
  return lines;
}

/// The frames and steps of two run folders agree bit for bit.
void expect_same_run(const fs::path& a, const fs::path& b) {
  EXPECT_EQ(steps_without_wall_time(a), steps_without_wall_time(b));
  EXPECT_EQ(read_text(a / "particles.pvd"), read_text(b / "particles.pvd"));
  int frames = 0;
  for (const fs::directory_entry& e : fs::directory_iterator(a / "frames")) {
    ++frames;
    EXPECT_EQ(read_text(e.path()), read_text(b / "frames" / e.path().filename())) << e.path();
  }
  EXPECT_GT(frames, 3);
  const nlohmann::json sa = nlohmann::json::parse(read_text(a / "summary.json"));
  const nlohmann::json sb = nlohmann::json::parse(read_text(b / "summary.json"));
  for (const char* key : {"status", "steps", "simulated_time", "max_density_error",
                          "mean_density_error", "penetrations", "metrics", "newton_iterations_total",
                          "symbolic_analyses", "fresh_orderings", "carried_orderings",
                          "nested_dissection_orderings", "activations"})
    EXPECT_EQ(sa.value(key, nlohmann::json()), sb.value(key, nlohmann::json())) << key;
}

/// `solver` is a solver name, or "ip:LINEAR" for the IP solver on the given linear path.
RunOptions coarse_dam_break(const std::string& solver, const fs::path& out) {
  RunOptions options;
  options.scene_path = "scenes/dam_break_2d.json";
  const size_t colon = solver.find(':');
  options.solver = solver.substr(0, colon);
  options.out_dir = out.string();
  options.end_time = 0.1;
  options.threads = 1;
  options.quiet = true;
  options.checkpoint_every = 0.03;
  options.overrides = {"particle_spacing=0.005715", "reorder_interval=7"};
  if (colon != std::string::npos) options.overrides.push_back("solvers.ip.linear=" + solver.substr(colon + 1));
  return options;
}

class Resume : public ::testing::TestWithParam<std::string> {};

// The last checkpoint of a finished run (t = 0.09) resumed in a copy of its folder redoes
// the last steps exactly.
TEST_P(Resume, FromTheLastCheckpointRedoesTheEndExactly) {
  TempFolder folder;
  const fs::path a = folder.path() / "a", b = folder.path() / "b";
  ASSERT_EQ(run_scene(coarse_dam_break(GetParam(), a)).exit_code, exit_ok);
  const nlohmann::json state = read_checkpoint(a);
  EXPECT_NEAR(state["tally"]["t"].get<double>(), 0.09, 0.01);
  if (GetParam().rfind("ip", 0) == 0) {  // the linear solver's ordering, carried from step to step
    EXPECT_FALSE(state["solver"]["ordering"]["inverse"].empty());
  }
  fs::copy(a, b, fs::copy_options::recursive);
  RunOptions resume;
  resume.out_dir = b.string();
  resume.resume = true;
  resume.quiet = true;
  resume.threads = 1;
  const RunOutcome outcome = run_scene(resume);
  ASSERT_EQ(outcome.exit_code, exit_ok);
  EXPECT_TRUE(outcome.summary.contains("resumed_from_time"));
  expect_same_run(a, b);
}

// ip:full: the full solve's ordering has no tags (its unknowns are the particles' coordinates).
INSTANTIATE_TEST_SUITE_P(EverySolver, Resume, ::testing::Values("ip", "ip:full", "wcsph", "dfsph"));

TEST(Resume, WithoutACheckpointIsBadInput) {
  TempFolder folder;
  RunOptions resume;
  resume.out_dir = folder.path().string();
  resume.resume = true;
  EXPECT_THROW(run_scene(resume), std::invalid_argument);
}

// The acceptance case: the real dam break on one thread with --checkpoint-every 0.1, once
// uninterrupted and once killed after its first checkpoint and resumed with --resume.
TEST(Resume, AKilledRunResumedEndsWithTheFramesOfAnUninterruptedOne) {
  TempFolder folder;
  const fs::path a = folder.path() / "A", b = folder.path() / "B";
  const std::vector<std::string> args = {"run", "scenes/dam_break_2d.json", "--threads", "1",
                                         "--checkpoint-every", "0.1", "--quiet", "--out"};
  std::vector<std::string> run_a = args, run_b = args;
  run_a.push_back(a.string());
  run_b.push_back(b.string());
  IpsphProcess uninterrupted(run_a, folder.path() / "a.log");
  {
    IpsphProcess killed(run_b, folder.path() / "b.log");
    ASSERT_TRUE(IpsphProcess::wait_for(checkpoint_path(b), 600));
    killed.signal(SIGKILL);
    EXPECT_EQ(killed.wait(), 128 + SIGKILL);
  }
  EXPECT_EQ(uninterrupted.wait(), 0);
  IpsphProcess resumed({"run", "--resume", b.string(), "--threads", "1", "--quiet"},
                       folder.path() / "resume.log");
  EXPECT_EQ(resumed.wait(), 0) << read_text(folder.path() / "resume.log");
  expect_same_run(a, b);
}

}  // namespace
}  // namespace ipsph
