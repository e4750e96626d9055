#pragma once
// Solving H p = -g for a StructuredHessian, behind one small interface so that another
// solver (an iterative one, or a distributed one) can take its place.
//
//  - FullCholeskyStep assembles H = B + R^T W R + extra and factorizes it with CHOLMOD
//    (supernodal LL^T), reusing the symbolic analysis while the pattern does not change.
//  - SchurCholeskyStep uses the Woodbury identity (docs/design.md §2b, optim/schur_system.hpp):
//    one unknown per active row; S is factorized with CHOLMOD. Requires extra = 0.
//  - PcgStep (optim/pcg_step.hpp) solves the same reduced system by AMG-preconditioned CG.

#include <Eigen/CholmodSupport>
#include <Eigen/Sparse>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "optim/problem.hpp"
#include "optim/schur_system.hpp"

namespace ipsph {

struct LinearSolveTimings {
  double factorization_s = 0;  // forming the matrix (H or S) and factorizing it
  double solve_s = 0;          // right-hand sides, triangular solves, back-substitution
  int analyses = 0;            // symbolic analyses (pattern changes)
  int orderings = 0;           // of those: with a fresh ordering
  int nested_dissection_orderings = 0;  // ... of which METIS's won over AMD's
  int carried_orderings = 0;   // ... with the previous ordering carried over a change of size
  double analysis_s = 0;       // of factorization_s: time in symbolic analyses
  int factorizations = 0;
  long last_nonzeros = 0;      // nonzeros of the last factorized matrix (one triangle + diag)
  int last_size = 0;
  // The iterative path (optim/pcg_step.hpp): CG iterations and solves, solves that stopped at
  // the iteration cap.
  long cg_iterations = 0;
  int cg_solves = 0;
  int cg_unconverged = 0;
  // The Schur path's solves on an earlier factorization of the same minimization (see
  // SchurCholeskyStep): solves that took it, their CG iterations (those of the attempts that
  // fell back to a factorization included), and the attempts that fell back.
  int reused_solves = 0;
  long reuse_cg_iterations = 0;
  int reuse_fallbacks = 0;
  // The iterative path's AMG hierarchies: solves that set one up, and solves that ran on one an
  // earlier solve had set up (LinearSolveSettings::reuse_preconditioner).
  int amg_setups = 0;
  int amg_reused_solves = 0;
  // The iterative path's solves with rows switched on (NewtonStepSolver::solve_switched), and
  // their CG iterations (also counted in cg_iterations).
  int switched_solves = 0;
  long switched_cg_iterations = 0;

  /// Adds another solver's work (the last_* sizes stay this one's).
  void add(const LinearSolveTimings& o) {
    factorization_s += o.factorization_s;
    solve_s += o.solve_s;
    analyses += o.analyses;
    orderings += o.orderings;
    nested_dissection_orderings += o.nested_dissection_orderings;
    carried_orderings += o.carried_orderings;
    analysis_s += o.analysis_s;
    factorizations += o.factorizations;
    cg_iterations += o.cg_iterations;
    cg_solves += o.cg_solves;
    cg_unconverged += o.cg_unconverged;
    reused_solves += o.reused_solves;
    reuse_cg_iterations += o.reuse_cg_iterations;
    reuse_fallbacks += o.reuse_fallbacks;
    amg_setups += o.amg_setups;
    amg_reused_solves += o.amg_reused_solves;
    switched_solves += o.switched_solves;
    switched_cg_iterations += o.switched_cg_iterations;
  }
};

/// The fill-reducing ordering a SparseCholesky carries from one factorization to the next:
/// what a resumed run must restore to repeat the steps of an uninterrupted one.
struct CholeskyOrdering {
  std::vector<int> inverse;  // position of every row in the ordering (empty: none yet)
  std::vector<int> tags;     // the rows' tags it was made for
  double ordered_lnz = 0;    // nnz(L) right after the last fresh ordering
  int ordered_n = 0;         // and the size then
  std::uint64_t pattern = 0;  // a hash of the pattern last analysed (0: none)

