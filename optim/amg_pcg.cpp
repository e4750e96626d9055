#include "optim/amg_pcg.hpp"

#include <mpi.h>

#include <HYPRE.h>
#include <HYPRE_krylov.h>
#include <HYPRE_parcsr_ls.h>
#include <_hypre_parcsr_ls.h>
#include <chrono>
#include <numeric>
#include <stdexcept>
#include <string>
#include <vector>

#include "optim/parallel_runtime.hpp"
#include "optim/stopwatch.hpp"

namespace ipsph {

namespace {

using Clock = StopwatchClock;

void check(HYPRE_Int error, const char* what) {
  if (error == 0) return;
  HYPRE_ClearAllErrors();
  throw std::runtime_error(std::string("hypre: ") + what + " failed (error " + std::to_string(error) + ")");
}

/// Owns one hypre object: destroys it at scope exit.
template <typename Handle, HYPRE_Int (*destroy)(Handle)>
class Owned {
 public:
  Owned() = default;
  ~Owned() {
    if (handle) destroy(handle);
  }
  Owned(const Owned&) = delete;
  Owned& operator=(const Owned&) = delete;
  Handle handle = nullptr;
};
using IjMatrix = Owned<HYPRE_IJMatrix, HYPRE_IJMatrixDestroy>;
using IjVector = Owned<HYPRE_IJVector, HYPRE_IJVectorDestroy>;
using Amg = Owned<HYPRE_Solver, HYPRE_BoomerAMGDestroy>;
using Pcg = Owned<HYPRE_Solver, HYPRE_ParCSRPCGDestroy>;

/// A in ParCSR form, rows [0, n) on this rank.
HYPRE_ParCSRMatrix fill(IjMatrix& ij, const Eigen::SparseMatrix<double>& A) {
  const int n = static_cast<int>(A.rows());
  check(HYPRE_IJMatrixCreate(MPI_COMM_WORLD, 0, n - 1, 0, n - 1, &ij.handle), "IJMatrixCreate");
  HYPRE_IJMatrixSetObjectType(ij.handle, HYPRE_PARCSR);
  std::vector<HYPRE_Int> counts(n);
  std::vector<HYPRE_BigInt> rows(n), columns(A.innerIndexPtr(), A.innerIndexPtr() + A.nonZeros());
  for (int r = 0; r < n; ++r) counts[r] = A.outerIndexPtr()[r + 1] - A.outerIndexPtr()[r];
  std::iota(rows.begin(), rows.end(), 0);
  check(HYPRE_IJMatrixSetRowSizes(ij.handle, counts.data()), "IJMatrixSetRowSizes");
  check(HYPRE_IJMatrixInitialize(ij.handle), "IJMatrixInitialize");
  // Column j of the symmetric A is its row j.
  check(HYPRE_IJMatrixSetValues(ij.handle, n, counts.data(), rows.data(), columns.data(), A.valuePtr()),
        "IJMatrixSetValues");
  check(HYPRE_IJMatrixAssemble(ij.handle), "IJMatrixAssemble");
  void* object = nullptr;
  HYPRE_IJMatrixGetObject(ij.handle, &object);
  return static_cast<HYPRE_ParCSRMatrix>(object);
}

/// v in ParVector form.
HYPRE_ParVector fill(IjVector& ij, const Eigen::VectorXd& v, const std::vector<HYPRE_BigInt>& indices) {
  const HYPRE_Int n = static_cast<HYPRE_Int>(v.size());
  check(HYPRE_IJVectorCreate(MPI_COMM_WORLD, 0, n - 1, &ij.handle), "IJVectorCreate");
  HYPRE_IJVectorSetObjectType(ij.handle, HYPRE_PARCSR);
  check(HYPRE_IJVectorInitialize(ij.handle), "IJVectorInitialize");
  check(HYPRE_IJVectorSetValues(ij.handle, n, indices.data(), v.data()), "IJVectorSetValues");
  check(HYPRE_IJVectorAssemble(ij.handle), "IJVectorAssemble");
  void* object = nullptr;
  HYPRE_IJVectorGetObject(ij.handle, &object);
  return static_cast<HYPRE_ParVector>(object);
}

/// BoomerAMG as a preconditioner: one V-cycle, HMIS coarsening with extended+i interpolation
/// (hypre's recommendation for unstructured problems), below aggressive coarsening with multipass
/// interpolation on the top levels (AmgPcgSettings), and l1-scaled symmetric hybrid Gauss-Seidel
/// so that the preconditioner stays symmetric, as CG needs. (On one rank and Debian's hypre,
/// which has no OpenMP, l1 scaling changes nothing; across MPI ranks it keeps the hybrid
/// smoother convergent.) Without the aggressive level, HMIS halved the rows per level while the
/// entries per row grew from 32 to 121: the coarse levels held 2.5x the entries of S, and the
/// smoother's sweeps over them set the cost of a CG iteration.
void configure(Amg& amg, const AmgPcgSettings& settings) {
  check(HYPRE_BoomerAMGCreate(&amg.handle), "BoomerAMGCreate");
  HYPRE_Solver solver = amg.handle;
  HYPRE_BoomerAMGSetPrintLevel(solver, 0);
  HYPRE_BoomerAMGSetMaxIter(solver, 1);
  HYPRE_BoomerAMGSetTol(solver, 0.0);
  HYPRE_BoomerAMGSetCoarsenType(solver, 10);
  HYPRE_BoomerAMGSetInterpType(solver, 6);
  HYPRE_BoomerAMGSetPMaxElmts(solver, 4);
  HYPRE_BoomerAMGSetAggNumLevels(solver, settings.aggressive_levels);
  HYPRE_BoomerAMGSetAggInterpType(solver, 4);  // multipass (hypre 2.26's default, pinned)
  HYPRE_BoomerAMGSetRelaxType(solver, 8);
  HYPRE_BoomerAMGSetNumSweeps(solver, 1);
  HYPRE_BoomerAMGSetStrongThreshold(solver, settings.strong_threshold);
}

void configure(Pcg& pcg, const AmgPcgSettings& settings, const Amg& amg) {
  check(HYPRE_ParCSRPCGCreate(MPI_COMM_WORLD, &pcg.handle), "ParCSRPCGCreate");
  HYPRE_Solver solver = pcg.handle;
  HYPRE_PCGSetMaxIter(solver, settings.max_iterations);
  HYPRE_PCGSetTol(solver, 0.0);  // the absolute tolerance alone decides
  HYPRE_PCGSetAbsoluteTol(solver, settings.absolute_tolerance);
  HYPRE_PCGSetTwoNorm(solver, 1);
  HYPRE_PCGSetPrintLevel(solver, 0);
  HYPRE_ParCSRPCGSetPrecond(solver, HYPRE_BoomerAMGSolve, HYPRE_BoomerAMGSetup, amg.handle);
}

}  // namespace

AmgPcgReport solve_amg_pcg(const Eigen::SparseMatrix<double>& A, const Eigen::VectorXd& b,
                           Eigen::VectorXd& x, const AmgPcgSettings& settings) {
  if (!(settings.absolute_tolerance > 0)) throw std::invalid_argument("AMG-PCG needs a tolerance > 0");
  if (settings.aggressive_levels < 0)
    throw std::invalid_argument("AMG-PCG needs aggressive_levels >= 0");
  ensure_parallel_runtime();
  int ranks = 1;
  MPI_Comm_size(MPI_COMM_WORLD, &ranks);
  if (ranks != 1)  // every rank would claim all rows
    throw std::runtime_error("the pcg linear solve runs on one MPI rank (not distributed yet)");
  AmgPcgReport report;
  auto start = Clock::now();
  std::vector<HYPRE_BigInt> indices(b.size());
  std::iota(indices.begin(), indices.end(), 0);
  IjMatrix ij_matrix;
  IjVector ij_rhs, ij_solution;
  const HYPRE_ParCSRMatrix matrix = fill(ij_matrix, A);
  const HYPRE_ParVector rhs = fill(ij_rhs, b, indices), solution = fill(ij_solution, x, indices);
  Amg amg;
  Pcg pcg;
  configure(amg, settings);
  configure(pcg, settings, amg);
  check(HYPRE_ParCSRPCGSetup(pcg.handle, matrix, rhs, solution), "PCG setup");
  report.setup_s = seconds_since(start);
  // The hierarchy's sizes from hypre's own AMG data (its internal header: the public
  // HYPRE_BoomerAMGGetGridHierarchy of hypre 2.26 leaks a work array at every call).
  const auto* data = static_cast<const hypre_ParAMGData*>(static_cast<void*>(amg.handle));
  for (int l = 0; l < hypre_ParAMGDataNumLevels(data); ++l)
    report.level_rows.push_back(
        static_cast<int>(hypre_ParCSRMatrixGlobalNumRows(hypre_ParAMGDataAArray(data)[l])));

  start = Clock::now();
  // A solve that stops at the iteration cap returns an error flag: reported, not thrown.
  HYPRE_ParCSRPCGSolve(pcg.handle, matrix, rhs, solution);
  HYPRE_ClearAllErrors();
  HYPRE_Int iterations = 0, converged = 0;
  HYPRE_PCGGetNumIterations(pcg.handle, &iterations);
  HYPRE_PCGGetConverged(pcg.handle, &converged);
  check(HYPRE_IJVectorGetValues(ij_solution.handle, static_cast<HYPRE_Int>(x.size()), indices.data(), x.data()),
        "IJVectorGetValues");
  report.iterations = iterations;
  report.residual_norm = (b - A * x).norm();
  report.converged = converged != 0 || report.residual_norm <= settings.absolute_tolerance;
  report.solve_s = seconds_since(start);
  return report;
}

}  // namespace ipsph
