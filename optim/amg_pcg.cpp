#include "optim/amg_pcg.hpp"

#include <mpi.h>

#include <HYPRE.h>
#include <HYPRE_krylov.h>
#include <HYPRE_parcsr_ls.h>
#include <_hypre_parcsr_ls.h>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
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
using ParCsr = Owned<HYPRE_ParCSRMatrix, HYPRE_ParCSRMatrixDestroy>;
using IjVector = Owned<HYPRE_IJVector, HYPRE_IJVectorDestroy>;
using Amg = Owned<HYPRE_Solver, HYPRE_BoomerAMGDestroy>;
using Pcg = Owned<HYPRE_Solver, HYPRE_ParCSRPCGDestroy>;

/// A in ParCSR form, rows [0, n) on this rank, written straight into hypre's diagonal block
/// (one rank: there is no off-diagonal block) and put in hypre's order, each row's diagonal
/// entry first, by hypre's own reordering. The IJ interface built the same matrix through two
/// more copies of every entry (4.6 % of a 10^5-particle pcg run in its assembly).
HYPRE_ParCSRMatrix fill(ParCsr& matrix, const Eigen::SparseMatrix<double>& A) {
  if (!A.isCompressed()) throw std::logic_error("AMG-PCG: the matrix must be compressed");
  const int n = static_cast<int>(A.rows());
  const int entries = static_cast<int>(A.nonZeros());
  HYPRE_BigInt starts[2] = {0, n};
  hypre_ParCSRMatrix* M = hypre_ParCSRMatrixCreate(MPI_COMM_WORLD, n, n, starts, starts, 0, entries, 0);
  matrix.handle = static_cast<HYPRE_ParCSRMatrix>(static_cast<void*>(M));
  check(hypre_ParCSRMatrixInitialize(M), "ParCSRMatrixInitialize");
  hypre_CSRMatrix* diagonal_block = hypre_ParCSRMatrixDiag(M);
  // Column j of the symmetric A is its row j.
  std::copy(A.outerIndexPtr(), A.outerIndexPtr() + n + 1, hypre_CSRMatrixI(diagonal_block));
  std::copy(A.innerIndexPtr(), A.innerIndexPtr() + entries, hypre_CSRMatrixJ(diagonal_block));
  std::copy(A.valuePtr(), A.valuePtr() + entries, hypre_CSRMatrixData(diagonal_block));
  check(hypre_CSRMatrixReorder(diagonal_block), "CSRMatrixReorder");
  const HYPRE_Int* row = hypre_CSRMatrixI(diagonal_block);
  const HYPRE_Int* column = hypre_CSRMatrixJ(diagonal_block);
  for (int r = 0; r < n; ++r)  // hypre's smoothers divide by the first entry of each row
    if (row[r] == row[r + 1] || column[row[r]] != r)
      throw std::logic_error("AMG-PCG: row " + std::to_string(r) + " has no diagonal entry");
  check(hypre_ParCSRMatrixSetNumNonzeros(M), "ParCSRMatrixSetNumNonzeros");
  check(hypre_MatvecCommPkgCreate(M), "MatvecCommPkgCreate");
  return matrix.handle;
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
/// interpolation on the top levels (AmgPcgSettings), and l1-scaled hybrid Gauss-Seidel, either a
/// forward sweep down and a backward sweep up or the symmetric sweep at both ends, so that the
/// preconditioner stays symmetric, as CG needs. (On one rank and Debian's hypre,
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
  HYPRE_BoomerAMGSetRelaxType(solver, 8);  // the coarsest level keeps hypre's direct solve
  if (settings.split_sweeps) {
    HYPRE_BoomerAMGSetCycleRelaxType(solver, 13, 1);  // down: forward
    HYPRE_BoomerAMGSetCycleRelaxType(solver, 14, 2);  // up: backward, the down sweep's transpose
  }
  HYPRE_BoomerAMGSetNumSweeps(solver, 1);
  HYPRE_BoomerAMGSetStrongThreshold(solver, settings.strong_threshold);
}

/// The preconditioner's own matrix (the filtered S) with its hierarchy: hypre's PCG hands its
/// preconditioner the matrix it iterates on, which these calls replace (hypre 2.26 has no
/// separate preconditioner matrix for PCG).
struct Preconditioner {
  HYPRE_Solver amg = nullptr;
  HYPRE_ParCSRMatrix matrix = nullptr;
  bool kept = false;  // the hierarchy was set up by an earlier solve
};

