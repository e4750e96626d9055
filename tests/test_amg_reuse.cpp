// The AMG hierarchy kept from one solve to the next (AmgPcgSolver, optim/amg_pcg.hpp; the pcg
// path's `reuse_preconditioner`):
//  (a) a second solve of the same matrix on the kept hierarchy is the first solve bit for bit
//      (its finest level and the smoother's l1 norms are recomputed from the matrix exactly as
//      the setup computed them);
//  (b) a changed matrix on the same rows, and one whose rows are the kept ones less a few, are
//      solved to CG's tolerance on the kept hierarchy;
//  (c) a row that joined, rows in another order, too many rows that left, no names, forget(),
//      a solve that took too many iterations or stopped at the cap each set up afresh;
//  (d) on the IP solver's pcg path the hierarchy is kept across Newton iterations and steps,
//      with the Newton iterations and the compression of a run that sets up at every solve
//      (rows that left, the embedded case, are (b)'s).

#include <gtest/gtest.h>

#include <Eigen/SparseCholesky>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numeric>
#include <random>

#include "app/run.hpp"
#include "optim/amg_pcg.hpp"
#include "scenes/scene.hpp"
#include "tests/test_support.hpp"

namespace ipsph {
namespace {

/// An SPD matrix shaped like a 2D Schur complement: a grid of side x side rows, each coupled to
/// the rows within two cells (25 entries a row), off-diagonal weights from `seed`, the diagonal
/// their sum plus `shift`. Full storage.
Eigen::SparseMatrix<double> grid_matrix(int side, unsigned seed, double shift = 0.1) {
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> weight(0.5, 1.5);
  const int n = side * side;
  std::vector<Eigen::Triplet<double>> entries;
  Eigen::VectorXd diagonal = Eigen::VectorXd::Constant(n, shift);
  for (int i = 0; i < side; ++i)
    for (int j = 0; j < side; ++j)
      for (int di = 0; di <= 2; ++di)
        for (int dj = -2; dj <= 2; ++dj) {
          if (di == 0 && dj <= 0) continue;  // each pair once
          const int k = i + di, l = j + dj;
          if (k >= side || l < 0 || l >= side) continue;
          const double w = weight(random) / (di * di + dj * dj);
          const int a = i * side + j, b = k * side + l;
          entries.emplace_back(a, b, -w);
          entries.emplace_back(b, a, -w);
          diagonal[a] += w, diagonal[b] += w;
        }
  for (int a = 0; a < n; ++a) entries.emplace_back(a, a, diagonal[a]);
  Eigen::SparseMatrix<double> A(n, n);
  A.setFromTriplets(entries.begin(), entries.end());
  return A;
}

std::vector<int> names_of(int n, int offset = 0) {
  std::vector<int> names(n);
  std::iota(names.begin(), names.end(), offset);
  return names;
}

AmgPcgSettings reusing(double tolerance) {
  AmgPcgSettings settings;
  settings.absolute_tolerance = tolerance;
  settings.reuse_hierarchy = true;
  return settings;
}

/// A without the rows (and columns) listed, in the order of the others.
Eigen::SparseMatrix<double> without(const Eigen::SparseMatrix<double>& A, const std::vector<int>& dropped,
                                    std::vector<int>& kept_rows) {
  std::vector<int> index(A.rows(), -1);
  kept_rows.clear();
  for (int r = 0; r < A.rows(); ++r)
    if (std::find(dropped.begin(), dropped.end(), r) == dropped.end()) {
      index[r] = static_cast<int>(kept_rows.size());
      kept_rows.push_back(r);
    }
  std::vector<Eigen::Triplet<double>> entries;
  for (int c = 0; c < A.outerSize(); ++c)
    for (Eigen::SparseMatrix<double>::InnerIterator e(A, c); e; ++e)
      if (index[e.row()] >= 0 && index[c] >= 0) entries.emplace_back(index[e.row()], index[c], e.value());
  Eigen::SparseMatrix<double> B(kept_rows.size(), kept_rows.size());
  B.setFromTriplets(entries.begin(), entries.end());
  return B;
}

/// |x - A^-1 b|_inf relative to |A^-1 b|_inf.
double error_against_direct(const Eigen::SparseMatrix<double>& A, const Eigen::VectorXd& b, const Eigen::VectorXd& x) {
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> direct(A);
  const Eigen::VectorXd exact = direct.solve(b);
  return (x - exact).lpNorm<Eigen::Infinity>() / exact.lpNorm<Eigen::Infinity>();
}

constexpr int side = 48;  // 2 304 rows: a hierarchy of several levels

TEST(AmgReuse, TheSameMatrixOnTheKeptHierarchyIsTheFreshSolveBitForBit) {
  const Eigen::SparseMatrix<double> A = grid_matrix(side, 1);
  const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(A.rows(), -1.0, 2.0);
  AmgPcgSolver solver;
  const AmgPcgSettings settings = reusing(1e-8);
  Eigen::VectorXd first = Eigen::VectorXd::Zero(A.rows()), second = first;
  const AmgPcgReport fresh = solver.solve(A, names_of(A.rows()), b, first, settings);
  EXPECT_FALSE(fresh.reused_hierarchy);
  EXPECT_TRUE(solver.holds_hierarchy());
  ASSERT_GE(fresh.level_rows.size(), 3u);
  const AmgPcgReport kept = solver.solve(A, names_of(A.rows()), b, second, settings);
  EXPECT_TRUE(kept.reused_hierarchy);
  EXPECT_EQ(kept.level_rows, fresh.level_rows);
  EXPECT_EQ(kept.iterations, fresh.iterations);
  EXPECT_EQ(first, second);  // bitwise: the same V-cycles
  // And the one-call solve is the fresh one.
  Eigen::VectorXd once = Eigen::VectorXd::Zero(A.rows());
  solve_amg_pcg(A, b, once, settings);
  EXPECT_EQ(once, first);
}

TEST(AmgReuse, AChangedMatrixOnTheSameRowsIsSolvedToTheTolerance) {
  const Eigen::SparseMatrix<double> A = grid_matrix(side, 1), changed = grid_matrix(side, 2, 0.3);
  const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(A.rows(), -1.0, 2.0);
  AmgPcgSolver solver;
  const AmgPcgSettings settings = reusing(1e-8);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(A.rows());
  const AmgPcgReport fresh = solver.solve(A, names_of(A.rows()), b, x, settings);
  x.setZero();
  const AmgPcgReport kept = solver.solve(changed, names_of(A.rows()), b, x, settings);
  EXPECT_TRUE(kept.reused_hierarchy);
  EXPECT_TRUE(kept.converged);
  EXPECT_LE((changed * x - b).norm(), settings.absolute_tolerance);
  EXPECT_LT(error_against_direct(changed, b, x), 1e-6);
  // Another matrix's coarse levels cost some iterations, not many.
  EXPECT_LE(kept.iterations, 2 * fresh.iterations + 5);
  // A larger diagonal (as a row's weight change gives S), each on a hierarchy set up on A (one
  // solve on another's would set up afresh after taking more than 1.25x its iterations): the
  // smoother divides by the new diagonal. With the setup's l1 norms kept instead, it
  // over-relaxes and CG stops unconverged.
  for (const double shift : {5.0, 50.0}) {
    Eigen::SparseMatrix<double> shifted = A;
    for (int k = 0; k < shifted.rows(); ++k) shifted.coeffRef(k, k) += shift;
    AmgPcgSolver on_a;
    x.setZero();
    on_a.solve(A, names_of(A.rows()), b, x, settings);
    x.setZero();
    const AmgPcgReport report = on_a.solve(shifted, names_of(A.rows()), b, x, settings);
    EXPECT_TRUE(report.reused_hierarchy) << shift;
    EXPECT_TRUE(report.converged) << shift;
    EXPECT_LE((shifted * x - b).norm(), settings.absolute_tolerance) << shift;
  }
}

TEST(AmgReuse, RowsThatLeftAreDecoupledRowsOfTheKeptHierarchy) {
  const Eigen::SparseMatrix<double> A = grid_matrix(side, 1);
  AmgPcgSolver solver;
  const AmgPcgSettings settings = reusing(1e-8);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(A.rows());
  solver.solve(A, names_of(A.rows(), 100), Eigen::VectorXd::Ones(A.rows()), x, settings);
  // 8 of the 2 304 rows leave, from the middle and both ends: the others keep their order.
  std::vector<int> kept_rows;
  const Eigen::SparseMatrix<double> B = without(grid_matrix(side, 3), {0, 700, 701, 1500, 1777, 2000, 2100, 2303}, kept_rows);
  std::vector<int> names;
  for (const int r : kept_rows) names.push_back(r + 100);
  const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(B.rows(), 1.0, -1.0);
  Eigen::VectorXd y = Eigen::VectorXd::Zero(B.rows());
  const AmgPcgReport report = solver.solve(B, names, b, y, settings);
  EXPECT_TRUE(report.reused_hierarchy);
  EXPECT_TRUE(report.converged);
  EXPECT_EQ(report.level_rows.front(), A.rows());  // the V-cycles run on the kept rows
  EXPECT_LE((B * y - b).norm(), settings.absolute_tolerance);
  EXPECT_LT(error_against_direct(B, b, y), 1e-6);
  // The same rows again: on the kept hierarchy still.
  y.setZero();
  EXPECT_TRUE(solver.solve(B, names, b, y, settings).reused_hierarchy);
  EXPECT_LT(error_against_direct(B, b, y), 1e-6);
}

TEST(AmgReuse, OtherRowsAndSlowSolvesSetUpAfresh) {
  const Eigen::SparseMatrix<double> A = grid_matrix(side, 1);
  const int n = static_cast<int>(A.rows());
  const Eigen::VectorXd b = Eigen::VectorXd::Ones(n);
  const AmgPcgSettings settings = reusing(1e-8);
  auto reused_after_setup = [&](const std::vector<int>& first, const Eigen::SparseMatrix<double>& M,
                                const std::vector<int>& second, const AmgPcgSettings& s) {
    AmgPcgSolver solver;
    Eigen::VectorXd x = Eigen::VectorXd::Zero(n);
    solver.solve(A, first, b, x, s);
    Eigen::VectorXd y = Eigen::VectorXd::Zero(M.rows());
    const AmgPcgReport report = solver.solve(M, second, Eigen::VectorXd::Ones(M.rows()), y, s);
    EXPECT_TRUE(report.converged);
    EXPECT_LE((M * y - Eigen::VectorXd::Ones(M.rows())).norm(), s.absolute_tolerance);
    return report.reused_hierarchy;
  };
  EXPECT_TRUE(reused_after_setup(names_of(n), A, names_of(n), settings));
  // A row that joined (a name the hierarchy does not have).
  std::vector<int> joined = names_of(n);
  joined[5] = n + 7;
  EXPECT_FALSE(reused_after_setup(names_of(n), A, joined, settings));
  // The same names in another order.
  std::vector<int> swapped = names_of(n);
  std::swap(swapped[3], swapped[4]);
  EXPECT_FALSE(reused_after_setup(names_of(n), A, swapped, settings));
  // More rows left than reuse_changed_rows allows (3 % of them).
  std::vector<int> dropped(n * 3 / 100), rest;
  std::iota(dropped.begin(), dropped.end(), 0);
  const Eigen::SparseMatrix<double> small = without(A, dropped, rest);
  EXPECT_FALSE(reused_after_setup(names_of(n), small, rest, settings));
  AmgPcgSettings wider = settings;
  wider.reuse_changed_rows = 0.05;
  EXPECT_TRUE(reused_after_setup(names_of(n), small, rest, wider));
  // Unnamed rows, and reuse not asked for.
  EXPECT_FALSE(reused_after_setup({}, A, {}, settings));
  AmgPcgSettings off = settings;
  off.reuse_hierarchy = false;
  EXPECT_FALSE(reused_after_setup(names_of(n), A, names_of(n), off));
  // A growth bound the setup's own solve exceeds: the next solve sets up afresh.
  AmgPcgSettings strict = settings;
  strict.reuse_growth = 0.1;
  EXPECT_FALSE(reused_after_setup(names_of(n), A, names_of(n), strict));

  // forget(), and a solve that stopped at the cap.
  AmgPcgSolver solver;
  Eigen::VectorXd x = Eigen::VectorXd::Zero(n);
  solver.solve(A, names_of(n), b, x, settings);
  solver.forget();
  EXPECT_FALSE(solver.holds_hierarchy());
  x.setZero();
  EXPECT_FALSE(solver.solve(A, names_of(n), b, x, settings).reused_hierarchy);
  AmgPcgSettings capped = settings;
  capped.max_iterations = 1;
  x.setZero();
  const AmgPcgReport stopped = solver.solve(A, names_of(n), b, x, capped);
  EXPECT_TRUE(stopped.reused_hierarchy);
  EXPECT_FALSE(stopped.converged);
  x.setZero();
  EXPECT_FALSE(solver.solve(A, names_of(n), b, x, settings).reused_hierarchy);
  // Names of the wrong count are refused.
  EXPECT_THROW(solver.solve(A, names_of(n - 1), b, x, settings), std::invalid_argument);
}

/// The dam break at a third of the shipped spacing (7 200 particles), on the pcg path, 6 steps
/// of 1 ms (CFL about 1 at the start's speeds: steps of two Newton iterations).
constexpr double dam_break_pcg_tolerance = 0.001;  // the scene format's default, set explicitly

RunOutcome pcg_dam_break(const std::filesystem::path& out, bool reuse, const char* linear = "pcg") {
  RunOptions options;
  options.scene_path = "scenes/dam_break_2d.json";
  options.solver = "ip";
  options.out_dir = out.string();
  options.end_time = 0.006;
  options.dt = 0.001;
  options.threads = 1;
  options.quiet = true;
  options.write_frames = false;
  options.overrides = {"particle_spacing=0.0009525", "fluid.bulk_modulus=2.2e9",
                       "output_interval=0.006", std::string("solvers.ip.linear=") + linear,
                       "solvers.ip.pcg_tolerance=" + std::to_string(dam_break_pcg_tolerance),
                       std::string("solvers.ip.reuse_preconditioner=") + (reuse ? "true" : "false")};
  return run_scene(options);
}

TEST(AmgReuse, ThePcgPathKeepsItsHierarchyAcrossIterationsAndSteps) {
  testing_support::TempFolder folder;
  const RunOutcome kept = pcg_dam_break(folder.path() / "kept", true);
  const RunOutcome fresh = pcg_dam_break(folder.path() / "fresh", false);
  const RunOutcome exact = pcg_dam_break(folder.path() / "exact", false, "schur");
  ASSERT_EQ(kept.exit_code, exit_ok);
  ASSERT_EQ(fresh.exit_code, exit_ok);
  ASSERT_EQ(exact.exit_code, exit_ok);
  const nlohmann::json& a = kept.summary, &b = fresh.summary;
  EXPECT_EQ(a.at("status"), "ok");
  const long its = a.at("newton_iterations_total").get<long>();
  const long setups = a.at("timing").at("amg_setups"), reused = a.at("timing").at("amg_reused_solves");
  if (std::getenv("IPSPH_TEST_VERBOSE"))
    std::printf("  kept: %ld Newton its, %ld setups, %ld reused, %ld CG; fresh: %ld its, %ld setups, %ld CG\n", its,
                setups, reused, a.at("timing").at("cg_iterations").get<long>(),
                b.at("newton_iterations_total").get<long>(), b.at("timing").at("amg_setups").get<long>(),
                b.at("timing").at("cg_iterations").get<long>());
  // One solve a Newton iteration and one per round of rows switched on, each counted once.
  const long switched = a.at("timing").at("switched_solves");
  EXPECT_EQ(setups + reused, its + switched);
  EXPECT_GT(its, a.at("steps").get<long>());  // solves within steps as well as across them
  EXPECT_GT(reused, setups);
  EXPECT_EQ(b.at("timing").at("amg_reused_solves"), 0);
  EXPECT_EQ(b.at("timing").at("amg_setups").get<long>(),
            b.at("newton_iterations_total").get<long>() + b.at("timing").at("switched_solves").get<long>());
  EXPECT_EQ(a.at("timing").at("cg_unconverged_solves"), 0);
  // The same steps to CG's tolerance: Newton's count, and the compression of the direct path's
  // steps. CG stops at |r|_2 <= t sqrt(m) (t = pcg_tolerance x density_tolerance, m the rows
  // with a weight), and a step's last solve leaves an error in the volume ratios R dp of about r,
  // so, as a rule of thumb (one solve's bound, not a proof over the run's Newton iterations),
  // the largest compression exceeds the direct path's by at most t sqrt(N): 8.5e-5 here, where
  // the direct path's is 8.4e-5 and the pcg runs' 2.2e-5 and 5.0e-5 (CG stops just inside its
  // tolerance from the pressure start). Below, the runs compress as the direct one does, not
  // orders of magnitude less (a run without the pressure's multipliers would).
  EXPECT_NEAR(static_cast<double>(its), b.at("newton_iterations_total").get<double>(), 0.1 * its + 1);
  const double t = dam_break_pcg_tolerance * a.at("ip").at("density_tolerance").get<double>();
  const double moved = t * std::sqrt(a.at("particles").get<double>());
  const double direct = exact.summary.at("max_density_error").get<double>();
  ASSERT_GT(direct, 0.0);
  for (const nlohmann::json* run : {&a, &b}) {
    const double compression = run->at("max_density_error").get<double>();
    EXPECT_LE(compression, direct + moved);
    EXPECT_GT(compression, 0.1 * direct);
  }
}

}  // namespace
}  // namespace ipsph
