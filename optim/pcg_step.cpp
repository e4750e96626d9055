#include "optim/pcg_step.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "optim/stopwatch.hpp"

namespace ipsph {

PcgStep::PcgStep(double row_tolerance, int max_iterations, bool reuse_preconditioner, double preconditioner_drop)
    : row_tolerance_(row_tolerance),
      max_iterations_(max_iterations),
      reuse_preconditioner_(reuse_preconditioner),
      preconditioner_drop_(preconditioner_drop) {
  if (!(row_tolerance > 0) || !std::isfinite(row_tolerance))
    throw std::invalid_argument("the PCG step needs a row tolerance > 0");
}

Eigen::VectorXd PcgStep::slope_start(const StructuredHessian& h) const {
  const int m = system_.size();
  Eigen::VectorXd lambda = Eigen::VectorXd::Zero(m);
  if (h.row_slopes.size() != h.weights.size()) return lambda;
  for (int k = 0; k < m; ++k) {  // (a row of weight 0 is decoupled in S: its multiplier is 0)
    const int row = system_.active[k];
    lambda[k] = h.weights[row] > 0 ? -h.row_slopes[row] : 0.0;
  }
  return lambda;
}

Eigen::VectorXd PcgStep::warm_start(long rows) const {
  const int m = system_.size();
  Eigen::VectorXd lambda = Eigen::VectorXd::Zero(m);
  // Rows keep their index while the row count stays (one row per particle and sample).
  if (previous_.size() != rows) return lambda;
  for (int k = 0; k < m; ++k) lambda[k] = previous_[system_.active[k]];
  return lambda;
}

namespace {

/// The start in the span of `basis` closest to the solution in S's norm (the minimum of
/// 1/2 lambda^T S lambda - b^T lambda over the span), so never a worse start than 0 in that norm.
/// The basis is made S-orthogonal first (Gram-Schmidt in S's inner product), one vector after
/// the other, so that nearly parallel vectors (-sigma and the multipliers of the previous solve
/// differ by a small correction) keep the accuracy that solving the 2 x 2 Gram system would
/// lose; a vector with nothing left of it after that is skipped.
Eigen::VectorXd galerkin_start(const Eigen::SparseMatrix<double>& S, const Eigen::VectorXd& b,
                               const std::vector<const Eigen::VectorXd*>& basis) {
  Eigen::VectorXd lambda = Eigen::VectorXd::Zero(b.size());
  Eigen::VectorXd residual = b;
  std::vector<Eigen::VectorXd> done, done_S;  // the S-orthogonal directions and S times them
  std::vector<double> done_norm;
  for (const Eigen::VectorXd* v : basis) {
    if (v->size() != b.size() || !v->any()) continue;
    Eigen::VectorXd u = *v, Su = S * u;
    const double original = u.dot(Su);
    for (size_t i = 0; i < done.size(); ++i) {
      const double beta = done_S[i].dot(u) / done_norm[i];
      u -= beta * done[i];
      Su -= beta * done_S[i];
    }
    const double norm = u.dot(Su);
    if (!(norm > 1e-14 * original) || !std::isfinite(norm)) continue;
    const double c = u.dot(residual) / norm;
    if (!std::isfinite(c)) continue;
    lambda += c * u;
    residual -= c * Su;
    done.push_back(std::move(u));
    done_S.push_back(std::move(Su));
    done_norm.push_back(norm);
  }
  return lambda;
}

}  // namespace

AmgPcgSettings PcgStep::cg_settings(long carried) const {
  AmgPcgSettings settings;
  settings.absolute_tolerance = row_tolerance_ * std::sqrt(static_cast<double>(std::max(carried, 1L)));
  settings.max_iterations = max_iterations_;
  settings.reuse_hierarchy = reuse_preconditioner_;
  settings.preconditioner_drop = preconditioner_drop_;
  return settings;
}

Eigen::VectorXd PcgStep::reduced_solve(const StructuredHessian& h, const Eigen::VectorXd& rhs,
                                       LinearSolveTimings& timings) {
  const long rows = h.weights.size();
  const int m = system_.size();
  // The stop counts the rows that carry a weight: an identity row of weight 0 (the pattern's,
  // optim/schur_system.hpp) has no residual, and counting it would loosen the others' stop.
  const AmgPcgSettings settings = cg_settings((h.weights.array() > 0).count());
  const auto expanding = StopwatchClock::now();
  whole_ = whole_schur_matrix(system_);
  timings.factorization_s += seconds_since(expanding);
  const Eigen::VectorXd b = schur_rhs(system_, rhs);
  const Eigen::VectorXd slopes = slope_start(h), previous = warm_start(rows);
  Eigen::VectorXd lambda = galerkin_start(whole_, b, {&slopes, &previous});
  const AmgPcgReport report = amg_.solve(whole_, tags_, b, lambda, settings);
  timings.factorization_s += report.setup_s;
  ++(report.reused_hierarchy ? timings.amg_reused_solves : timings.amg_setups);
  timings.solve_s += report.solve_s;
  timings.last_size = m;
  timings.last_nonzeros = system_.S.nonZeros();
  timings.cg_iterations += report.iterations;
  ++timings.cg_solves;
  if (!report.converged) ++timings.cg_unconverged;
  return lambda;
}

Eigen::VectorXd PcgStep::solve(const StructuredHessian& h, const Eigen::VectorXd& rhs,
                               Eigen::VectorXd* multipliers, LinearSolveTimings& timings) {
  const auto forming = StopwatchClock::now();
  form_schur_system(h, system_);
  schur_row_names(h, system_, tags_);
  timings.factorization_s += seconds_since(forming);
  const long rows = h.weights.size();
  const Eigen::VectorXd lambda = system_.size() > 0 ? reduced_solve(h, rhs, timings) : Eigen::VectorXd();

  const auto start = StopwatchClock::now();
  Eigen::VectorXd p = schur_back_substitute(system_, rhs, lambda);
  previous_.setZero(rows);
  for (int k = 0; k < system_.size(); ++k) previous_[system_.active[k]] = lambda[k];
  if (multipliers) *multipliers = previous_;
  timings.solve_s += seconds_since(start);
  return p;
}

/// The entries of a matrix changed, with their values, put back on run() or at the end of scope
/// (a throw included).
struct PcgStep::Restore {
  std::vector<std::pair<double*, double>> saved;
  void set(double& entry, double value) {
    saved.emplace_back(&entry, entry);
    entry = value;
  }
  void run() {
    for (auto e = saved.rbegin(); e != saved.rend(); ++e) *e->first = e->second;
    saved.clear();
  }
  ~Restore() { run(); }
};

namespace {

/// The stored entry (row, col) of a compressed column-major matrix, found without inserting
/// (coeffRef would insert a missing one and move every value the caller points at).
double& stored_entry(Eigen::SparseMatrix<double>& A, int row, int col) {
  const int* begin = A.innerIndexPtr() + A.outerIndexPtr()[col];
  const int* end = A.innerIndexPtr() + A.outerIndexPtr()[col + 1];
  const int* at = std::lower_bound(begin, end, row);
  if (at == end || *at != row) throw std::logic_error("PCG step: S has no entry where a switched row couples");
  return A.valuePtr()[at - A.innerIndexPtr()];
}

}  // namespace

std::vector<Eigen::SparseVector<double>> PcgStep::switch_rows(const StructuredHessian& h,
                                                              const std::vector<RowActivation>& rows,
                                                              const std::vector<char>& decoupled,
                                                              Eigen::VectorXd& shifted, Restore& restore) {
  // The model's terms for the rows on: Hessian + (weight - w) r r^T, right side - weight offset r.
  // In S a row with a weight changes only its diagonal 1 / w; a row of weight 0 is decoupled
  // there (identity row, couplings stored as zeros, R_a's and R_a B^-1's rows too), so its
  // column S_lk = R_l B^-1 R_k^T is computed here on S's structure, and its part of the right
  // side and of the back-substitution goes through y_k = B^-1 R_k^T (returned, empty for the
  // other rows). No entry is inserted (stored_entry): S's structure does not depend on the
  // weights, so every entry a switched row needs is stored, as a zero if it was decoupled.
  std::vector<Eigen::SparseVector<double>> y(rows.size());
  for (size_t a = 0; a < rows.size(); ++a) {
    const RowActivation& r = rows[a];
    const auto row = h.rows.row(r.row);
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator e(h.rows, r.row); e; ++e)
      shifted[e.index()] -= r.weight * r.offset * e.value();
    if (!decoupled[r.row]) {
      double& d = stored_entry(whole_, r.row, r.row);
      restore.set(d, d + 1.0 / r.weight - 1.0 / h.weights[r.row]);
      continue;
    }
    y[a] = system_.B_inverse * row.transpose();
    for (Eigen::SparseMatrix<double>::InnerIterator e(whole_, r.row); e; ++e) {
      const int l = static_cast<int>(e.index());
      if (l == r.row) {
        restore.set(e.valueRef(), 1.0 / r.weight + row.dot(y[a]));
        continue;
      }
      // Rows of weight 0 stay decoupled; a pair of rows on is set once, from the lower index.
      if (!(h.weights[l] > 0) && !(decoupled[l] && l > r.row)) continue;
      const double value = h.rows.row(l).dot(y[a]);
      restore.set(e.valueRef(), value);
      restore.set(stored_entry(whole_, r.row, l), value);
    }
  }
  return y;
}