/// PCG's setup call: the hierarchy on the preconditioner's matrix, unless it is kept.
HYPRE_Int precondition_setup(HYPRE_Solver data, HYPRE_ParCSRMatrix /*iterated*/, HYPRE_ParVector b,
                             HYPRE_ParVector x) {
  auto* p = reinterpret_cast<Preconditioner*>(data);
  return p->kept ? 0 : HYPRE_BoomerAMGSetup(p->amg, p->matrix, b, x);
}

/// PCG's preconditioner: one V-cycle on the preconditioner's matrix.
HYPRE_Int precondition(HYPRE_Solver data, HYPRE_ParCSRMatrix /*iterated*/, HYPRE_ParVector b,
                       HYPRE_ParVector x) {
  auto* p = reinterpret_cast<Preconditioner*>(data);
  return HYPRE_BoomerAMGSolve(p->amg, p->matrix, b, x);
}

void configure(Pcg& pcg, const AmgPcgSettings& settings, Preconditioner& preconditioner) {
  check(HYPRE_ParCSRPCGCreate(MPI_COMM_WORLD, &pcg.handle), "ParCSRPCGCreate");
  HYPRE_Solver solver = pcg.handle;
  HYPRE_PCGSetMaxIter(solver, settings.max_iterations);
  HYPRE_PCGSetTol(solver, 0.0);  // the absolute tolerance alone decides
  HYPRE_PCGSetAbsoluteTol(solver, settings.absolute_tolerance);
  HYPRE_PCGSetTwoNorm(solver, 1);
  HYPRE_PCGSetPrintLevel(solver, 0);
  HYPRE_ParCSRPCGSetPrecond(solver, precondition, precondition_setup,
                            reinterpret_cast<HYPRE_Solver>(&preconditioner));
}

hypre_ParAMGData* amg_data(const Amg& amg) {
  return static_cast<hypre_ParAMGData*>(static_cast<void*>(amg.handle));
}

/// The smoother's l1 norms on the finest level (the l1 Gauss-Seidel divides by them), computed
/// from A as the setup computed them from its own matrix (hypre 2.26: option 4, with the C/F
/// marker where the relaxation is ordered by it). The coarse levels keep theirs.
void refresh_finest_norms(const Amg& amg, HYPRE_ParCSRMatrix A) {
  hypre_ParAMGData* data = amg_data(amg);
  hypre_Vector** norms = hypre_ParAMGDataL1Norms(data);
  if (norms == nullptr || norms[0] == nullptr) return;  // a smoother without them
  HYPRE_Int* marker = nullptr;
  hypre_IntArray** markers = hypre_ParAMGDataCFMarkerArray(data);
  if (hypre_ParAMGDataRelaxOrder(data) && markers != nullptr && markers[0] != nullptr)
    marker = hypre_IntArrayData(markers[0]);
  auto* matrix = static_cast<hypre_ParCSRMatrix*>(static_cast<void*>(A));
  if (hypre_ParCSRMatrixNumRows(matrix) != hypre_VectorSize(norms[0]))
    throw std::logic_error("AMG-PCG: a kept hierarchy's finest level has another size");
  HYPRE_Real* fresh = nullptr;
  check(hypre_ParCSRComputeL1Norms(matrix, 4, marker, &fresh), "ParCSRComputeL1Norms");
  std::copy(fresh, fresh + hypre_VectorSize(norms[0]), hypre_VectorData(norms[0]));
  hypre_TFree(fresh, hypre_ParCSRMatrixMemoryLocation(matrix));
}

/// A kept hierarchy outlives the matrix and vectors of the solve that used it: its finest level
/// must not point at them (the next solve sets its own before any use).
void detach_finest_level(const Amg& amg) {
  hypre_ParAMGData* data = amg_data(amg);
  if (hypre_ParAMGDataAArray(data)) hypre_ParAMGDataAArray(data)[0] = nullptr;
  if (hypre_ParAMGDataFArray(data)) hypre_ParAMGDataFArray(data)[0] = nullptr;
  if (hypre_ParAMGDataUArray(data)) hypre_ParAMGDataUArray(data)[0] = nullptr;
}

}  // namespace