  /// inverse is a permutation, with one tag per row or none (a solver given no tags carries
  /// its ordering by position: the full solve, whose unknowns are the particles' coordinates).
  bool consistent() const {
    if (!tags.empty() && inverse.size() != tags.size()) return false;
    std::vector<char> seen(inverse.size(), 0);
    for (int k : inverse) {
      if (k < 0 || k >= static_cast<int>(inverse.size()) || seen[k]) return false;
      seen[k] = 1;
    }
    return true;
  }
};

/// CHOLMOD Cholesky of a sparse SPD matrix with symbolic-analysis reuse: supernodal LL^T
/// (BLAS-3) at every size (CHOLMOD's auto mode took the simplicial LDL^T for sparse factors,
/// measured slower on the 800-particle Schur systems: docs/performance.md, "Always supernodal").
///
/// A fresh fill-reducing ordering is AMD's, or METIS's nested dissection where AMD's factor is
/// long-columned (CHOLMOD's test for trying METIS, with a higher bound measured here: fl /
/// nnz(L) >= nested_dissection_above and nnz(L) >= 5 nnz(lower triangle of A); 3D Schur systems
/// of 10^4 rows) and METIS's factor takes fewer flops. The ordering is kept across
/// pattern changes: the Newton matrices of
/// consecutive iterations and steps differ by a few neighbour pairs and rows, so the old
/// ordering stays good, and a symbolic analysis in that ordering (CHOLMOD's natural ordering on
/// P A P^T) costs a fraction of one that orders afresh. Where the rows change (another size, or
/// other tags) it is carried by the rows' tags; it is recomputed where there are no tags to
/// carry it by, or where the factor it gives has grown by more than `reorder_growth` over the
/// factor right after ordering (docs/performance.md, "Direct path", "A pattern kept within a
/// step" and "The ordering of large factors").
class SparseCholesky {
 public:
  static constexpr double reorder_growth = 1.25;
  /// METIS is tried where AMD's factor has fl / nnz(L) at least this (see above).
  double nested_dissection_above = 1000;

  /// Factorizes the symmetric A from its lower triangle (A stored whole or as that triangle:
  /// only the entries on and below the diagonal are read). False if not SPD. `tags`
  /// (optional, one per row, unique) name A's rows across calls: when A's rows change (its size
  /// or its tags), the rows kept keep their place in the previous ordering and each new row goes
  /// right after its last-ordered kept neighbour, instead of a fresh ordering (which still
  /// follows if the factor has grown by reorder_growth per row since the last one).
  bool factorize(const Eigen::SparseMatrix<double>& A, LinearSolveTimings& timings,
                 const std::vector<int>* tags = nullptr);
  Eigen::VectorXd solve(const Eigen::VectorXd& b) const;
  /// The same for the columns of b.
  Eigen::MatrixXd solve(const Eigen::MatrixXd& b) const;
  /// Forgets the analysis, its ordering and the tags: the next factorization orders and
  /// analyses afresh, whatever came before.
  void forget_ordering() {
    analysed_ = false;
    inverse_.clear();
    tags_.clear();
    restored_pattern_ = 0;
  }
  CholeskyOrdering ordering() const;
  /// CHOLMOD's flop count and nnz(L) of the factor last analysed (0 before any).
  double factor_flops() const { return factor_flops_; }
  double factor_nonzeros() const { return factor_nonzeros_; }
  /// Takes `o` as the ordering carried into the next factorization. That factorization analyses
  /// afresh; where its pattern is the one `o` was last analysed on, the analysis only repeats
  /// the saved solver's and is not counted (timings.analyses stays what the saved solver's was).
  /// An ordering that is not consistent() is not taken: the next factorization orders afresh.
  void restore_ordering(const CholeskyOrdering& o) {
    forget_ordering();
    if (!o.consistent()) return;
    inverse_ = o.inverse;
    tags_ = o.tags;
    ordered_lnz_ = o.ordered_lnz;
    ordered_n_ = o.ordered_n;
    restored_pattern_ = o.pattern;
  }

 private:
  template <class Dense>
  Dense solve_in_order(const Dense& b) const;  // solve() for vectors and matrices
  /// A fresh ordering of A (AMD's, or METIS's where it wins), permuted_ and its analysis;
  /// counts the ordering in `timings`.
  void order_and_analyse(const Eigen::SparseMatrix<double>& A, LinearSolveTimings& timings);
  void order_amd(const Eigen::SparseMatrix<double>& A);
  bool order_metis(const Eigen::SparseMatrix<double>& A);  // false: METIS failed, inverse_ kept
  /// The previous ordering extended to A's rows by their tags (see factorize); false when
  /// there is none to carry (no previous rows or no rows now).
  bool carry_order(const Eigen::SparseMatrix<double>& A, const std::vector<int>& tags);
  void permute_pattern(const Eigen::SparseMatrix<double>& A);
  double analyse();  // of permuted_, natural ordering; returns nnz(L)

