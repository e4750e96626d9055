// The OpenMP wait policy ipsph runs its threads under (app/thread_policy.hpp), as libgomp itself
// reports what it read at load (OMP_DISPLAY_ENV=verbose), and as summary.json records it.
#include <gtest/gtest.h>

#include <omp.h>

#include <cstdio>
#include <filesystem>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>

#include <Eigen/CholmodSupport>

#include "app/thread_policy.hpp"
#include "optim/inline_regions.hpp"
#include "optim/linear_solver.hpp"
#include "tests/test_support.hpp"

namespace {

namespace fs = std::filesystem;

/// `ipsph <arguments>` with the wait variables removed from the environment and `assignments`
/// (VAR=value ...) added; its stdout and stderr.
std::string run_ipsph(const std::string& assignments, const std::string& arguments) {
  const std::string line = "cd '" IPSPH_SOURCE_DIR
                           "' && env -u OMP_WAIT_POLICY -u GOMP_SPINCOUNT -u OMP_THREAD_LIMIT -u GLIBC_TUNABLES " +
                           assignments + " '" IPSPH_BINARY "' " + arguments + " 2>&1";
  std::string output;
  FILE* pipe = popen(line.c_str(), "r");
  if (!pipe) return output;
  char buffer[4096];
  for (size_t n; (n = std::fread(buffer, 1, sizeof buffer, pipe)) > 0;) output.append(buffer, n);
  pclose(pipe);
  return output;
}

/// summary.json of a short WCSPH run of the hydrostatic tank (`assignments` and `threads` as
/// for run_ipsph), and the run's output.
std::pair<nlohmann::json, std::string> short_run_summary(const std::string& assignments, int threads) {
  ipsph::testing_support::TempFolder folder;
  const fs::path out = folder.path() / "out";
  const std::string log = run_ipsph(
      assignments, "run scenes/hydrostatic_2d.json --solver wcsph --end-time 0.001 --threads " +
                       std::to_string(threads) + " --no-frames --quiet --out '" + out.string() + "'");
  return {nlohmann::json::parse(ipsph::testing_support::read_text(out / "summary.json")), log};
}

/// Every spin count libgomp displayed, in order ("" if none): one per time it was loaded.
std::vector<std::string> displayed_spin_counts(const std::string& output) {
  std::vector<std::string> counts;
  const std::string key = "GOMP_SPINCOUNT = '";
  for (size_t at = output.find(key); at != std::string::npos; at = output.find(key, at + 1)) {
    const size_t begin = at + key.size();
    counts.push_back(output.substr(begin, output.find('\'', begin) - begin));
  }
  return counts;
}

TEST(ThreadPolicy, ThreadsSleepAtOnceWhenTheUserSetsNoPolicy) {
  const std::vector<std::string> counts =
      displayed_spin_counts(run_ipsph("OMP_DISPLAY_ENV=verbose", "--version"));
  // libgomp displays GOMP_SPINCOUNT; a build on another runtime that does not load libgomp at
  // all (OpenBLAS-OpenMP loads it even under clang's libomp) has nothing to show here.
  if (counts.empty()) GTEST_SKIP() << "libgomp not loaded: no GOMP_SPINCOUNT displayed";
  // libgomp's default as loaded first, then the restarted program with the passive policy.
  ASSERT_EQ(counts.size(), 2u);
  EXPECT_NE(counts[0], "0");
  EXPECT_EQ(counts[1], "0");
}

TEST(ThreadPolicy, AUserSettingIsKeptWithoutARestart) {
  if (displayed_spin_counts(run_ipsph("OMP_DISPLAY_ENV=verbose", "--version")).empty())
    GTEST_SKIP() << "libgomp not loaded: no GOMP_SPINCOUNT displayed";
  EXPECT_EQ(
      displayed_spin_counts(run_ipsph("OMP_DISPLAY_ENV=verbose GOMP_SPINCOUNT=1000", "--version")),
      std::vector<std::string>{"1000"});
  EXPECT_EQ(displayed_spin_counts(
                run_ipsph("OMP_DISPLAY_ENV=verbose OMP_WAIT_POLICY=active", "--version")),
            std::vector<std::string>{"30000000000"});
}

TEST(ThreadPolicy, TheSummaryRecordsThePolicyAndThreads) {
  const auto [summary, log] = short_run_summary("", 2);
  EXPECT_EQ(summary.at("threads"), 2) << log;
  EXPECT_EQ(summary.at("thread_choice"), "--threads");
  EXPECT_EQ(summary.at("omp_wait").at("OMP_WAIT_POLICY"), "passive");
  EXPECT_TRUE(summary.at("omp_wait").at("GOMP_SPINCOUNT").is_null());
  // The restart's other defaults: no team beyond the cores, huge pages for large factors.
  EXPECT_GE(std::stoi(summary.at("runtime_environment").at("OMP_THREAD_LIMIT").get<std::string>()), 1);
  EXPECT_EQ(summary.at("runtime_environment").at("GLIBC_TUNABLES"), "glibc.malloc.hugetlb=1");
  EXPECT_GT(summary.at("peak_memory_mib").get<double>(), 1.0);
}

/// The restart adds huge pages to the user's own glibc tunables and keeps their choice of them.
TEST(ThreadPolicy, TheRestartAddsHugePagesToTheUsersTunables) {
  EXPECT_EQ(ipsph::tunables_with_huge_pages(nullptr), "glibc.malloc.hugetlb=1");
  EXPECT_EQ(ipsph::tunables_with_huge_pages(""), "glibc.malloc.hugetlb=1");
  EXPECT_EQ(ipsph::tunables_with_huge_pages("glibc.malloc.arena_max=2"),
            "glibc.malloc.arena_max=2:glibc.malloc.hugetlb=1");
  EXPECT_EQ(ipsph::tunables_with_huge_pages("glibc.malloc.hugetlb=0"), "glibc.malloc.hugetlb=0");
  const auto [summary, log] = short_run_summary("GLIBC_TUNABLES=glibc.malloc.arena_max=2", 1);
  EXPECT_EQ(summary.at("runtime_environment").at("GLIBC_TUNABLES"),
            "glibc.malloc.arena_max=2:glibc.malloc.hugetlb=1")
      << log;
}

/// Without --threads or OMP_NUM_THREADS, a scene below ipsph::one_thread_below_pairs neighbour
/// pairs runs on one thread and skips the load sample, resumed or not; a larger one follows the
/// load.
TEST(ThreadPolicy, ASmallSceneRunsOnOneThreadByDefault) {
  ipsph::testing_support::TempFolder folder;
  const auto summary_of = [&](const fs::path& out, const std::string& arguments) {
    const std::string log = run_ipsph("-u OMP_NUM_THREADS", arguments + " --quiet --out '" + out.string() + "'");
    return std::make_pair(nlohmann::json::parse(ipsph::testing_support::read_text(out / "summary.json")), log);
  };
  const std::string run = "run scenes/dam_break_2d.json --solver wcsph --no-frames --set particle_spacing=";
  const auto expect_size_rule = [](const nlohmann::json& summary, const std::string& log) {
    EXPECT_EQ(summary.at("threads"), 1) << log;
    const std::string why = summary.at("thread_choice");
    EXPECT_EQ(why.rfind("size: 800 fluid particles, ", 0), 0u) << why;
    EXPECT_NE(why.find(" neighbour pairs, below 30000: one thread"), std::string::npos) << why;
  };
  const fs::path small_out = folder.path() / "small";
  const auto [small, small_log] =  // 800 fluid particles, about 19 000 pairs
      summary_of(small_out, run + "0.0028575 --end-time 2e-5 --checkpoint-every 1e-5");
  expect_size_rule(small, small_log);
  const auto [resumed, resumed_log] = summary_of(small_out, "run --resume '" + small_out.string() + "'");
  EXPECT_TRUE(resumed.contains("resumed_from_time")) << resumed_log;  // the resumed run's summary
  expect_size_rule(resumed, resumed_log);
  const auto [large, large_log] = summary_of(folder.path() / "large", run + "0.00142875 --end-time 1e-5");  // 3 200
  const std::string why = large.at("thread_choice");
  EXPECT_TRUE(why.rfind("load: ", 0) == 0 || why.rfind("all ", 0) == 0) << why << large_log;
  ipsph::SizeEstimate size;
  std::string reason;
  size.neighbour_pairs = 29999;
  EXPECT_EQ(ipsph::threads_for_size(size, reason), 1);
  size.neighbour_pairs = 30000;
  EXPECT_EQ(ipsph::threads_for_size(size, reason), -1);
  size.neighbour_pairs = 0;  // size unknown: the load decides
  EXPECT_EQ(ipsph::threads_for_size(size, reason), -1);
}

TEST(ThreadPolicy, ProcStatBusyTicksLeaveOutNicedAndIdleWork) {
  // user nice system idle iowait irq softirq steal guest guest_nice
  const auto ticks = ipsph::parse_cpu_ticks("cpu  100 50 20 1000 7 3 2 1 0 0");
  ASSERT_TRUE(ticks);
  EXPECT_EQ(ticks->busy, 100u + 20 + 3 + 2 + 1);
  EXPECT_EQ(ticks->total, 100u + 50 + 20 + 1000 + 7 + 3 + 2 + 1);
  EXPECT_FALSE(ipsph::parse_cpu_ticks("cpu0 1 2 3 4 5 6 7 8"));
  EXPECT_FALSE(ipsph::parse_cpu_ticks("cpu 1 2 3"));
}

TEST(ThreadPolicy, TheDefaultCountLeavesOutTheCoresBusyElsewhere) {
  EXPECT_EQ(ipsph::threads_for_load(2, 0.1), 2);  // idle: both cores
  EXPECT_EQ(ipsph::threads_for_load(2, 0.9), 1);  // the other core busy: one thread
  EXPECT_EQ(ipsph::threads_for_load(2, 0.3), 1);  // a competitor sharing with niced work
  EXPECT_EQ(ipsph::threads_for_load(2, 0.12), 2);
  EXPECT_EQ(ipsph::threads_for_load(2, 5.0), 1);  // overloaded: still one
  EXPECT_EQ(ipsph::threads_for_load(8, 2.4), 5);
  EXPECT_EQ(ipsph::threads_for_load(4, -1.0), 4);  // no measurement: every core
  std::string why;
  const int threads = ipsph::default_thread_count(why, 0.02);
  EXPECT_GE(threads, 1);
  EXPECT_FALSE(why.empty());
}

/// Threads of this process now (/proc/self/task): OpenMP's pool threads stay after a region.
int process_threads() {
  int count = 0;
  for ([[maybe_unused]] const auto& entry : fs::directory_iterator("/proc/self/task")) ++count;
  return count;
}

/// The 5-point Laplacian of a side x side grid plus the identity: SPD, and its factor has
/// supernodes of more than 64 columns, where CHOLMOD's supernodal factorization asks for a
/// team of CHOLMOD_OMP_NUM_THREADS (4) threads in its own clause.
Eigen::SparseMatrix<double> grid_matrix(int side) {
  std::vector<Eigen::Triplet<double>> entries;
  const auto at = [side](int i, int j) { return i * side + j; };
  for (int i = 0; i < side; ++i)
    for (int j = 0; j < side; ++j) {
      entries.emplace_back(at(i, j), at(i, j), 5.0);
      if (i + 1 < side) entries.emplace_back(at(i + 1, j), at(i, j), -1.0);
      if (i > 0) entries.emplace_back(at(i - 1, j), at(i, j), -1.0);
      if (j + 1 < side) entries.emplace_back(at(i, j + 1), at(i, j), -1.0);
      if (j > 0) entries.emplace_back(at(i, j - 1), at(i, j), -1.0);
    }
  Eigen::SparseMatrix<double> A(side * side, side * side);
  A.setFromTriplets(entries.begin(), entries.end());
  return A;
}

/// A one-thread run, and a small system on any thread count, factorize on the calling thread
/// alone: CHOLMOD's own num_threads(4) clause does not start a team behind the thread count's
/// back (on 2 cores it took 0.4 s of system time in a 4.4 s run). 120^2 unknowns are below the
/// serial threshold of optim/linear_solver.cpp; 230^2 are above it.
TEST(ThreadPolicy, CholeskyStartsNoThreadsBeyondTheRunsCount) {
  const int saved = omp_get_max_threads();
  const int before = process_threads();
  for (const auto& [threads, side] : {std::pair{2, 120}, std::pair{1, 230}}) {
    omp_set_num_threads(threads);
    const Eigen::SparseMatrix<double> A = grid_matrix(side);
    ipsph::SparseCholesky cholesky;
    ipsph::LinearSolveTimings timings;
    ASSERT_TRUE(cholesky.factorize(A, timings));
    const Eigen::VectorXd b = Eigen::VectorXd::Ones(A.rows());
    EXPECT_LT((A * cholesky.solve(b) - b).norm(), 1e-10 * b.norm());
    EXPECT_EQ(process_threads(), before) << threads << " thread(s), " << side << "^2 unknowns";
  }
  omp_set_num_threads(saved);
}

/// Restores the OpenMP settings a test changes.
struct OmpSettings {
  int threads = omp_get_max_threads(), levels = omp_get_max_active_levels(), dynamic = omp_get_dynamic();
  ~OmpSettings() {
    omp_set_num_threads(threads);
    omp_set_max_active_levels(levels);
    omp_set_dynamic(dynamic);
  }
};

/// The program's GOMP_parallel (optim/inline_regions.cpp) runs a region inline inside the scope:
/// a team of one, without libgomp; outside it, libgomp runs the region as asked. (GCC builds:
/// a region of this file compiled by clang calls libomp instead.)
TEST(InlineRegions, ARegionInsideTheScopeRunsOnTheCallingThread) {
#if defined(__clang__)
  GTEST_SKIP() << "clang compiles this program's regions for libomp (__kmpc_fork_call), not "
                  "GOMP_parallel: only CHOLMOD's and the BLAS's regions go through it there";
#endif
  const OmpSettings saved;
  omp_set_dynamic(0);
  omp_set_max_active_levels(1);
  const long before = ipsph::InlineParallelRegions::count();
  int threads = 0, in_parallel = -1, level = -1;
  {
    const ipsph::InlineParallelRegions scope;
    EXPECT_TRUE(ipsph::InlineParallelRegions::active());
#pragma omp parallel num_threads(2)
    {
      threads = omp_get_num_threads();
      in_parallel = omp_in_parallel();
      level = omp_get_level();
    }
  }
  EXPECT_FALSE(ipsph::InlineParallelRegions::active());
  EXPECT_EQ(ipsph::InlineParallelRegions::count(), before + 1);
  EXPECT_EQ(threads, 1);
  EXPECT_EQ(in_parallel, 0);
  EXPECT_EQ(level, 0);  // no region at all, not an inactive one
#pragma omp parallel num_threads(2)
  {
#pragma omp single
    threads = omp_get_num_threads();
  }
  EXPECT_EQ(ipsph::InlineParallelRegions::count(), before + 1);
  EXPECT_EQ(threads, std::min(2, omp_get_thread_limit()));
}

/// CHOLMOD's supernodal regions go through it: a one-thread factorization runs them inline
/// (the count grows; it stays put if the dynamic linker bound CHOLMOD to libgomp instead),
/// and the factor is bitwise the one libgomp's teams of one give.
TEST(InlineRegions, CholmodsRegionsRunInlineInAOneThreadFactorization) {
  const OmpSettings saved;
  omp_set_num_threads(1);
  const Eigen::SparseMatrix<double> A = grid_matrix(120);
  const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(A.rows(), -1.0, 2.0);
  const auto solve = [&](bool inline_regions, long& regions) {
    std::optional<ipsph::InlineParallelRegions> scope;
    if (inline_regions) scope.emplace();
    omp_set_max_active_levels(0);
    const long before = ipsph::InlineParallelRegions::count();
    Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>, Eigen::Lower> llt(A);
    EXPECT_EQ(llt.info(), Eigen::Success);
    const Eigen::VectorXd x = llt.solve(b);
    regions = ipsph::InlineParallelRegions::count() - before;
    omp_set_max_active_levels(saved.levels);
    return x;
  };
  long with_libgomp = 0, inline_regions = 0;
  const Eigen::VectorXd teams = solve(false, with_libgomp);
  const Eigen::VectorXd inlined = solve(true, inline_regions);
  EXPECT_EQ(with_libgomp, 0);
  EXPECT_GT(inline_regions, 100) << "CHOLMOD's regions did not reach the program's GOMP_parallel";
  EXPECT_EQ(teams, inlined);
  EXPECT_LT((A * inlined - b).norm(), 1e-10 * b.norm());
  // SparseCholesky's one-thread factorizations take that path, and close the scope again.
  const long before = ipsph::InlineParallelRegions::count();
  ipsph::SparseCholesky cholesky;
  ipsph::LinearSolveTimings timings;
  EXPECT_TRUE(cholesky.factorize(A, timings));
  EXPECT_FALSE(ipsph::InlineParallelRegions::active());
  EXPECT_GT(ipsph::InlineParallelRegions::count(), before + 100);
  EXPECT_LT((cholesky.solve(b) - inlined).norm(), 1e-12 * inlined.norm());
}

/// Called by each thread of a team of two, a factorization is still right: the scope does not
/// take effect there (a region body run inline would see the outer team and do half a loop).
TEST(InlineRegions, AFactorizationInsideATeamOfTwoIsRight) {
  const OmpSettings saved;
  omp_set_dynamic(0);
  omp_set_max_active_levels(1);
  const Eigen::SparseMatrix<double> A = grid_matrix(120);
  const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(A.rows(), -1.0, 2.0);
  double residual[2] = {1, 1};
  bool factorized[2] = {false, false}, scoped[2] = {true, true};
  int team = 0;
#pragma omp parallel num_threads(2)
  {
    const int me = omp_get_thread_num();
#pragma omp single
    team = omp_get_num_threads();
    {
      const ipsph::InlineParallelRegions scope;
      scoped[me] = ipsph::InlineParallelRegions::active();
    }
    ipsph::SparseCholesky cholesky;
    ipsph::LinearSolveTimings timings;
    factorized[me] = cholesky.factorize(A, timings);
    if (factorized[me]) residual[me] = (A * cholesky.solve(b) - b).norm() / b.norm();
  }
  for (int t = 0; t < team; ++t) {
    EXPECT_FALSE(scoped[t]) << "thread " << t;
    EXPECT_TRUE(factorized[t]) << "thread " << t;
    EXPECT_LT(residual[t], 1e-10) << "thread " << t;
  }
}

}  // namespace