struct AmgPcgSolver::Kept {
  Amg amg;
  std::vector<int> rows;      // the names of the rows it was set up for
  Eigen::VectorXd diagonal;   // the last matrix's diagonal on those rows
  int lowest = 0;             // position[name - lowest]: a name's row in it, or -1
  std::vector<int> position;  // (empty: the names spread too wide for a table)
  // CG iterations of a solve on a fresh hierarchy: the larger of the solve that set it up and
  // the first one on it after (a setup's own right-hand side may be an easy one).
  int reference_iterations = 0;
  int solves = 0;             // on it, the one that set it up included
  int last_iterations = 0;    // CG iterations of the last solve on it
  bool last_converged = true;

  void record(int iterations, bool converged, Eigen::VectorXd finest_diagonal, bool embedded) {
    last_iterations = iterations;
    last_converged = converged;
    diagonal = std::move(finest_diagonal);
    // The reference: the setup's solve and the next, if that was on the same rows (an embedded
    // solve's count is the kept hierarchy's, not a fresh one's).
    if (solves++ < 2 && !embedded) reference_iterations = std::max(reference_iterations, iterations);
  }

  void tabulate() {
    const auto [low, high] = std::minmax_element(rows.begin(), rows.end());
    const long range = static_cast<long>(*high) - *low + 1;
    position.clear();
    if (range > 8 * static_cast<long>(rows.size()) + 1024) return;
    lowest = *low;
    position.assign(range, -1);
    for (size_t k = 0; k < rows.size(); ++k) position[rows[k] - lowest] = static_cast<int>(k);
  }

  /// Each of `names`' row in the hierarchy, when they are its rows less a few, in its order
  /// (strictly increasing positions); false otherwise.
  bool embeds(const std::vector<int>& names, std::vector<int>& at) const {
    if (position.empty() || names.size() >= rows.size()) return false;
    at.resize(names.size());
    int last = -1;
    for (size_t k = 0; k < names.size(); ++k) {
      const long slot = static_cast<long>(names[k]) - lowest;
      if (slot < 0 || slot >= static_cast<long>(position.size()) || position[slot] <= last) return false;
      at[k] = last = position[slot];
    }
    return true;
  }
};

namespace {

/// A on the hierarchy's rows: row k of A becomes row at[k] (at increasing), and a row that has
/// left is decoupled with its last diagonal. Full storage, column-major, sorted columns.
Eigen::SparseMatrix<double> embed(const Eigen::SparseMatrix<double>& A, const std::vector<int>& at,
                                  const Eigen::VectorXd& diagonal) {
  const int n = static_cast<int>(diagonal.size());
  std::vector<int> source(n, -1);
  for (size_t k = 0; k < at.size(); ++k) source[at[k]] = static_cast<int>(k);
  Eigen::SparseMatrix<double> E(n, n);
  E.resizeNonZeros(A.nonZeros() + (n - A.rows()));
  int* outer = E.outerIndexPtr();
  int* inner = E.innerIndexPtr();
  double* value = E.valuePtr();
  int q = 0;
  for (int c = 0; c < n; ++c) {
    outer[c] = q;
    if (source[c] < 0) {
      inner[q] = c, value[q++] = diagonal[c];
      continue;
    }
    for (int p = A.outerIndexPtr()[source[c]]; p < A.outerIndexPtr()[source[c] + 1]; ++p)
      inner[q] = at[A.innerIndexPtr()[p]], value[q++] = A.valuePtr()[p];
  }
  outer[n] = q;
  return E;
}

/// The rows of each level, finest first, from hypre's own AMG data (its internal header: the
/// public HYPRE_BoomerAMGGetGridHierarchy of hypre 2.26 leaks a work array at every call). The
/// finest is given: a kept hierarchy's setup, skipped, does not set it.
std::vector<int> level_rows(const Amg& amg, int finest) {
  const hypre_ParAMGData* data = amg_data(amg);
  std::vector<int> rows{finest};
  for (int l = 1; l < hypre_ParAMGDataNumLevels(data); ++l)
    rows.push_back(static_cast<int>(hypre_ParCSRMatrixGlobalNumRows(hypre_ParAMGDataAArray(data)[l])));
  return rows;
}

}  // namespace

