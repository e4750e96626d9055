#include "optim/row_activation.hpp"

#include <Eigen/Cholesky>
#include <algorithm>

namespace ipsph {

namespace {

using RowMatrix = Eigen::SparseMatrix<double, Eigen::RowMajor>;

/// The rows `rows` of R as the columns of a sparse matrix.
Eigen::SparseMatrix<double> as_columns(const RowMatrix& R, const std::vector<RowActivation>& rows, size_t from) {
  Eigen::SparseMatrix<double> U(R.cols(), static_cast<long>(rows.size() - from));
  std::vector<Eigen::Triplet<double>> entries;
  for (size_t k = from; k < rows.size(); ++k)
    for (RowMatrix::InnerIterator e(R, rows[k].row); e; ++e)
      entries.emplace_back(static_cast<int>(e.index()), static_cast<int>(k - from), e.value());
  U.setFromTriplets(entries.begin(), entries.end());
  return U;
}

/// The next round's set (positions in `seen`, ascending): the rows on that the step p still
/// pushes (offset + R_k p < slack: 0 for an exact solve, the row error an inexact one may leave,
/// under which a row at its bound would flip on and off from round to round), and every row
/// the problem names at p.
std::vector<int> next_set(const RowMatrix& R, const Eigen::VectorXd& weights, const std::vector<int>& on,
                          const std::vector<RowActivation>& found, std::vector<RowActivation>& seen,
                          std::vector<int>& position, const Eigen::VectorXd& p, double slack) {
  std::vector<int> next;
  for (int k : on)
    if (seen[k].offset + R.row(seen[k].row).dot(p) < slack) next.push_back(k);
  for (const RowActivation& a : found) {
    if (!(a.weight > weights[a.row])) continue;
    int& k = position[a.row];
    if (k < 0) {
      k = static_cast<int>(seen.size());
      seen.push_back(a);
    }
    if (std::find(next.begin(), next.end(), k) == next.end()) next.push_back(k);
  }
  std::sort(next.begin(), next.end());
  return next;
}

}  // namespace

Eigen::VectorXd switched_on_step(const StructuredHessian& h, const Eigen::VectorXd& plain,
                                 const std::vector<RowActivation>& rows, const Eigen::MatrixXd& Z) {
  // y = H^-1 (rhs - U c) = plain - Z c;  p = y - Z (D^-1 + U^T Z)^-1 U^T y.
  const long count = static_cast<long>(rows.size());
  if (count == 0) return plain;
  Eigen::MatrixXd small(count, count);
  Eigen::VectorXd shift(count);
  for (long a = 0; a < count; ++a) {
    small.row(a) = h.rows.row(rows[a].row) * Z;
    shift[a] = rows[a].weight * rows[a].offset;
  }
  small = 0.5 * (small + small.transpose()).eval();
  for (long a = 0; a < count; ++a) small(a, a) += 1.0 / (rows[a].weight - h.weights[rows[a].row]);
  const Eigen::VectorXd y = plain - Z * shift;
  Eigen::VectorXd projected(count);
  for (long a = 0; a < count; ++a) projected[a] = h.rows.row(rows[a].row).dot(y);
  return y - Z * small.ldlt().solve(projected);
}

ActivationOutcome switch_rows_on(Problem& problem, const Eigen::VectorXd& x, const StructuredHessian& h,
                                 const Eigen::VectorXd& gradient, NewtonStepSolver& linear,
                                 const ActivationSettings& settings, Eigen::VectorXd& p,
                                 Eigen::VectorXd* multipliers, LinearSolveTimings& timings) {
  ActivationOutcome outcome;
  const Eigen::VectorXd plain = p;
  std::vector<RowActivation> seen, found, on_rows;  // seen: every row named, a column of Z each
  std::vector<int> position(static_cast<size_t>(h.rows.rows()), -1), on;
  Eigen::MatrixXd Z(p.size(), 0);
  bool woodbury = true;  // false once `linear` keeps no factorization: each round solved afresh
  bool settled = false;  // the last step's set is the one it was solved with
  for (;; ++outcome.rounds) {
    found.clear();
    problem.activations(x, h, p, found);
    std::vector<int> next = next_set(h.rows, h.weights, on, found, seen, position, p, linear.row_error());
    settled = next == on;
    if (settled || outcome.rounds == settings.max_rounds) break;
    on.swap(next);
    if (on.size() > static_cast<size_t>(settings.max_rows)) break;
    if (woodbury && static_cast<long>(seen.size()) > Z.cols()) {
      const long known = Z.cols();
      Eigen::MatrixXd solved;
      woodbury = linear.resolve(as_columns(h.rows, seen, static_cast<size_t>(known)), solved, timings);
      if (woodbury) {
        Z.conservativeResize(Eigen::NoChange, static_cast<long>(seen.size()));
        Z.rightCols(Z.cols() - known) = solved;
      }
    }
    on_rows.clear();
    for (int k : on) on_rows.push_back(seen[k]);
    if (!woodbury) {  // no factorization to solve on: the switched model solved afresh
      if (on_rows.empty()) {
        p = plain;
      } else if (!linear.solve_switched(h, -gradient, on_rows, p, timings)) {
        p = plain;
        outcome.fallback = true;
        return outcome;  // nothing was switched on
      }
      continue;
    }
    Eigen::MatrixXd Zon(p.size(), static_cast<long>(on.size()));
    for (size_t a = 0; a < on.size(); ++a) Zon.col(static_cast<long>(a)) = Z.col(on[a]);
    p = switched_on_step(h, plain, on_rows, Zon);
  }
  // Once the set repeats, p minimizes (to the threshold) the model in which the rows on and the
  // rows named off carry one-sided terms ½ weight min(offset + R_k p, 0)²: a convex model equal
  // to the plain one at p = 0 with the same gradient there (offset >= 0), so p descends
  // (g.p < 0). A set that did not repeat within max_rounds, too many rows, or a step that does
  // not descend (round-off) fall back to the plain step.
  const bool too_many = on.size() > static_cast<size_t>(settings.max_rows);
  if (on.empty() || !settled || too_many || !(gradient.dot(p) < 0) || !p.allFinite()) {
    outcome.fallback = !on.empty();
    p = plain;
    return outcome;
  }
  outcome.rows = static_cast<int>(on.size());
  if (multipliers && multipliers->size() == h.rows.rows()) {
    *multipliers = h.weights.cwiseProduct(h.rows * p);
    for (const RowActivation& r : on_rows) (*multipliers)[r.row] = r.weight * (r.offset + h.rows.row(r.row).dot(p));
  }
  return outcome;
}

}  // namespace ipsph
