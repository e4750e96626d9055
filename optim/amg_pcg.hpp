#pragma once
// Conjugate gradients preconditioned by algebraic multigrid (hypre's BoomerAMG, one V-cycle
// per CG iteration) for a sparse SPD matrix: the solver of the iterative Newton step
// (optim/pcg_step.hpp). hypre's objects live only inside one call (RAII in amg_pcg.cpp).
//
// One MPI rank owns every row today, and the matrices are written straight into hypre's
// diagonal block; a distributed run would hand each rank its block of rows through the IJ
// interface (row ranges, off-diagonal blocks), which the one-rank copy skips.

#include <Eigen/Sparse>
#include <memory>
#include <vector>

namespace ipsph {

struct AmgPcgSettings {
  double absolute_tolerance = 0;  // stop at |b - A x|_2 <= this (> 0)
  int max_iterations = 500;
  // BoomerAMG's strength of connection: on the plain HMIS hierarchy 0.8 measured 11-14 CG
  // iterations per solve on the 12 800-particle dam break, 0.25 (hypre's 2D default) 60-140,
  // 0.5 22-27; with aggressive coarsening 0.5 took 72 against 35 at 0.8 on the 2D scaling
  // state at 99 681 particles (docs/performance.md, "Iterative path").
  double strong_threshold = 0.8;
  // Levels of aggressive coarsening at the top of the hierarchy (hypre's AggNumLevels, >= 0).
  // 1 cut the operator complexity from 3.5-3.9 to 1.4-1.5 and the time per CG iteration about
  // 3x on the 2D scaling states at 10^4-10^5 rows; CG then takes from 2 fewer to 8 more
  // iterations per solve in 2D (12 more in 3D). 0 is the plain HMIS hierarchy.
  int aggressive_levels = 1;
  // The smoother: true, one forward l1 hybrid Gauss-Seidel sweep going down the V-cycle and one
  // backward sweep coming up (hypre's relax 13 and 14), so that the cycle stays symmetric with
  // half the finest-level sweeps; false, the symmetric sweep (forward then backward, relax 8) at
  // both ends. On the 2D scaling state at 10^5 rows the split cycle took 28 CG iterations
  // against 23 in 0.42 s against 0.53-0.75 s (docs/performance.md, "Iterative path").
  bool split_sweeps = true;
  // The preconditioner's matrix (preconditioner_matrix below; 0: A itself). CG iterates on A
  // either way. S of the 2D scaling state at 10^4 rows has 31 off-diagonal entries per row, 37 %
  // of them below 1e-3 of their diagonals (pairs near 2 r_s that share only the edges of two
  // supports): at 0.01 a CG iteration's smoothing and residual run on about 60 % of the entries,
  // for the same CG iterations or one or two more; 3e-2 took 150 CG iterations against 30 (2D,
  // 10^4 rows), so 0.01 keeps a factor of 3 from that edge (docs/performance.md). A 3D S (about
  // 270 entries per row) takes 0.1: the pcg path sets it by dimension (pcg_preconditioner_drop,
  // optim/pcg_step.hpp).
  double preconditioner_drop = 0.01;
  // AmgPcgSolver only: keep the hierarchy for the next solve on the same rows, and set up
  // afresh after a solve on a kept one took more than reuse_growth times the CG iterations of
  // the first two solves on it (the larger, the second only if on the same rows; at least 4). 1.25: on the 2D scaling state at 10^5
  // rows a setup costs about as much as 6 CG iterations of about 20 (docs/performance.md).
  bool reuse_hierarchy = false;
  double reuse_growth = 1.25;
  // ... and on those rows less some that left, at most this fraction of the new rows (the left
  // rows are then decoupled rows of the hierarchy's finest level).
  double reuse_changed_rows = 0.02;
  // AmgPcgSolver only: false for a solve on a system near the last one (the same rows, a few
  // diagonals changed: PcgStep::solve_switched), which runs on the kept hierarchy like any
  // other but leaves its record (iteration counts, diagonal) as the last full solve left it.
  bool counts_toward_reuse = true;
};

struct AmgPcgReport {
  int iterations = 0;
  bool converged = false;
  double residual_norm = 0;  // |b - A x|_2 at the end
  double setup_s = 0;        // copying A into hypre and the AMG hierarchy
  double solve_s = 0;        // the CG iterations
  std::vector<int> level_rows;  // rows of each level of the AMG hierarchy, finest first
  bool reused_hierarchy = false;  // the V-cycles ran on a hierarchy set up by an earlier solve
};

/// The matrix the preconditioner is set up on and smooths with (AmgPcgSettings::
/// preconditioner_drop): A without its off-diagonal entries below drop x sqrt(a_ii a_jj), the
/// magnitude of each dropped entry added to both of its diagonals. That is A plus a sum of
/// positive semidefinite pair terms |a| (e_i e_i^T + e_j e_j^T) - a (e_i e_j^T + e_j e_i^T), so
/// it is SPD whenever A is, and x^T F x >= x^T A x. A is symmetric in full storage.
Eigen::SparseMatrix<double> preconditioner_matrix(const Eigen::SparseMatrix<double>& A,
                                                  double drop);

/// Solves A x = b; x holds the start on entry (a warm start), the result on return. A is
/// symmetric in full storage (column-major: by symmetry its columns are its rows). Not
/// converging within max_iterations is reported, not thrown; a hypre failure throws
/// std::runtime_error.
AmgPcgReport solve_amg_pcg(const Eigen::SparseMatrix<double>& A, const Eigen::VectorXd& b,
                           Eigen::VectorXd& x, const AmgPcgSettings& settings);

/// AMG-preconditioned CG that may keep its hierarchy from one solve to the next
/// (AmgPcgSettings::reuse_hierarchy): a later solve whose rows carry the same names, in the same
/// order, runs its V-cycles on the kept coarse levels and interpolation, with its own matrix on
/// the finest level (smoother, residuals, and the smoother's l1 norms recomputed from it). That
/// is still a symmetric positive definite preconditioner of the new matrix, only a less exact
/// one; CG's stop is the same. Without names (empty `rows`), or once the rows or their order
/// differ, or after a solve that stopped at the cap or took too many iterations, it sets up
/// afresh, which is what solve_amg_pcg does at every call.
class AmgPcgSolver {
 public:
  AmgPcgSolver();
  ~AmgPcgSolver();
  AmgPcgSolver(const AmgPcgSolver&) = delete;
  AmgPcgSolver& operator=(const AmgPcgSolver&) = delete;

  /// As solve_amg_pcg; `rows` names A's rows (one tag each) across solves, or is empty.
  AmgPcgReport solve(const Eigen::SparseMatrix<double>& A, const std::vector<int>& rows,
                     const Eigen::VectorXd& b, Eigen::VectorXd& x, const AmgPcgSettings& settings);
  /// The next solve sets up afresh.
  void forget();
  bool holds_hierarchy() const { return kept_ != nullptr; }

 public:
  struct Kept;  // the hierarchy and the rows it was set up for (amg_pcg.cpp)

 private:
  enum class Fit { none, same, embedded };
  /// How the kept hierarchy fits a solve on `rows`: not (set up afresh), on the same rows, or
  /// on its rows less a few (`at`: each row's row in the hierarchy).
  Fit fit_of(const std::vector<int>& rows, const AmgPcgSettings& settings, std::vector<int>& at) const;

  std::unique_ptr<Kept> kept_;
};

}  // namespace ipsph