AmgPcgSolver::Fit AmgPcgSolver::fit_of(const std::vector<int>& rows, const AmgPcgSettings& settings,
                                       std::vector<int>& at) const {
  if (!kept_ || !kept_->last_converged ||
      kept_->last_iterations > settings.reuse_growth * std::max(kept_->reference_iterations, 4))
    return Fit::none;
  if (rows == kept_->rows) return Fit::same;
  // The hierarchy's rows less a few that left, in its order: embedded, decoupled there.
  const double left = static_cast<double>(kept_->rows.size()) - static_cast<double>(rows.size());
  if (left <= settings.reuse_changed_rows * static_cast<double>(rows.size()) && kept_->embeds(rows, at))
    return Fit::embedded;
  return Fit::none;
}

Eigen::SparseMatrix<double> preconditioner_matrix(const Eigen::SparseMatrix<double>& A,
                                                  double drop) {
  if (!A.isCompressed()) throw std::logic_error("AMG-PCG: the matrix must be compressed");
  const int n = static_cast<int>(A.cols());
  const Eigen::VectorXd d = A.diagonal();
  const Eigen::VectorXd root = d.cwiseSqrt();
  // One pass, column by column, in compressed storage: by symmetry the entries dropped from
  // column k are those of row k, so k's lumped diagonal is complete when its column is. Each
  // entry is written and kept or overwritten without a branch (about 40 % of S's are dropped,
  // in no pattern a branch predictor learns).
  Eigen::SparseMatrix<double> F(A.rows(), n);
  F.resizeNonZeros(A.nonZeros() + n);  // room for every entry and a missing diagonal in each column
  int* start = F.outerIndexPtr();
  int* row = F.innerIndexPtr();
  double* value = F.valuePtr();
  int kept = 0;
  for (int k = 0; k < n; ++k) {
    start[k] = kept;
    double lumped = d[k];  // plus what is dropped, in the order of the rows
    int diagonal = -1;
    for (int p = A.outerIndexPtr()[k]; p < A.outerIndexPtr()[k + 1]; ++p) {
      const int i = A.innerIndexPtr()[p];
      const double v = A.valuePtr()[p];
      if (i == k) diagonal = kept;
      const bool weak = i != k && std::abs(v) < drop * (root[i] * root[k]);
      row[kept] = i;
      value[kept] = v;
      kept += !weak;
      lumped += weak ? std::abs(v) : 0.0;
    }
    if (diagonal < 0) {  // a column without a diagonal gets one, in row order (A's are ascending)
      diagonal = kept;
      while (diagonal > start[k] && row[diagonal - 1] > k) --diagonal;
      std::copy_backward(row + diagonal, row + kept, row + kept + 1);
      std::copy_backward(value + diagonal, value + kept, value + kept + 1);
      row[diagonal] = k;
      ++kept;
    }
    value[diagonal] = lumped;
  }
  start[n] = kept;
  F.data().resize(kept);  // (shrinks: no copy)
  return F;
}

namespace {

/// The preconditioner's matrix in ParCSR form: A's filtered copy, or `iterated` itself at drop 0.
HYPRE_ParCSRMatrix fill_smoothed(ParCsr& owned, const Eigen::SparseMatrix<double>& A,
                                 HYPRE_ParCSRMatrix iterated, double drop) {
  return drop > 0 ? fill(owned, preconditioner_matrix(A, drop)) : iterated;
}

}  // namespace

AmgPcgSolver::AmgPcgSolver() = default;
AmgPcgSolver::~AmgPcgSolver() = default;
void AmgPcgSolver::forget() { kept_.reset(); }

AmgPcgReport solve_amg_pcg(const Eigen::SparseMatrix<double>& A, const Eigen::VectorXd& b,
                           Eigen::VectorXd& x, const AmgPcgSettings& settings) {
  AmgPcgSettings once = settings;
  once.reuse_hierarchy = false;
  return AmgPcgSolver().solve(A, {}, b, x, once);
}

