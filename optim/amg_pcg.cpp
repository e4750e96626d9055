#include "optim/amg_pcg.hpp"

#include <mpi.h>

#include <HYPRE.h>
#include <HYPRE_krylov.h>
#include <HYPRE_parcsr_ls.h>
#include <chrono>
#include <numeric>
#include <stdexcept>
#include <string>
#include <vector>

#include "optim/parallel_runtime.hpp"

namespace ipsph {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

void check(HYPRE_Int error, const char* what) {
  if (error == 0) return;
  HYPRE_ClearAllErrors();
  throw std::runtime_error(std::string("hypre: ") + what + " failed (error " + std::to_string(error) + ")");
}

/// A hypre IJ matrix in ParCSR form, rows [0, n) on this rank.
class IjMatrix {
 public:
  explicit IjMatrix(const Eigen::SparseMatrix<double>& A) {
    const HYPRE_BigInt last = static_cast<HYPRE_BigInt>(A.rows()) - 1;
    check(HYPRE_IJMatrixCreate(MPI_COMM_WORLD, 0, last, 0, last, &ij_), "IJMatrixCreate");
    HYPRE_IJMatrixSetObjectType(ij_, HYPRE_PARCSR);
    const int n = static_cast<int>(A.rows());
    std::vector<HYPRE_Int> counts(n);
    std::vector<HYPRE_BigInt> rows(n), columns(A.innerIndexPtr(), A.innerIndexPtr() + A.nonZeros());
    for (int r = 0; r < n; ++r) counts[r] = A.outerIndexPtr()[r + 1] - A.outerIndexPtr()[r];
    std::iota(rows.begin(), rows.end(), 0);
    check(HYPRE_IJMatrixSetRowSizes(ij_, counts.data()), "IJMatrixSetRowSizes");
    check(HYPRE_IJMatrixInitialize(ij_), "IJMatrixInitialize");
    // Column j of the symmetric A is its row j.
    check(HYPRE_IJMatrixSetValues(ij_, n, counts.data(), rows.data(), columns.data(), A.valuePtr()),
          "IJMatrixSetValues");
    check(HYPRE_IJMatrixAssemble(ij_), "IJMatrixAssemble");
    void* object = nullptr;
    HYPRE_IJMatrixGetObject(ij_, &object);
    parcsr_ = static_cast<HYPRE_ParCSRMatrix>(object);
  }
  ~IjMatrix() { HYPRE_IJMatrixDestroy(ij_); }
  IjMatrix(const IjMatrix&) = delete;
  IjMatrix& operator=(const IjMatrix&) = delete;
  HYPRE_ParCSRMatrix parcsr() const { return parcsr_; }

 private:
  HYPRE_IJMatrix ij_ = nullptr;
  HYPRE_ParCSRMatrix parcsr_ = nullptr;
};

/// A hypre IJ vector in ParVector form holding v.
class IjVector {
 public:
  explicit IjVector(const Eigen::VectorXd& v) : indices_(v.size()) {
    std::iota(indices_.begin(), indices_.end(), 0);
    check(HYPRE_IJVectorCreate(MPI_COMM_WORLD, 0, static_cast<HYPRE_BigInt>(v.size()) - 1, &ij_),
          "IJVectorCreate");
    HYPRE_IJVectorSetObjectType(ij_, HYPRE_PARCSR);
    check(HYPRE_IJVectorInitialize(ij_), "IJVectorInitialize");
    check(HYPRE_IJVectorSetValues(ij_, static_cast<HYPRE_Int>(v.size()), indices_.data(), v.data()),
          "IJVectorSetValues");
    check(HYPRE_IJVectorAssemble(ij_), "IJVectorAssemble");
    void* object = nullptr;
    HYPRE_IJVectorGetObject(ij_, &object);
    par_ = static_cast<HYPRE_ParVector>(object);
  }
  ~IjVector() { HYPRE_IJVectorDestroy(ij_); }
  IjVector(const IjVector&) = delete;
  IjVector& operator=(const IjVector&) = delete;
  HYPRE_ParVector par() const { return par_; }
  void read(Eigen::VectorXd& v) const {
    check(HYPRE_IJVectorGetValues(ij_, static_cast<HYPRE_Int>(v.size()), indices_.data(), v.data()),
          "IJVectorGetValues");
  }

