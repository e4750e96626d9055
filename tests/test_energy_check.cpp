// The energy inequality of an implicit Euler step (solvers/ip/energy_check.hpp, docs/design.md
// §2): x^n is a feasible candidate of the step's potential, so the accepted x^{n+1} satisfies
//   Psi(x^{n+1}) + 1/2 |v^{n+1} - v^n|_M^2 <= Psi(x^n) + 1/2 |v^n|_M^2
// up to the stop tolerance. Checked on the shipped closed, inviscid sloshing tank: it holds at
// every step with the default stop, and fails when the stop is cut short on purpose (one
// Newton iteration per step), so the check can fail.

#include <gtest/gtest.h>
#include <omp.h>

#include <filesystem>
#include <string>

#include "app/run.hpp"
#include "solvers/ip/energy_check.hpp"

namespace ipsph {
namespace {

namespace fs = std::filesystem;

/// One IP run of a shipped scene on one thread, without frames; its summary.
nlohmann::json run_ip(const std::string& name, const std::string& scene, double dt, double end_time,
                      const std::vector<std::string>& overrides) {
  RunOptions options;
  options.scene_path = std::string(IPSPH_SOURCE_DIR) + "/scenes/" + scene;
  options.solver = "ip";
  options.out_dir = (fs::temp_directory_path() / ("ipsph_test_energy_" + name)).string();
  options.dt = dt;  // 0: the scene's
  options.end_time = end_time;
  options.overrides = overrides;
  options.quiet = true;
  options.write_frames = false;
  options.threads = 1;
  const int threads = omp_get_max_threads();
  const RunOutcome outcome = run_scene(options);
  omp_set_num_threads(threads);
  EXPECT_EQ(outcome.exit_code, exit_ok);
  return outcome.summary;
}

/// 50 steps of 2 ms: the block spreads over the floor.
nlohmann::json run_sloshing(const std::string& name, const std::vector<std::string>& overrides) {
  return run_ip(name, "sloshing_2d.json", 0.0, 0.1, overrides);
}

TEST(EnergyCheck, MarginIsZeroWhenTheStepStaysAtItsStart) {
  // x^{n+1} = x^n, so v^{n+1} = 0: both sides are Psi(x^n) + 1/2 |v^n|^2.
  Points<2> v(2, 3);
  v << 1, -2, 0.5, 3, 0, -1;
  const StepEnergy e = step_energy<2>(0.7, 5.0, 5.0, v, v, Points<2>::Zero(2, 3), 0.01);
  ASSERT_TRUE(e.checked());
  EXPECT_NEAR(e.margin, 0.0, 1e-14);
  EXPECT_NEAR(e.total_change, -kinetic_energy<2>(0.7, v), 1e-14);
  EXPECT_DOUBLE_EQ(e.tolerance, 0.5 * 0.7 * 3 * 0.01 * 0.01);
  // An infeasible start (a moving collider took x^n) cannot be checked.
  EXPECT_FALSE(step_energy<2>(0.7, HUGE_VAL, 5.0, v, v, v, 0.01).checked());
}

TEST(EnergyCheck, HoldsAtEveryStepOfTheInviscidSloshingTank) {
  const nlohmann::json s = run_sloshing("default", {});
  ASSERT_EQ(s.value("status", ""), "ok");
  const nlohmann::json& e = s["energy_check"];
  // One check per accepted Newton solve: a step taken as halves is checked per half.
  EXPECT_EQ(e.value("checked_steps", -1L), s["halved_steps"].value("accepted_solves", 0L));
  EXPECT_GE(e.value("checked_steps", -1L), s.value("steps", 0L));
  EXPECT_EQ(e.value("unchecked_steps", -1L), 0);
  EXPECT_EQ(e.value("violations", -1L), 0);
  ASSERT_TRUE(e["worst_margin_over_tolerance"].is_number());
  EXPECT_GE(e["worst_margin_over_tolerance"].get<double>(), -1.0);
  // The total energy is reported (it may rise: the SPH bulk energy is not convex).
  EXPECT_TRUE(e["max_total_energy_increase"].is_number());
  EXPECT_EQ(s.value("penetrations", -1L), 0);
}

TEST(EnergyCheck, FailsWhenNewtonIsStoppedEarlyOnPurpose) {
  // One Newton iteration per step: the iterate is not the minimizer, and on some steps it is
  // worse than staying at x^n. With halving only: the curvature step (which the sloshing
  // tank's step turns on under "auto") makes that one iteration land near the parabola's
  // minimizer along Newton's direction, and then every step passes (worst margin +0.70
  // tolerances, measured). Without switching rows on along the step as well: with it, the one
  // iteration lands on the compressed set of the step's end and every step passes (+0.16).
  // And without taking a capped step again as halves (solvers.ip.step_cuts): one iteration on
  // quarter steps passed the inequality in every step (worst margin +0.09 tolerances, measured
  // at two levels of halving; the default is four).
  const nlohmann::json s =
      run_sloshing("one_iteration", {"solvers.ip.max_iterations=1", "solvers.ip.curvature_step=false",
                                     "solvers.ip.predict_activations=false", "solvers.ip.step_cuts=0"});
  const nlohmann::json& e = s["energy_check"];
  EXPECT_GT(e.value("violations", 0L), 0);
  ASSERT_TRUE(e["worst_margin_over_tolerance"].is_number());
  EXPECT_LT(e["worst_margin_over_tolerance"].get<double>(), -1.0);
}

/// The dam break of the stability matrix at kappa = 1e12 Pa (500 times water) and h = 10 ms,
/// 200 particles, the first 0.1 s.
nlohmann::json run_stiff_dam_break(const std::string& name, const std::vector<std::string>& extra) {
  std::vector<std::string> overrides = {"fluid.bulk_modulus=1e12", "particle_spacing=0.005715"};
  overrides.insert(overrides.end(), extra.begin(), extra.end());
  return run_ip(name, "dam_break_2d.json", 0.01, 0.1, overrides);
}

TEST(EnergyCheck, TheStopsDecrementKeepsTheInequalityWhereTheStepAloneDoesNot) {
  // At kappa = 1e12 a step below the velocity tolerance can still lower E by far more than the
  // check's tolerance: with the stop on |p| alone converged steps broke the inequality (11 of
  // the 0.3 s run's 30, worst margin -2.5e4 J/m, measured before steps were halved; 14 with
  // two levels of halving).
  const nlohmann::json plain = run_stiff_dam_break("stiff_plain", {"solvers.ip.decrement_tolerance=0"});
  EXPECT_GT(plain["energy_check"].value("violations", 0L), 0);
  const nlohmann::json kept = run_stiff_dam_break("stiff_decrement", {});
  EXPECT_EQ(kept["ip"]["decrement_tolerance"], 100.0);
  EXPECT_EQ(kept["energy_check"].value("violations", -1L), 0);
  EXPECT_EQ(kept["energy_check"].value("unchecked_steps", -1L), 0);
}

}  // namespace
}  // namespace ipsph