AmgPcgReport AmgPcgSolver::solve(const Eigen::SparseMatrix<double>& A, const std::vector<int>& rows,
                                 const Eigen::VectorXd& b, Eigen::VectorXd& x, const AmgPcgSettings& settings) {
  if (!(settings.absolute_tolerance > 0)) throw std::invalid_argument("AMG-PCG needs a tolerance > 0");
  if (settings.aggressive_levels < 0)
    throw std::invalid_argument("AMG-PCG needs aggressive_levels >= 0");
  if (!rows.empty() && static_cast<long>(rows.size()) != A.rows())
    throw std::invalid_argument("AMG-PCG: one name per row of A, or none");
  ensure_parallel_runtime();
  int ranks = 1;
  MPI_Comm_size(MPI_COMM_WORLD, &ranks);
  if (ranks != 1)  // every rank would claim all rows
    throw std::runtime_error("the pcg linear solve runs on one MPI rank (not distributed yet)");
  const bool named = settings.reuse_hierarchy && !rows.empty();
  std::vector<int> at;
  const Fit fit = named ? fit_of(rows, settings, at) : Fit::none;
  const bool embedded = fit == Fit::embedded, reuse = fit != Fit::none;
  if (!reuse) kept_.reset();  // before the new matrix is copied: the peak holds one hierarchy
  AmgPcgReport report;
  report.reused_hierarchy = reuse;
  auto start = Clock::now();
  Eigen::SparseMatrix<double> embedded_matrix;
  Eigen::VectorXd embedded_b, embedded_x;
  if (embedded) {
    embedded_matrix = embed(A, at, kept_->diagonal);
    embedded_b.setZero(embedded_matrix.rows());
    embedded_x.setZero(embedded_matrix.rows());
    for (size_t k = 0; k < at.size(); ++k) embedded_b[at[k]] = b[k], embedded_x[at[k]] = x[k];
  }
  const Eigen::SparseMatrix<double>& matrix_in = embedded ? embedded_matrix : A;
  const Eigen::VectorXd& b_in = embedded ? embedded_b : b;
  Eigen::VectorXd& x_in = embedded ? embedded_x : x;
  std::vector<HYPRE_BigInt> indices(b_in.size());
  std::iota(indices.begin(), indices.end(), 0);
  ParCsr owned_matrix;
  IjVector ij_rhs, ij_solution;
  const HYPRE_ParCSRMatrix matrix = fill(owned_matrix, matrix_in);
  ParCsr owned_filtered;
  const HYPRE_ParCSRMatrix smoothed = fill_smoothed(owned_filtered, matrix_in, matrix,
                                                     settings.preconditioner_drop);
  const HYPRE_ParVector rhs = fill(ij_rhs, b_in, indices), solution = fill(ij_solution, x_in, indices);
  // Declared after the matrix and vectors: a hierarchy that is not kept goes before them.
  std::unique_ptr<Kept> fresh;
  if (!reuse) {
    fresh = std::make_unique<Kept>();
    configure(fresh->amg, settings);
  }
  Kept& hierarchy = reuse ? *kept_ : *fresh;
  Pcg pcg;
  Preconditioner preconditioner{hierarchy.amg.handle, smoothed, reuse};
  configure(pcg, settings, preconditioner);
  if (reuse) refresh_finest_norms(hierarchy.amg, smoothed);
  check(HYPRE_ParCSRPCGSetup(pcg.handle, matrix, rhs, solution), "PCG setup");
  report.setup_s = seconds_since(start);
  report.level_rows = level_rows(hierarchy.amg, static_cast<int>(matrix_in.rows()));

  start = Clock::now();
  // A solve that stops at the iteration cap returns an error flag: reported, not thrown.
  HYPRE_ParCSRPCGSolve(pcg.handle, matrix, rhs, solution);
  HYPRE_ClearAllErrors();
  HYPRE_Int iterations = 0, converged = 0;
  HYPRE_PCGGetNumIterations(pcg.handle, &iterations);
  HYPRE_PCGGetConverged(pcg.handle, &converged);
  check(HYPRE_IJVectorGetValues(ij_solution.handle, static_cast<HYPRE_Int>(x_in.size()), indices.data(), x_in.data()),
        "IJVectorGetValues");
  if (embedded)
    for (size_t k = 0; k < at.size(); ++k) x[k] = embedded_x[at[k]];
  report.iterations = iterations;
  report.residual_norm = (b - A * x).norm();
  report.converged = converged != 0 || report.residual_norm <= settings.absolute_tolerance;
  report.solve_s = seconds_since(start);

  if (settings.counts_toward_reuse || !reuse) hierarchy.record(iterations, report.converged, matrix_in.diagonal(), embedded);
  if (named && !reuse) {
    fresh->rows = rows;
    fresh->tabulate();
    kept_ = std::move(fresh);
  }
  if (kept_) detach_finest_level(kept_->amg);
  return report;
}

}  // namespace ipsph