 private:
  std::vector<HYPRE_BigInt> indices_;
  HYPRE_IJVector ij_ = nullptr;
  HYPRE_ParVector par_ = nullptr;
};

/// BoomerAMG as a preconditioner: one V-cycle, HMIS coarsening with extended+i interpolation
/// (hypre's recommendation for unstructured problems), symmetric hybrid Gauss-Seidel so that
/// the preconditioner stays symmetric, as CG needs.
class BoomerAmg {
 public:
  explicit BoomerAmg(double strong_threshold) {
    check(HYPRE_BoomerAMGCreate(&solver_), "BoomerAMGCreate");
    HYPRE_BoomerAMGSetPrintLevel(solver_, 0);
    HYPRE_BoomerAMGSetMaxIter(solver_, 1);
    HYPRE_BoomerAMGSetTol(solver_, 0.0);
    HYPRE_BoomerAMGSetCoarsenType(solver_, 10);
    HYPRE_BoomerAMGSetInterpType(solver_, 6);
    HYPRE_BoomerAMGSetPMaxElmts(solver_, 4);
    HYPRE_BoomerAMGSetRelaxType(solver_, 6);
    HYPRE_BoomerAMGSetNumSweeps(solver_, 1);
    HYPRE_BoomerAMGSetStrongThreshold(solver_, strong_threshold);
  }
  ~BoomerAmg() { HYPRE_BoomerAMGDestroy(solver_); }
  BoomerAmg(const BoomerAmg&) = delete;
  BoomerAmg& operator=(const BoomerAmg&) = delete;
  HYPRE_Solver get() const { return solver_; }

 private:
  HYPRE_Solver solver_ = nullptr;
};

class Pcg {
 public:
  Pcg(const AmgPcgSettings& settings, const BoomerAmg& amg) {
    check(HYPRE_ParCSRPCGCreate(MPI_COMM_WORLD, &solver_), "ParCSRPCGCreate");
    HYPRE_PCGSetMaxIter(solver_, settings.max_iterations);
    HYPRE_PCGSetTol(solver_, 0.0);  // the absolute tolerance alone decides
    HYPRE_PCGSetAbsoluteTol(solver_, settings.absolute_tolerance);
    HYPRE_PCGSetTwoNorm(solver_, 1);
    HYPRE_PCGSetPrintLevel(solver_, 0);
    HYPRE_ParCSRPCGSetPrecond(solver_, HYPRE_BoomerAMGSolve, HYPRE_BoomerAMGSetup, amg.get());
  }
  ~Pcg() { HYPRE_ParCSRPCGDestroy(solver_); }
  Pcg(const Pcg&) = delete;
  Pcg& operator=(const Pcg&) = delete;
  HYPRE_Solver get() const { return solver_; }

 private:
  HYPRE_Solver solver_ = nullptr;
};

}  // namespace

AmgPcgReport solve_amg_pcg(const Eigen::SparseMatrix<double>& A, const Eigen::VectorXd& b,
                           Eigen::VectorXd& x, const AmgPcgSettings& settings) {
  if (!(settings.absolute_tolerance > 0)) throw std::invalid_argument("AMG-PCG needs a tolerance > 0");
  ensure_parallel_runtime();
  AmgPcgReport report;
  auto start = Clock::now();
  const IjMatrix matrix(A);
  const IjVector rhs(b), solution(x);
  const BoomerAmg amg(settings.strong_threshold);
  const Pcg pcg(settings, amg);
  HYPRE_Solver solver = pcg.get();
  check(HYPRE_ParCSRPCGSetup(solver, matrix.parcsr(), rhs.par(), solution.par()), "PCG setup");
  report.setup_s = seconds_since(start);

  start = Clock::now();
  // A solve that stops at the iteration cap returns an error flag: reported, not thrown.
  HYPRE_ParCSRPCGSolve(solver, matrix.parcsr(), rhs.par(), solution.par());
  HYPRE_ClearAllErrors();
  HYPRE_Int iterations = 0, converged = 0;
  HYPRE_PCGGetNumIterations(solver, &iterations);
  HYPRE_PCGGetConverged(solver, &converged);
  solution.read(x);
  report.iterations = iterations;
  report.residual_norm = (b - A * x).norm();
  report.converged = converged != 0 || report.residual_norm <= settings.absolute_tolerance;
  report.solve_s = seconds_since(start);
  return report;
}

}  // namespace ipsph