bool PcgStep::solve_switched(const StructuredHessian& h, const Eigen::VectorXd& rhs,
                             const std::vector<RowActivation>& rows, Eigen::VectorXd& p,
                             LinearSolveTimings& timings) {
  const int m = system_.size();  // unknown k is row k (form_schur_system carries every row)
  if (rows.empty() || m != h.weights.size() || whole_.rows() != m || previous_.size() != m ||
      !whole_.isCompressed())
    return false;
  for (const RowActivation& r : rows)
    if (r.row < 0 || r.row >= m || !(r.weight > h.weights[r.row])) return false;
  auto start = StopwatchClock::now();
  std::vector<char> decoupled(static_cast<size_t>(m), 0);  // rows on that had weight 0
  for (const RowActivation& r : rows) decoupled[r.row] = h.weights[r.row] > 0 ? 0 : 1;
  Eigen::VectorXd shifted = rhs;
  Restore restore;  // whole_ as the plain solve left it, after the solve (or a throw)
  const std::vector<Eigen::SparseVector<double>> y = switch_rows(h, rows, decoupled, shifted, restore);
  Eigen::VectorXd b = schur_rhs(system_, shifted);
  for (size_t a = 0; a < rows.size(); ++a)
    if (decoupled[rows[a].row]) b[rows[a].row] = y[a].dot(shifted);
  timings.solve_s += seconds_since(start);
  // The start: the plain solve's multipliers, and a Jacobi step on the rows switched on, in one
  // Galerkin step (on the dam break 14.1-14.7 CG iterations per switched solve, against 25.8
  // from the plain multipliers with CG's unknowns weight R_k p on the rows switched on).
  const Eigen::VectorXd residual = b - whole_ * previous_;
  Eigen::VectorXd jacobi = Eigen::VectorXd::Zero(m);
  for (const RowActivation& r : rows) jacobi[r.row] = residual[r.row] / whole_.coeff(r.row, r.row);
  Eigen::VectorXd lambda = galerkin_start(whole_, b, {&previous_, &jacobi});
  long carried = (h.weights.array() > 0).count();
  for (const RowActivation& r : rows) carried += decoupled[r.row];
  AmgPcgSettings settings = cg_settings(carried);
  settings.counts_toward_reuse = false;  // a nearby system: the hierarchy's reuse test ignores it
  const AmgPcgReport report = amg_.solve(whole_, tags_, b, lambda, settings);
  restore.run();
  timings.factorization_s += report.setup_s;
  timings.solve_s += report.solve_s;
  timings.cg_iterations += report.iterations;
  timings.switched_cg_iterations += report.iterations;
  ++timings.switched_solves;
  ++(report.reused_hierarchy ? timings.amg_reused_solves : timings.amg_setups);
  if (!report.converged) return false;  // the plain step is kept (an activation fallback)
  start = StopwatchClock::now();
  p = schur_back_substitute(system_, shifted, lambda);
  for (size_t a = 0; a < rows.size(); ++a)
    if (decoupled[rows[a].row]) p -= lambda[rows[a].row] * Eigen::VectorXd(y[a]);
  timings.solve_s += seconds_since(start);
  return true;
}

}  // namespace ipsph
