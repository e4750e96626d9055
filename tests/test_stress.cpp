// `ipsph stress`: the plan (a kappa x h matrix and the extreme scenes per solver), the
// contract check and a small suite run end to end through the real program.
#include <gtest/gtest.h>

#include "app/stress.hpp"
#include "app/stress_report.hpp"
#include "solvers/solver.hpp"
#include "tests/test_support.hpp"

namespace ipsph {
namespace {

namespace fs = std::filesystem;

TEST(Stress, PlansTheMatrixAndTheExtremeScenesForEverySolver) {
  StressOptions options;
  options.quick = true;
  const std::vector<StressCase> cases = plan_stress(options);
  const std::size_t extreme = 8;
  EXPECT_EQ(cases.size(), solver_names().size() * (16 + extreme));
  int ip_matrix = 0;
  for (const StressCase& c : cases) {
    if (c.solver != "ip" || c.group != "matrix") continue;
    ++ip_matrix;
    // The output interval is raised to the step, so the run loop does not cut it.
    bool raised = false;
    for (const std::string& a : c.arguments) raised = raised || a.rfind("output_interval=", 0) == 0;
    EXPECT_TRUE(raised) << c.name;
  }
  EXPECT_EQ(ip_matrix, 16);
}

StressResult ip_result(const std::string& status) {
  StressResult r;
  r.c.solver = "ip";
  r.status = status;
  r.finite = true;
  r.energy_margin = std::nan("");
  return r;
}

TEST(Stress, TheIpContract) {
  EXPECT_EQ(contract_violation(ip_result("ok")), "");
  EXPECT_EQ(contract_violation(ip_result("degraded")), "");
  EXPECT_NE(contract_violation(ip_result("failed")), "");
  StressResult hidden = ip_result("ok");
  hidden.cap_hits = 3;
  EXPECT_NE(contract_violation(hidden), "");
  StressResult crossed = ip_result("ok");
  crossed.penetrations = 1;
  EXPECT_NE(contract_violation(crossed), "");
  StressResult margin = ip_result("ok");
  margin.energy_margin = -1;
  EXPECT_EQ(contract_violation(margin), "");  // a margin within the solver's tolerance
  margin.energy_violations = 2;
  EXPECT_NE(contract_violation(margin), "");
  // The other solvers may fail, as long as they say so.
  StressResult wcsph = ip_result("failed");
  wcsph.c.solver = "wcsph";
  EXPECT_EQ(contract_violation(wcsph), "");
  wcsph.status = "crashed";
  EXPECT_NE(contract_violation(wcsph), "");
}

TEST(Stress, ASmallSuiteRunsThroughTheProgramAndWritesItsFiles) {
  testing_support::TempFolder folder;
  StressOptions options;
  options.out_dir = folder.path().string();
  options.quick = true;
  options.quiet = true;
  options.threads = 1;
  options.plot = false;
  options.only = "gravity_100g";
  options.executable = IPSPH_BINARY;
  std::vector<StressResult> results;
  EXPECT_EQ(run_stress(options, &results), 0);
  ASSERT_EQ(results.size(), solver_names().size());
  for (const StressResult& r : results) {
    EXPECT_EQ(r.violation, "") << r.c.solver;
    EXPECT_TRUE(r.finite) << r.c.solver;
    EXPECT_GT(r.steps, 0) << r.c.solver;
    EXPECT_TRUE(std::isfinite(r.energy_increase)) << r.c.solver;
  }
  const std::string csv = testing_support::read_text(folder.path() / "stability.csv");
  EXPECT_EQ(csv.rfind("solver,case,group", 0), 0u);
  EXPECT_TRUE(fs::exists(folder.path() / "stability.md"));
}

TEST(Stress, ReadsStepsCsvWithNanAndInfinities) {
  testing_support::TempFolder folder;
  std::ofstream(folder.path() / "steps.csv") << "a,b\n1,nan\n-inf,2.5\n";
  const SteppedColumns t = read_steps_csv(folder.path() / "steps.csv");
  ASSERT_EQ(t.names.size(), 2u);
  EXPECT_TRUE(std::isnan(t.column("b")->at(0)));
  EXPECT_EQ(t.column("a")->at(1), -INFINITY);
  std::ofstream(folder.path() / "bad.csv") << "a,b\n1\n";
  EXPECT_THROW(read_steps_csv(folder.path() / "bad.csv"), std::runtime_error);
}

}  // namespace
}  // namespace ipsph
