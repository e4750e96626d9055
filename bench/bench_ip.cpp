// Benchmarks of one Newton iteration of the IP solver, by part: neighbours and densities,
// gradient + Hessian assembly, factorization (full H and Schur S), solve, one line-search
// energy evaluation; and of the Schur path's parts alone: forming S, factorizing S, solving it
// by AMG-preconditioned CG (the pcg path), solving a later iterate's S on an earlier factorization. 2D at 10^3, 10^4, 10^5 particles; 3D at 10^3, 10^4
// (10^5 full H in 3D does not fit a laptop: docs/design.md §2b). Every particle is compressed
// (the expensive case).
// Run: ./build/ipsph_bench --benchmark_filter=Ip
#include <benchmark/benchmark.h>

#include <cmath>
#include <limits>
#include <numeric>

#include "bench/bench_common.hpp"
#include "energy/incremental_potential.hpp"
#include "optim/amg_pcg.hpp"
#include "optim/linear_solver.hpp"
#include "optim/parallel_runtime.hpp"
#include "optim/pcg_step.hpp"

namespace ipsph {

namespace {

template <int Dim>
struct NewtonFixture {
  World<Dim> world;
  IncrementalPotential<Dim> potential;
  Points<Dim> x;
  StructuredHessian hessian;
  Eigen::VectorXd gradient;

