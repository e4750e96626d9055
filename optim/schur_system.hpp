#pragma once
// The reduced system of the Schur (Woodbury) step, shared by the direct (CHOLMOD) and the
// iterative (preconditioned CG) paths. For H = B + R^T W R with the active rows a (w > 0):
//   S = W_a^{-1} + R_a B^{-1} R_a^T,   S lambda = R_a B^{-1} rhs,
//   p = B^{-1} (rhs - R_a^T lambda),
// one unknown per row the system carries. Requires extra = 0.
//
// The system carries every row of R: the active ones (w > 0) and the rows of weight 0 a caller
// keeps in R so that the rows (and the structure of S) stay fixed while its active set
// changes. A row of weight 0 is an identity row of S whose couplings are exact zeros (its
// entries of R_a and R_a B^{-1} are stored as exact zeros), so lambda_k = 0 there and the
// other unknowns equal those of the system without it. S's structure depends on R's structure
// only, not on the weights: a row that enters or leaves the active set keeps the symbolic
// analysis (the zeros add fill where the row couples).
//
// S is formed directly from the rows, S_kl = sum over shared nodes i of r_k,i^T B_i^{-1} r_l,i
// (B^{-1} is block diagonal), without generic sparse products: the pattern (S, the node-to-row
// incidence) is built only when the structure of R changes, and the values are refilled in
// place, so that the Cholesky's symbolic analysis is reused. S is stored as its lower triangle
// (what CHOLMOD reads; the pcg path expands it for hypre): half the entries to form, permute and
// compare.

#include <Eigen/Sparse>
#include <vector>

#include "optim/problem.hpp"

namespace ipsph {

/// The structure S was last formed on (internal to form_schur_system; kept with the system).
struct SchurPattern {
  std::vector<int> rows_outer, rows_inner;  // the structure of R it was built for
  int block_size = 0;
  bool whole_blocks = false;               // every node block of R complete (see fill_rows)
  std::vector<int> node_start;             // incidence: rows touching node i, ascending,
  std::vector<int> node_row, node_offset;  // with the offset of node i's block in RB's row
  std::vector<int> block_of_entry;         // per entry of R: its node block's position in RB
  std::vector<int> position;               // scratch, m
  std::vector<int> visits;                 // scratch: the rows gathered per column of S
  bool valid = false;
};

struct SchurSystem {
  /// The rows of R the system carries: unknown k belongs to row active[k]. Rows with w = 0
  /// (if the caller keeps any) are identity rows with lambda_k = 0.
  std::vector<int> active;
  Eigen::SparseMatrix<double> B_inverse;            // n by n, block diagonal
  Eigen::SparseMatrix<double, Eigen::RowMajor> RB;  // R_a B^{-1}, m by n (whole node blocks)
  Eigen::SparseMatrix<double, Eigen::RowMajor> Ra;  // R_a, m by n
  Eigen::SparseMatrix<double> S;                    // m by m, lower triangle (diagonal first)
  SchurPattern pattern;
  int pattern_builds = 0;  // how often the pattern changed

  int size() const { return static_cast<int>(active.size()); }
};

/// Forms every part of `system` for `hessian` (throws std::invalid_argument if it has an
/// extra part), reusing the pattern of the previous call when R's structure is unchanged.
/// With no row, S is empty and only B_inverse is set.
void form_schur_system(const StructuredHessian& hessian, SchurSystem& system);

/// S in full symmetric storage (both triangles), for consumers that read whole rows (hypre).
Eigen::SparseMatrix<double> whole_schur_matrix(const SchurSystem& system);

/// The names of S's unknowns: the owners of its rows (StructuredHessian::row_owner), which carry
/// orderings and preconditioners from one solve to the next. False, `names` empty, where the
/// Hessian names no rows.
bool schur_row_names(const StructuredHessian& hessian, const SchurSystem& system, std::vector<int>& names);

/// The right-hand side of the reduced system, R_a B^{-1} rhs.
Eigen::VectorXd schur_rhs(const SchurSystem& system, const Eigen::VectorXd& rhs);

/// The step p = B^{-1} (rhs - R_a^T lambda) from the multipliers of the active rows.
Eigen::VectorXd schur_back_substitute(const SchurSystem& system, const Eigen::VectorXd& rhs,
                                      const Eigen::VectorXd& lambda);

}  // namespace ipsph