  // Supernodal LL^T (analyse() sets it on CHOLMOD's common before each analysis).
  Eigen::CholmodDecomposition<Eigen::SparseMatrix<double>, Eigen::Lower> llt_;
  std::vector<int> outer_, inner_;  // the pattern of A last analysed
  bool analysed_ = false;
  std::vector<int> inverse_;        // position in the ordering of every row of A
  std::vector<int> source_;         // entry of permuted_ -> its entry of A
  Eigen::SparseMatrix<double> permuted_;  // the lower triangle of P A P^T
  double ordered_lnz_ = 0;
  int ordered_n_ = 0;               // size of A at the last fresh ordering
  double factor_flops_ = 0, factor_nonzeros_ = 0;  // of the last analysis
  std::vector<int> tags_;           // the tags of the rows last analysed
  std::uint64_t restored_pattern_ = 0;  // restore_ordering's pattern, until the next analysis
};

struct LinearSolveSettings {
  // The PCG step's RMS residual per active row of the reduced system (optim/pcg_step.hpp).
  double pcg_row_tolerance = 1e-6;
  int pcg_max_iterations = 500;
  // The PCG step's AMG preconditioner matrix drops S's entries below this x sqrt(a_ii a_jj)
  // (AmgPcgSettings::preconditioner_drop; the IP solver sets it by dimension).
  double pcg_preconditioner_drop = 0.01;
  // The PCG step keeps its AMG hierarchy for later solves on the same rows (optim/amg_pcg.hpp).
  bool reuse_preconditioner = true;
  // The Schur path's solves on an earlier factorization (SchurCholeskyStep): on or off, the
  // accuracy asked of the step, relative to |p|_inf, and the CG's budget as a fraction of the
  // cost of a factorization.
  bool reuse_factorization = true;
  double reuse_accuracy = 1e-3;
  double reuse_budget = 0.5;
};

class NewtonStepSolver {
 public:
  virtual ~NewtonStepSolver() = default;
  virtual std::string name() const = 0;
  /// Solves H p = rhs. Where the method has them, writes the multipliers of the rows of R
  /// (lambda = W R p, one per row; 0 for rows with zero weight) into `multipliers`.
  /// Throws std::runtime_error if the factorization fails.
  virtual Eigen::VectorXd solve(const StructuredHessian& hessian, const Eigen::VectorXd& rhs,
                                Eigen::VectorXd* multipliers, LinearSolveTimings& timings) = 0;
  /// Solves again with the matrix of the last solve() (its factorization kept), for other
  /// right-hand sides: the columns of a sparse rhs (rows of R, say); false where the method
  /// keeps none (the iterative path).
  virtual bool resolve(const Eigen::SparseMatrix<double>& /*rhs*/, Eigen::MatrixXd& /*p*/,
                       LinearSolveTimings& /*timings*/) {
    return false;
  }
  /// The error a solve may leave in a row's predicted change R_k p against its multiplier: 0 for
  /// the direct methods (round-off), the residual per row CG stops at for the iterative one.
  virtual double row_error() const { return 0.0; }
  /// For a method that keeps no factorization (resolve() false): the step of the last solve()'s
  /// model with `rows` switched on (optim/row_activation.hpp: each row's weight raised to
  /// rows[k].weight, the term ½ weight (offset + R_k p)²), solved afresh for rhs, into p. False
  /// where the method cannot; p is then unspecified.
  virtual bool solve_switched(const StructuredHessian& /*hessian*/, const Eigen::VectorXd& /*rhs*/,
                              const std::vector<RowActivation>& /*rows*/, Eigen::VectorXd& /*p*/,
                              LinearSolveTimings& /*timings*/) {
    return false;
  }
  /// The fill-reducing ordering carried from solve to solve, across minimizations (empty for a
  /// method without one), and its restoration into a fresh solver: a resumed run then takes the
  /// steps of the uninterrupted one. It is all the direct methods carry from one time step to
  /// the next; the pcg path's warm start and AMG hierarchy are not restored, so a resumed pcg
  /// run agrees with the uninterrupted one to CG's tolerance, not bit for bit. Forgetting it is
  /// for rows whose tags changed meaning (the particles were renumbered).
  /// A new minimization begins: its matrices belong to another potential (another time step),
  /// so nothing of the last one's may serve it. Its Newton steps are judged on |p|_inf against
  /// step_tolerance (the accuracy a solve needs near the stop).
  virtual void begin_minimization(double /*step_tolerance*/) {}
  virtual CholeskyOrdering ordering() const { return {}; }
  virtual void restore_ordering(const CholeskyOrdering&) {}
  virtual void forget_ordering() {}
};

/// The direct methods: one SparseCholesky, whose ordering is carried from step to step.
class CholeskyStep : public NewtonStepSolver {
 public:
  CholeskyOrdering ordering() const override { return cholesky_.ordering(); }
  void restore_ordering(const CholeskyOrdering& o) override { cholesky_.restore_ordering(o); }
  void forget_ordering() override { cholesky_.forget_ordering(); }