  explicit NewtonFixture(int n)
      : world(bench::water_block<Dim>(n)), potential(world, PotentialSettings{}) {
    potential.begin_step(world.fluid.position, Points<Dim>::Zero(Dim, world.fluid.size()), 0.002, 0.002);
    x = bench::squeezed(world, 0.999);
    potential.gradient(x, gradient);
    potential.hessian(x, hessian);
  }
};

}  // namespace

template <int Dim>
void BM_IpNeighborsAndDensity(benchmark::State& state) {
  NewtonFixture<Dim> f(static_cast<int>(state.range(0)));
  ParticleState<Dim> s(f.world);
  for (auto _ : state) s.update(f.x);
  state.counters["particles"] = f.world.fluid.size();
}

template <int Dim>
void BM_IpAssembly(benchmark::State& state) {
  NewtonFixture<Dim> f(static_cast<int>(state.range(0)));
  StructuredHessian parts;
  Eigen::VectorXd g;
  for (auto _ : state) {
    f.potential.gradient(f.x, g);
    f.potential.hessian(f.x, parts);
    benchmark::DoNotOptimize(parts.rows.valuePtr());
  }
  state.counters["particles"] = f.world.fluid.size();
  state.counters["active_rows"] = static_cast<double>(parts.rows.rows());
}

template <int Dim, class StepSolver>
void BM_IpFactorizeAndSolve(benchmark::State& state) {
  NewtonFixture<Dim> f(static_cast<int>(state.range(0)));
  StepSolver solver;
  LinearSolveTimings timings;
  const Eigen::VectorXd rhs = -f.gradient;
  Eigen::VectorXd multipliers;
  for (auto _ : state) {
    solver.begin_minimization(0.0);  // each solve its own minimization: a factorization each
    Eigen::VectorXd p = solver.solve(f.hessian, rhs, &multipliers, timings);
    benchmark::DoNotOptimize(p.data());
  }
  const double iterations = static_cast<double>(state.iterations());
  state.counters["particles"] = f.world.fluid.size();
  state.counters["factorize_ms"] = 1e3 * timings.factorization_s / iterations;
  state.counters["solve_ms"] = 1e3 * timings.solve_s / iterations;
  state.counters["matrix_size"] = timings.last_size;
  state.counters["nnz_per_row"] = 2.0 * timings.last_nonzeros / std::max(1, timings.last_size);
}

/// Forming S = W_a^{-1} + R_a B^{-1} R_a^T alone; range(1) = 1: on the pattern of the previous
/// iteration (values refilled in place), 0: pattern built afresh every time.
template <int Dim>
void BM_IpSchurFormation(benchmark::State& state) {
  NewtonFixture<Dim> f(static_cast<int>(state.range(0)));
  const bool reuse = state.range(1) != 0;
  SchurSystem system;
  for (auto _ : state) {
    if (!reuse) system = SchurSystem();
    form_schur_system(f.hessian, system);
    benchmark::DoNotOptimize(system.S.valuePtr());
  }
  state.counters["particles"] = f.world.fluid.size();
  state.counters["unknowns"] = system.size();
  // Entries per row of the whole S (stored as its lower triangle).
  state.counters["nnz_per_row"] =
      static_cast<double>(2 * system.S.nonZeros() - system.size()) / std::max(1, system.size());
}

/// The numeric Cholesky of S alone (symbolic analysis reused, as on an unchanged pattern).
/// Second argument: 1 the default ordering (METIS where it wins), 0 AMD only.
template <int Dim>
void BM_IpSchurFactorization(benchmark::State& state) {
  NewtonFixture<Dim> f(static_cast<int>(state.range(0)));
  SchurSystem system;
  form_schur_system(f.hessian, system);
  SparseCholesky cholesky;
  if (state.range(1) == 0) cholesky.nested_dissection_above = std::numeric_limits<double>::infinity();
  LinearSolveTimings timings;
  cholesky.factorize(system.S, timings);  // the analysis, outside the timed loop
  for (auto _ : state) benchmark::DoNotOptimize(cholesky.factorize(system.S, timings));
  state.counters["unknowns"] = system.size();
  state.counters["analyses"] = timings.analyses;
  state.counters["nested_dissection"] = timings.nested_dissection_orderings;
}

/// The iterative path's solve of S lambda = R_a B^-1 rhs alone: the AMG setup and CG from a cold
/// start, at the pcg path's default stop (RMS row residual 1e-6). Second argument: BoomerAMG's
/// levels of aggressive coarsening (1 the default, 0 the plain HMIS hierarchy), or 2: the default
/// hierarchy kept from a solve before the timed loop (AmgPcgSolver, as the pcg path keeps it
/// while S's rows stay), so that only the copy into hypre and CG are timed.
template <int Dim>
void BM_IpPcgSolve(benchmark::State& state) {
  NewtonFixture<Dim> f(static_cast<int>(state.range(0)));
  SchurSystem system;
  form_schur_system(f.hessian, system);
  const Eigen::VectorXd b = schur_rhs(system, -f.gradient);
  AmgPcgSettings settings;
  settings.absolute_tolerance = 1e-6 * std::sqrt(static_cast<double>(system.size()));
  settings.preconditioner_drop = pcg_preconditioner_drop(Dim);  // the pcg path's
  const bool kept = state.range(1) == 2;
  settings.aggressive_levels = kept ? 1 : static_cast<int>(state.range(1));
  settings.reuse_hierarchy = kept;
  AmgPcgReport total, last;
  ensure_parallel_runtime();  // MPI's start, once per process, outside the timed loop
  const Eigen::SparseMatrix<double> S = whole_schur_matrix(system);
  std::vector<int> rows(system.size());
  std::iota(rows.begin(), rows.end(), 0);
  AmgPcgSolver solver;
  if (kept) {
    Eigen::VectorXd lambda = Eigen::VectorXd::Zero(system.size());
    solver.solve(S, rows, b, lambda, settings);
  }
  for (auto _ : state) {
    Eigen::VectorXd lambda = Eigen::VectorXd::Zero(system.size());
    const AmgPcgReport report = solver.solve(S, rows, b, lambda, settings);
    if (kept && !report.reused_hierarchy) {
      state.SkipWithError("the hierarchy was not kept");
      break;
    }
    if (!report.converged) {
      state.SkipWithError("CG did not converge");
      break;
    }
    last = report;
    total.iterations += report.iterations;
    total.setup_s += report.setup_s;
    total.solve_s += report.solve_s;
    benchmark::DoNotOptimize(lambda.data());
  }
  const double iterations = static_cast<double>(state.iterations());
  state.counters["unknowns"] = system.size();
  state.counters["cg_iterations"] = total.iterations / iterations;
  state.counters["setup_ms"] = 1e3 * total.setup_s / iterations;
  state.counters["cg_ms"] = 1e3 * total.solve_s / iterations;
  state.counters["levels"] = static_cast<double>(last.level_rows.size());
  if (last.level_rows.size() > 1)
    state.counters["coarse_rows_ratio"] = static_cast<double>(last.level_rows[1]) / last.level_rows[0];
}

/// A Newton iteration's solve on the previous iterate's factorization (SchurCholeskyStep's
/// reuse): the Schur system at x + p/2 (p the Newton step at x) solved by CG preconditioned with
/// the factorization at x. Second argument: 0 the default budget (which may not try: the solve
/// then factorizes), 1 a budget that always tries. Compare its time with
/// BM_IpSchurFactorization's and BM_IpFactorizeAndSolve's.
template <int Dim>
void BM_IpSchurReusedSolve(benchmark::State& state) {
  NewtonFixture<Dim> f(static_cast<int>(state.range(0)));
  LinearSolveSettings settings;
  if (state.range(1) == 1) settings.reuse_budget = 1e6;
  SchurCholeskyStep solver(settings);
  LinearSolveTimings timings;
  solver.begin_minimization(0.0);
  const Eigen::VectorXd p = solver.solve(f.hessian, -f.gradient, nullptr, timings);
  const Points<Dim> moved = f.x + 0.5 * Eigen::Map<const Points<Dim>>(p.data(), Dim, f.world.fluid.size());
  StructuredHessian later;
  Eigen::VectorXd later_gradient;
  f.potential.gradient(moved, later_gradient);
  f.potential.hessian(moved, later);
  LinearSolveTimings reused;
  for (auto _ : state) {
    state.PauseTiming();
    solver.begin_minimization(0.0);
    solver.solve(f.hessian, -f.gradient, nullptr, timings);  // the earlier iterate's factorization
    state.ResumeTiming();
    benchmark::DoNotOptimize(solver.solve(later, -later_gradient, nullptr, reused).data());
  }
  const double iterations = static_cast<double>(state.iterations());
  state.counters["unknowns"] = static_cast<double>(later.rows.rows());
  state.counters["reused"] = reused.reused_solves / iterations;
  state.counters["cg_iterations"] = static_cast<double>(reused.reuse_cg_iterations) / iterations;
  state.counters["factorizations"] = reused.factorizations / iterations;
}

template <int Dim>
void BM_IpLineSearchEvaluation(benchmark::State& state) {
  NewtonFixture<Dim> f(static_cast<int>(state.range(0)));
  Points<Dim> trial = f.x;
  double sign = 1;
  for (auto _ : state) {
    trial(0, 0) += sign * 1e-9;  // a new point each time: neighbours and densities rebuilt
    sign = -sign;
    benchmark::DoNotOptimize(f.potential.value(trial));
  }
  state.counters["particles"] = f.world.fluid.size();
}

#define IPSPH_IP_BENCH(Dim, ...)                                                              \
  BENCHMARK(BM_IpNeighborsAndDensity<Dim>)->__VA_ARGS__->Unit(benchmark::kMillisecond);      \
  BENCHMARK(BM_IpAssembly<Dim>)->__VA_ARGS__->Unit(benchmark::kMillisecond);                 \
  BENCHMARK(BM_IpFactorizeAndSolve<Dim, SchurCholeskyStep>)->__VA_ARGS__->Unit(benchmark::kMillisecond); \
  BENCHMARK(BM_IpFactorizeAndSolve<Dim, FullCholeskyStep>)->__VA_ARGS__->Unit(benchmark::kMillisecond);  \
  BENCHMARK(BM_IpLineSearchEvaluation<Dim>)->__VA_ARGS__->Unit(benchmark::kMillisecond)

IPSPH_IP_BENCH(2, Arg(1000)->Arg(10000)->Arg(100000));
IPSPH_IP_BENCH(3, Arg(1000)->Arg(10000));

#define IPSPH_SCHUR_BENCH(Dim, ...)                                                                   \
  BENCHMARK(BM_IpSchurFormation<Dim>)->ArgsProduct({{__VA_ARGS__}, {0, 1}})->Unit(benchmark::kMillisecond); \
  BENCHMARK(BM_IpSchurFactorization<Dim>)->ArgsProduct({{__VA_ARGS__}, {0, 1}})->Unit(benchmark::kMillisecond); \
  BENCHMARK(BM_IpPcgSolve<Dim>)->ArgsProduct({{__VA_ARGS__}, {0, 1, 2}})->Unit(benchmark::kMillisecond); \
  BENCHMARK(BM_IpSchurReusedSolve<Dim>)->ArgsProduct({{__VA_ARGS__}, {0, 1}})->Unit(benchmark::kMillisecond)

IPSPH_SCHUR_BENCH(2, 1000, 10000, 100000);
IPSPH_SCHUR_BENCH(3, 1000, 10000);

}  // namespace ipsph
