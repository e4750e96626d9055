#include "optim/linear_solver.hpp"

#include "optim/inline_regions.hpp"
#include "optim/pcg_step.hpp"
#include "optim/stopwatch.hpp"

#include <Eigen/Dense>
#include <amd.h>
#include <cholmod.h>
#include <omp.h>
#include <time.h>
#include <algorithm>
#include <chrono>
#include <optional>
#include <stdexcept>

// Debian's CHOLMOD is built with its statistics timers on: a supernodal factorization reads
// SuiteSparse_time() before and after every BLAS call (about 840 reads per factorization of the
// 800-particle dam break's S, 620 000 in its run), and the library's version reads
// CLOCK_MONOTONIC, 30 ns a read on this kind of virtual machine: 1.5 % of the run. This
// definition, which the dynamic linker binds CHOLMOD's calls to instead of the library's, reads
// the coarse clock (6 ns): the statistics, which ipsph never reads, keep their meaning at the
// clock tick's resolution. Nothing else in SuiteSparse uses the time (docs/performance.md,
// "CHOLMOD's timers"). It overrides the shared libsuitesparseconfig only: a static one would
// define it twice.
extern "C" double SuiteSparse_time(void) {
  timespec t;
#ifdef CLOCK_MONOTONIC_COARSE
  clock_gettime(CLOCK_MONOTONIC_COARSE, &t);
#else
  clock_gettime(CLOCK_MONOTONIC, &t);
#endif
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

namespace ipsph {

namespace {

using Clock = StopwatchClock;

Eigen::SparseMatrix<double> block_diagonal(const Eigen::MatrixXd& blocks, int block_size) {
  const int n = static_cast<int>(blocks.cols());
  Eigen::SparseMatrix<double> B(n, n);
  B.reserve(Eigen::VectorXi::Constant(n, block_size));
  for (int c = 0; c < n; ++c) {
    const int base = (c / block_size) * block_size;
    for (int r = 0; r < block_size; ++r) B.insert(base + r, c) = blocks(r, c);
  }
  B.makeCompressed();
  return B;
}

}  // namespace

namespace {
/// Runs CHOLMOD (and the BLAS under it, which with OpenBLAS-OpenMP follows the OpenMP thread
/// count) on one thread for small matrices, and whenever the run itself has one thread: there,
/// threads cost more than they bring (measured on the 800-particle dam break: factorization
/// 9.4 s on 2 threads, 5.2 s on 1). A thread count alone does not do it: CHOLMOD's supernodal
/// factorization asks for num_threads(CHOLMOD_OMP_NUM_THREADS) = 4 on its large supernodes
/// whatever the count, so a one-thread run started a team of 4 threads there (wake-ups that
/// took 0.4 s of system time in a 4.4 s run, docs/performance.md "Threads"). With no active
/// parallel level allowed, every region runs on the calling thread, that clause included.
///
/// Inside it the regions also run inline, without a team (optim/inline_regions.hpp): each
/// would be a team of one, and libgomp's set-up and end-of-region futex call for those cost
/// 12-16 % of the 800-particle run's time (docs/performance.md, "Direct path").
class SerialBelow {
 public:
  SerialBelow(int size, int threshold)
      : threads_(omp_get_max_threads()), levels_(omp_get_max_active_levels()) {
    if (size >= threshold && threads_ > 1) return;
    serial_ = true;
    omp_set_num_threads(1);
    omp_set_max_active_levels(0);
    inline_.emplace();
  }
  ~SerialBelow() {
    if (!serial_) return;
    inline_.reset();
    omp_set_max_active_levels(levels_);
    omp_set_num_threads(threads_);
  }
  SerialBelow(const SerialBelow&) = delete;
  SerialBelow& operator=(const SerialBelow&) = delete;

 private:
  int threads_, levels_;
  bool serial_ = false;
  std::optional<InlineParallelRegions> inline_;  // while serial_
};
constexpr int serial_threshold = 50000;
}  // namespace

void SparseCholesky::order_amd(const Eigen::SparseMatrix<double>& A) {
  const int n = static_cast<int>(A.rows());
  std::vector<int> perm(n);
  const int status = amd_order(n, A.outerIndexPtr(), A.innerIndexPtr(), perm.data(), nullptr, nullptr);
  if (status != AMD_OK && status != AMD_OK_BUT_JUMBLED)
    for (int k = 0; k < n; ++k) perm[k] = k;
  inverse_.resize(n);
  for (int k = 0; k < n; ++k) inverse_[perm[k]] = k;
}

bool SparseCholesky::order_metis(const Eigen::SparseMatrix<double>& A) {
  const int n = static_cast<int>(A.rows());
  // A is the whole symmetric matrix; METIS orders the graph of its upper triangle (stype 1),
  // diagonal ignored.
  cholmod_sparse view = Eigen::viewAsCholmod(A);
  view.stype = 1;
  std::vector<int> perm(n);
  // METIS aborts the process when it runs out of memory; CHOLMOD tries the allocation first
  // with this headroom and falls back to the identity ordering (which then loses to AMD's).
  llt_.cholmod().metis_memory = 2.0;
  if (!cholmod_metis(&view, nullptr, 0, /*postorder=*/1, perm.data(), &llt_.cholmod())) return false;
  inverse_.resize(n);
  for (int k = 0; k < n; ++k) inverse_[perm[k]] = k;
  return true;
}

void SparseCholesky::order_and_analyse(const Eigen::SparseMatrix<double>& A,
                                       LinearSolveTimings& timings) {
  const int n = static_cast<int>(A.rows());
  // The orderings read the whole symmetric pattern: A's lower triangle, mirrored.
  const Eigen::SparseMatrix<double> whole = A.selfadjointView<Eigen::Lower>();
  order_amd(whole);
  permute_pattern(A);
  double lnz = analyse();
  const double fl = llt_.cholmod().fl;
  // When to try METIS: CHOLMOD's own test (cholmod_core.h, Common->nmethods = 0) with the bound
  // measured here (docs/performance.md, "The ordering of large factors").
  const double lower_nonzeros = static_cast<double>(permuted_.nonZeros());
  if (fl >= nested_dissection_above * lnz && lnz >= 5 * lower_nonzeros) {
    const std::vector<int> amd = inverse_;
    if (order_metis(whole)) {
      permute_pattern(A);
      const double metis_lnz = analyse();
      if (llt_.cholmod().fl < fl) {
        lnz = metis_lnz;
        ++timings.nested_dissection_orderings;
      } else {
        inverse_ = amd;
        permute_pattern(A);
        lnz = analyse();
      }
    }
  }
  ++timings.orderings;
  ordered_lnz_ = lnz, ordered_n_ = n;
}

void SparseCholesky::permute_pattern(const Eigen::SparseMatrix<double>& A) {
  // The lower triangle of P A P^T, the only part CHOLMOD reads, from A's lower triangle (A may
  // be stored whole: its entries above the diagonal are skipped); an entry that the ordering
  // moves above the diagonal is taken mirrored. First its transpose U with unsorted columns,
  // then permuted_ = U^T, sorted by construction; source_ gives each entry of permuted_ its
  // entry of A.
  const int n = static_cast<int>(A.rows());
  const int* outer = A.outerIndexPtr();
  const int* inner = A.innerIndexPtr();
  std::vector<int> start(n + 1, 0);
  for (int j = 0; j < n; ++j)
    for (int p = outer[j]; p < outer[j + 1]; ++p)
      if (inner[p] >= j) ++start[std::max(inverse_[inner[p]], inverse_[j]) + 1];
  for (int c = 0; c < n; ++c) start[c + 1] += start[c];
  const int kept = start[n];
  std::vector<int> u_row(kept), u_source(kept), cursor(start.begin(), start.end() - 1);
  for (int j = 0; j < n; ++j)
    for (int p = outer[j]; p < outer[j + 1]; ++p) {
      if (inner[p] < j) continue;
      const int a = inverse_[inner[p]], b = inverse_[j];
      const int q = cursor[std::max(a, b)]++;
      u_row[q] = std::min(a, b);
      u_source[q] = p;
    }
  std::vector<int> column_start(n + 1, 0);
  for (int q = 0; q < kept; ++q) ++column_start[u_row[q] + 1];
  for (int c = 0; c < n; ++c) column_start[c + 1] += column_start[c];
  permuted_.resize(n, n);
  permuted_.resizeNonZeros(kept);
  std::copy(column_start.begin(), column_start.end(), permuted_.outerIndexPtr());
  source_.resize(kept);
  for (int r = 0; r < n; ++r)
    for (int q = start[r]; q < start[r + 1]; ++q) {
      const int at = column_start[u_row[q]]++;
      permuted_.innerIndexPtr()[at] = r;
      source_[at] = u_source[q];
    }
}

double SparseCholesky::analyse() {
  cholmod_common& c = llt_.cholmod();
  c.nmethods = 1;
  c.method[0].ordering = CHOLMOD_NATURAL;  // permuted_ is already in the fill-reducing order
  c.postorder = 0;
  // Always supernodal LL^T: on the 800-particle Schur systems, where CHOLMOD's own rule (flops /
  // nnz(L) < 40) picked the simplicial LDL^T for part of the run, it takes 5.8 % fewer
  // instructions over the whole run (docs/performance.md, "Always supernodal"). With the natural
  // ordering on a lower triangle the supernodal factorization reads A as it is; the simplicial
  // one transposed it at every factorization.
  c.supernodal = CHOLMOD_SUPERNODAL;
  llt_.analyzePattern(permuted_);
  // A failed analysis leaves no factor: factorizing then dereferences null (a 3D full-KKT
  // system of 10^5 particles overflowed CHOLMOD's 32-bit sizes: "problem too large").
  if (llt_.info() != Eigen::Success || c.status < CHOLMOD_OK)
    throw std::runtime_error("CHOLMOD: the symbolic analysis failed (status " +
                             std::to_string(c.status) + (c.status == CHOLMOD_TOO_LARGE
                                 ? ": the factor is too large for CHOLMOD's 32-bit indices; "
                                   "use solvers.ip.linear = \"pcg\")"
                                 : ")"));
  factor_flops_ = c.fl;
  factor_nonzeros_ = c.lnz;
  return c.lnz;
}

bool SparseCholesky::carry_order(const Eigen::SparseMatrix<double>& A, const std::vector<int>& tags) {
  const int n = static_cast<int>(A.rows());
  if (n == 0 || static_cast<int>(tags.size()) != n || tags_.size() != inverse_.size() || inverse_.empty())
    return false;
  const int old_n = static_cast<int>(inverse_.size());  // a permutation (restore_ordering checks)
  // Sort keys: 2 x the old position for a kept row, 1 more than its last kept neighbour's key
  // for a new one (after it, before the next kept row), the end for a new row without any.
  std::vector<long> key(n, -1);
  const auto [old_low, old_high] = std::minmax_element(tags_.begin(), tags_.end());
  const auto [new_low, new_high] = std::minmax_element(tags.begin(), tags.end());
  const long low = std::min(*old_low, *new_low), high = std::max(*old_high, *new_high);
  if (high - low <= 4L * (n + old_n) + 1024) {
    // Old positions in a table over the tags' range: the rows' owners (particle indices and
    // -1 - sample) mostly span about the rows.
    std::vector<int> old_position(static_cast<size_t>(high - low + 1), -1);
    for (int k = 0; k < old_n; ++k) old_position[tags_[k] - low] = inverse_[k];
    for (int k = 0; k < n; ++k) {
      const int at = old_position[tags[k] - low];
      if (at >= 0) key[k] = 2L * at;
    }
  } else {
    // Tags spread wider (a few active rows among many owners): looked up by binary search.
    std::vector<std::pair<int, int>> old_position(old_n);
    for (int k = 0; k < old_n; ++k) old_position[k] = {tags_[k], inverse_[k]};
    std::sort(old_position.begin(), old_position.end());
    for (int k = 0; k < n; ++k) {
      const auto it = std::lower_bound(old_position.begin(), old_position.end(), std::make_pair(tags[k], -1));
      if (it != old_position.end() && it->first == tags[k]) key[k] = 2L * it->second;
    }
  }
  // A new row's kept neighbours, over A's lower triangle taken both ways (A may be stored whole
  // or as that triangle).
  const int* outer = A.outerIndexPtr();
  const int* inner = A.innerIndexPtr();
  std::vector<long> last(n, -1);
  for (int j = 0; j < n; ++j)
    for (int p = outer[j]; p < outer[j + 1]; ++p) {
      const int i = inner[p];
      if (i <= j) continue;
      if (key[i] < 0 && key[j] >= 0) last[i] = std::max(last[i], key[j]);
      if (key[j] < 0 && key[i] >= 0) last[j] = std::max(last[j], key[i]);
    }
  for (int k = 0; k < n; ++k)
    if (key[k] < 0) key[k] = last[k] >= 0 ? last[k] + 1 : 2L * old_n + 1;
  // A stable counting sort on the keys (0 .. 2 old_n + 1): rows of equal key keep their order.
  std::vector<int> first(static_cast<size_t>(2L * old_n + 3), 0);
  for (int k = 0; k < n; ++k) ++first[key[k] + 1];
  for (size_t c = 1; c < first.size(); ++c) first[c] += first[c - 1];
  inverse_.assign(n, 0);
  for (int k = 0; k < n; ++k) inverse_[k] = first[key[k]]++;
  return true;
}

namespace {
/// FNV-1a over a sparse pattern (outer and inner indices).
std::uint64_t pattern_hash(const int* outer, long outer_size, const int* inner, long nonzeros) {
  std::uint64_t h = 1469598103934665603ull;
  auto mix = [&](int v) {
    h ^= static_cast<std::uint32_t>(v);
    h *= 1099511628211ull;
  };
  mix(static_cast<int>(outer_size));
  for (long k = 0; k < outer_size; ++k) mix(outer[k]);
  for (long k = 0; k < nonzeros; ++k) mix(inner[k]);
  return h;
}
}  // namespace

CholeskyOrdering SparseCholesky::ordering() const {
  const std::uint64_t pattern =
      analysed_ ? pattern_hash(outer_.data(), static_cast<long>(outer_.size()), inner_.data(),
                               static_cast<long>(inner_.size()))
                : restored_pattern_;
  return {inverse_, tags_, ordered_lnz_, ordered_n_, pattern};
}

bool SparseCholesky::factorize(const Eigen::SparseMatrix<double>& A, LinearSolveTimings& timings,
                               const std::vector<int>* tags) {
  const int n = static_cast<int>(A.rows());
  const SerialBelow serial(n, serial_threshold);
  const bool same = analysed_ && static_cast<int>(outer_.size()) == n + 1 &&
                    static_cast<long>(inner_.size()) == A.nonZeros() &&
                    std::equal(outer_.begin(), outer_.end(), A.outerIndexPtr()) &&
                    std::equal(inner_.begin(), inner_.end(), A.innerIndexPtr());
  if (!same) {
    const auto start = Clock::now();
    // Other rows than the ordering's: another size, or (across steps) the same size with
    // other owners.
    const bool other_rows = static_cast<int>(inverse_.size()) != n || (tags && *tags != tags_);
    const bool carried = other_rows && tags && carry_order(A, *tags);
    const bool fresh = other_rows && !carried;
    timings.carried_orderings += carried;
    if (fresh) {
      order_and_analyse(A, timings);
    } else {
      permute_pattern(A);
      const double lnz = analyse();
      // Per row of A: the size is allowed to change with the active set.
      if (lnz > reorder_growth * ordered_lnz_ * n / std::max(1, ordered_n_)) order_and_analyse(A, timings);
    }
    if (tags) tags_ = *tags;
    timings.analysis_s += seconds_since(start);
    outer_.assign(A.outerIndexPtr(), A.outerIndexPtr() + n + 1);
    inner_.assign(A.innerIndexPtr(), A.innerIndexPtr() + A.nonZeros());
    analysed_ = true;
    // After restore_ordering: the saved solver had analysed this very pattern already.
    const bool repeated = restored_pattern_ != 0 && !fresh && !carried &&
                          restored_pattern_ == pattern_hash(outer_.data(), n + 1, inner_.data(), A.nonZeros());
    restored_pattern_ = 0;
    if (!repeated) ++timings.analyses;
  }
  const double* values = A.valuePtr();
  double* target = permuted_.valuePtr();
  for (long at = 0; at < permuted_.nonZeros(); ++at) target[at] = values[source_[at]];
  llt_.factorize(permuted_);
  ++timings.factorizations;
  timings.last_size = n;
  timings.last_nonzeros = permuted_.nonZeros();
  return llt_.info() == Eigen::Success;
}

template <class Dense>
Dense SparseCholesky::solve_in_order(const Dense& b) const {
  // P A P^T was factorized: permute the right-hand sides in, solve, permute back.
  const SerialBelow serial(static_cast<int>(b.rows()), serial_threshold);
  Dense permuted(b.rows(), b.cols());
  for (int i = 0; i < b.rows(); ++i) permuted.row(inverse_[i]) = b.row(i);
  const Dense y = llt_.solve(permuted);
  Dense x(b.rows(), b.cols());
  for (int i = 0; i < b.rows(); ++i) x.row(i) = y.row(inverse_[i]);
  return x;
}

Eigen::VectorXd SparseCholesky::solve(const Eigen::VectorXd& b) const { return solve_in_order(b); }
Eigen::MatrixXd SparseCholesky::solve(const Eigen::MatrixXd& b) const { return solve_in_order(b); }

Eigen::SparseMatrix<double> assemble_hessian(const StructuredHessian& h) {
  Eigen::SparseMatrix<double> H = block_diagonal(h.blocks, h.block_size);
  if (h.rows.rows() > 0) {
    const Eigen::SparseMatrix<double> R = h.rows;  // column-major copy
    const Eigen::SparseMatrix<double> WR = h.weights.asDiagonal() * R;
    H += Eigen::SparseMatrix<double>(R.transpose()) * WR;
  }
  if (h.has_extra()) {
    Eigen::SparseMatrix<double> extra(h.size(), h.size());
    extra.setFromTriplets(h.extra.begin(), h.extra.end());
    H += extra;
  }
  H.makeCompressed();
  return H;
}

Eigen::VectorXd FullCholeskyStep::solve(const StructuredHessian& h, const Eigen::VectorXd& rhs,
                                        Eigen::VectorXd* multipliers, LinearSolveTimings& timings) {
  auto start = Clock::now();
  const Eigen::SparseMatrix<double> H = assemble_hessian(h);
  if (!cholesky_.factorize(H, timings))
    throw std::runtime_error("CHOLMOD: the Hessian is not positive definite");
  timings.factorization_s += seconds_since(start);
  start = Clock::now();
  Eigen::VectorXd p = cholesky_.solve(rhs);
  if (multipliers) {
    // lambda = W R p: the same multipliers the Schur path produces.
    *multipliers = h.rows.rows() > 0 ? Eigen::VectorXd(h.weights.cwiseProduct(h.rows * p))
                                     : Eigen::VectorXd();
  }
  timings.solve_s += seconds_since(start);
  return p;
}

bool FullCholeskyStep::resolve(const Eigen::SparseMatrix<double>& rhs, Eigen::MatrixXd& p,
                               LinearSolveTimings& timings) {
  const auto start = Clock::now();
  p = cholesky_.solve(Eigen::MatrixXd(rhs));
  timings.solve_s += seconds_since(start);
  return true;
}

Eigen::VectorXd SchurCholeskyStep::solve(const StructuredHessian& h, const Eigen::VectorXd& rhs,
                                         Eigen::VectorXd* multipliers, LinearSolveTimings& timings) {
  auto start = Clock::now();
  form_schur_system(h, system_);
  const int m = system_.size();
  if (multipliers) multipliers->setZero(h.weights.size());
  factor_current_ = false;
  if (m == 0) {
    timings.factorization_s += seconds_since(start);
    return schur_back_substitute(system_, rhs, Eigen::VectorXd());
  }
  // The rows' owners name S's unknowns across solves, where the Hessian has one for every row.
  const bool named = schur_row_names(h, system_, tags_);
  named_ = named;
  carried_.resize(m);
  for (int k = 0; k < m; ++k) carried_[k] = h.weights[system_.active[k]] > 0;
  timings.factorization_s += seconds_since(start);

  start = Clock::now();
  const Eigen::VectorXd b = schur_rhs(system_, rhs);
  Eigen::VectorXd lambda, p;
  // An earlier factorization of this minimization serves where it was made for the same rows.
  const bool reusable = reuse_ && named && factor_of_minimization_ && tags_ == factor_tags_ && rows_only_joined();
  const Reuse reuse = reusable ? solve_on_last_factor(rhs, b, lambda, timings) : Reuse::not_tried;
  if (reuse == Reuse::solved) p = schur_back_substitute(system_, rhs, lambda);
  // An inexact step must still descend (rhs = -g): where it does not, the factorization decides.
  if (reuse == Reuse::solved && rhs.dot(p) > 0) {
    ++timings.reused_solves;
  } else {
    timings.reuse_fallbacks += reuse != Reuse::not_tried;
    timings.solve_s += seconds_since(start);
    start = Clock::now();
    factorize(named, timings);
    timings.factorization_s += seconds_since(start);
    start = Clock::now();
    lambda = cholesky_.solve(b);
    p = schur_back_substitute(system_, rhs, lambda);
  }
  if (multipliers)
    for (int k = 0; k < m; ++k) (*multipliers)[system_.active[k]] = lambda[k];
  timings.solve_s += seconds_since(start);
  return p;
}

void SchurCholeskyStep::factorize(bool named, LinearSolveTimings& timings) {
  // Until it succeeds the factor is of no S: a caught failure must not leave it reusable.
  factor_of_minimization_ = factor_current_ = false;
  if (!cholesky_.factorize(system_.S, timings, named ? &tags_ : nullptr))
    throw std::runtime_error("CHOLMOD: the Schur complement is not positive definite");
  factor_of_minimization_ = named;
  factor_tags_ = tags_;
  factor_carried_ = carried_;
  factor_current_ = true;
}

int SchurCholeskyStep::reuse_iterations() const {
  // One iteration: a solve with the factor (4 nnz(L) flops, read from memory at a fraction of
  // the rate the factorization's dense blocks run at: weighted solve_flop_weight), a product with
  // S's lower triangle (4 per entry) and the lift w = B^-1 R_a^T z (2 per entry of R_a and B^-1).
  const double per_iteration = solve_flop_weight * 4.0 * cholesky_.factor_nonzeros() +
                               4.0 * system_.S.nonZeros() + 2.0 * system_.Ra.nonZeros() +
                               2.0 * system_.B_inverse.nonZeros();
  const double affordable = per_iteration > 0 ? reuse_budget_ * cholesky_.factor_flops() / per_iteration : 0.0;
  return static_cast<int>(std::min(affordable, static_cast<double>(reuse_max_iterations)));
}

bool SchurCholeskyStep::rows_only_joined() const {
  // An identity row of the factor (w = 0 then) may carry weight now, not the other way round.
  for (size_t k = 0; k < carried_.size(); ++k)
    if (factor_carried_[k] && !carried_[k]) return false;
  return true;
}

SchurCholeskyStep::Reuse SchurCholeskyStep::solve_on_last_factor(const Eigen::VectorXd& rhs,
                                                                 const Eigen::VectorXd& b, Eigen::VectorXd& lambda,
                                                                 LinearSolveTimings& timings) const {
  // Preconditioned CG from lambda = 0, carrying the step p = B^-1 (rhs - R_a^T lambda) along:
  // p moves by -a u with u = B^-1 R_a^T d for the search direction d.
  const int m = system_.size();
  const auto S = system_.S.selfadjointView<Eigen::Lower>();
  auto lift = [&](const Eigen::VectorXd& y) -> Eigen::VectorXd {
    return system_.B_inverse * (system_.Ra.transpose() * y);
  };
  const double floor = reuse_floor * step_tolerance_;
  const int budget = reuse_iterations();
  if (budget < reuse_min_iterations) return Reuse::not_tried;
  // A row that joined since the factorization (weight 0 then) is an identity row of the factor,
  // decoupled from the others: the preconditioner scales it by its diagonal in S instead.
  // (Bordering the factor with the joined rows' new couplings took fewer CG iterations in 2D
  // and more in 3D, where the bordered complement is often indefinite.)
  std::vector<std::pair<int, double>> joined;
  for (int k = 0; k < m; ++k)
    if (carried_[k] && !factor_carried_[k]) joined.emplace_back(k, system_.S.valuePtr()[system_.S.outerIndexPtr()[k]]);
  auto precondition = [&](const Eigen::VectorXd& residual) {
    Eigen::VectorXd z = cholesky_.solve(residual);
    for (const auto& [k, diagonal] : joined) z[k] = residual[k] / diagonal;
    return z;
  };
  if (b.lpNorm<Eigen::Infinity>() == 0) {  // lambda = 0 exactly
    lambda = Eigen::VectorXd::Zero(m);
    return Reuse::solved;
  }
  Eigen::VectorXd x = Eigen::VectorXd::Zero(m), r = b, z = precondition(r), d = z;
  Eigen::VectorXd p = system_.B_inverse * rhs, u = lift(z);
  double rz = r.dot(z);
  for (int it = 0; it < budget; ++it) {
    const Eigen::VectorXd q = S * d;
    const double curvature = d.dot(q);
    if (!(curvature > 0) || !(rz > 0)) return Reuse::failed;
    const double a = rz / curvature;
    x += a * d;
    r -= a * q;
    p -= a * u;
    z = precondition(r);
    const Eigen::VectorXd w = lift(z);  // ~ the step's remaining error; z ~ lambda's
    ++timings.reuse_cg_iterations;
    // The step to its accuracy, and the multipliers (the pressures written out) to theirs.
    if (w.lpNorm<Eigen::Infinity>() <= std::max(reuse_accuracy_ * p.lpNorm<Eigen::Infinity>(), floor) &&
        z.lpNorm<Eigen::Infinity>() <= reuse_accuracy_ * x.lpNorm<Eigen::Infinity>()) {
      lambda = std::move(x);
      return Reuse::solved;
    }
    const double rz_next = r.dot(z), beta = rz_next / rz;
    d = z + beta * d;
    u = w + beta * u;
    rz = rz_next;
  }
  return Reuse::failed;
}

bool SchurCholeskyStep::resolve(const Eigen::SparseMatrix<double>& rhs, Eigen::MatrixXd& p,
                                LinearSolveTimings& timings) {
  // p = B^-1 (rhs - R_a^T lambda), S lambda = R_a B^-1 rhs, for all columns at once, on a
  // factorization of the last solve's S (made now if that solve took an earlier one).
  if (system_.size() > 0 && !factor_current_) {
    const auto start = Clock::now();
    factorize(named_, timings);
    timings.factorization_s += seconds_since(start);
  }
  const auto start = Clock::now();
  Eigen::MatrixXd reduced(rhs);
  if (system_.size() > 0) {
    const Eigen::SparseMatrix<double> projected = system_.RB * rhs;
    reduced -= system_.Ra.transpose() * cholesky_.solve(Eigen::MatrixXd(projected));
  }
  p = system_.B_inverse * reduced;
  timings.solve_s += seconds_since(start);
  return true;
}

std::unique_ptr<NewtonStepSolver> make_newton_step_solver(const std::string& name,
                                                          const LinearSolveSettings& settings) {
  if (name == "full") return std::make_unique<FullCholeskyStep>();
  if (name == "schur") return std::make_unique<SchurCholeskyStep>(settings);
  if (name == "pcg")
    return std::make_unique<PcgStep>(settings.pcg_row_tolerance, settings.pcg_max_iterations,
                                     settings.reuse_preconditioner, settings.pcg_preconditioner_drop);
  throw std::invalid_argument("unknown linear solve '" + name + "' (expected full, schur or pcg)");
}

}  // namespace ipsph