 protected:
  SparseCholesky cholesky_;
};

class FullCholeskyStep : public CholeskyStep {
 public:
  std::string name() const override { return "full"; }
  Eigen::VectorXd solve(const StructuredHessian& hessian, const Eigen::VectorXd& rhs,
                        Eigen::VectorXd* multipliers, LinearSolveTimings& timings) override;
  bool resolve(const Eigen::SparseMatrix<double>& rhs, Eigen::MatrixXd& p, LinearSolveTimings& timings) override;
};

/// Its rows are tagged by their owners (the particles and samples), which carry the ordering.
///
/// Solves on an earlier factorization (LinearSolveSettings::reuse_factorization). Within one
/// minimization, S on the same rows changes little from one Newton iterate to the next: the
/// rows' directions turn by a fraction of a per cent and a few weights change. So S_new lambda
/// = b is solved first by CG preconditioned by the minimization's last factorized S, and
/// factorized only where that fails. (In the full space the same old factor is a poor
/// preconditioner: there the stiff rows' small turn is amplified by kappa h^2 / m;
/// docs/performance.md, "Solves on the last factorization".)
///  - The CG stops when its estimate of the step's error, w = B^-1 R_a^T z with z = P^-1 r the
///    preconditioned residual (P the old S), is within reuse_accuracy |p|_inf or reuse_floor
///    of the step tolerance, and z within reuse_accuracy |lambda|_inf (the multipliers give the
///    pressures written out). A step that does not descend is solved again on a factorization.
///  - It is tried only where its iterations are cheap against a factorization, and it gives up
///    after reuse_budget of the factorization's cost: CHOLMOD's flop count, with a triangular
///    solve's flop counted solve_flop_weight times, as it runs memory-bound. On the
///    800-particle dam break that allows about one iteration, too few to try (one iteration
///    converged in none of 124 tries there), on a 3D Schur system of 10^4 rows about 20.
///  - Rows that joined since the factorization (weight 0 then) are preconditioned by their
///    diagonal in S; a row that left (weight 0 now) makes it factorize.
///  - A resolve() after such a solve factorizes the current S first.
class SchurCholeskyStep : public CholeskyStep {
 public:
  static constexpr double reuse_floor = 0.01;
  static constexpr double solve_flop_weight = 8;
  static constexpr int reuse_min_iterations = 2;  // below, it is not tried (1 never converged)
  static constexpr int reuse_max_iterations = 200;

  explicit SchurCholeskyStep(const LinearSolveSettings& settings = {})
      : reuse_(settings.reuse_factorization),
        reuse_accuracy_(settings.reuse_accuracy),
        reuse_budget_(settings.reuse_budget) {}
  std::string name() const override { return "schur"; }
  Eigen::VectorXd solve(const StructuredHessian& hessian, const Eigen::VectorXd& rhs,
                        Eigen::VectorXd* multipliers, LinearSolveTimings& timings) override;
  bool resolve(const Eigen::SparseMatrix<double>& rhs, Eigen::MatrixXd& p, LinearSolveTimings& timings) override;
  void begin_minimization(double step_tolerance) override {
    factor_of_minimization_ = false;
    step_tolerance_ = step_tolerance;
  }
  // A changed ordering leaves no factor to solve on: the next solve (and resolve) factorizes.
  void restore_ordering(const CholeskyOrdering& o) override {
    factor_of_minimization_ = factor_current_ = false;
    CholeskyStep::restore_ordering(o);
  }
  void forget_ordering() override {
    factor_of_minimization_ = factor_current_ = false;
    CholeskyStep::forget_ordering();
  }

 private:
  /// Factorizes system_.S on the rows tags_ (named: the rows have owners to carry the ordering).
  void factorize(bool named, LinearSolveTimings& timings);
  /// CG on S lambda = b preconditioned by the last factorization: not tried where it would cost
  /// too much, failed where it did not converge within its budget.
  enum class Reuse { not_tried, failed, solved };
  Reuse solve_on_last_factor(const Eigen::VectorXd& rhs, const Eigen::VectorXd& b, Eigen::VectorXd& lambda,
                            LinearSolveTimings& timings) const;
  int reuse_iterations() const;  // the CG's iteration budget
  bool rows_only_joined() const;  // no row carried by the factor is an identity row now

  SchurSystem system_;
  std::vector<int> tags_;  // the owner of each unknown of S
  bool named_ = false;     // ... given by the last solve's Hessian
  bool reuse_ = true;
  double reuse_accuracy_ = 1e-3;
  double reuse_budget_ = 0.5;
  double step_tolerance_ = 0;
  bool factor_of_minimization_ = false;  // cholesky_ holds an S of this minimization, on ...
  std::vector<int> factor_tags_;         // ... these rows
  std::vector<char> carried_, factor_carried_;  // rows of w > 0 (the others are identity rows)
  bool factor_current_ = false;          // ... and it is the S of the last solve
};

/// Assembles H = B + R^T W R + extra as a sparse matrix (both triangles).
Eigen::SparseMatrix<double> assemble_hessian(const StructuredHessian& hessian);

/// "full", "schur" or "pcg".
std::unique_ptr<NewtonStepSolver> make_newton_step_solver(const std::string& name,
                                                          const LinearSolveSettings& settings = {});

}  // namespace ipsph
