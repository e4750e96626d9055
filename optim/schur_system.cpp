#include "optim/schur_system.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cassert>
#include <stdexcept>

namespace ipsph {

namespace {

using RowMatrix = Eigen::SparseMatrix<double, Eigen::RowMajor>;

/// B_inverse = blockdiag(B_i^{-1}), refilled in place when its structure already fits.
template <int Size>
void invert_blocks(const Eigen::MatrixXd& blocks, Eigen::SparseMatrix<double>& B) {
  const int n = static_cast<int>(blocks.cols());
  const bool fits =
      B.rows() == n && B.isCompressed() && B.nonZeros() == static_cast<long>(n) * Size;
  if (!fits) {
    B.resize(n, n);
    B.reserve(Eigen::VectorXi::Constant(n, Size));
    for (int c = 0; c < n; ++c)
      for (int r = 0; r < Size; ++r) B.insert((c / Size) * Size + r, c) = 0.0;
    B.makeCompressed();
  }
  double* values = B.valuePtr();  // column c holds rows base .. base + Size - 1
  for (int b = 0; b < n / Size; ++b) {
    // A fixed-size copy: the closed-form inverse (a dynamic block would take the LU path).
    const Eigen::Matrix<double, Size, Size> block = blocks.template block<Size, Size>(0, b * Size);
    const Eigen::Matrix<double, Size, Size> inverse = block.inverse();
    for (int c = 0; c < Size; ++c)
      for (int r = 0; r < Size; ++r) values[(b * Size + c) * Size + r] = inverse(r, c);
  }
}

void invert_blocks_dynamic(const Eigen::MatrixXd& blocks, int size,
                           Eigen::SparseMatrix<double>& B) {
  const int n = static_cast<int>(blocks.cols());
  B.resize(n, n);
  B.reserve(Eigen::VectorXi::Constant(n, size));
  for (int b = 0; b < n / size; ++b) {
    const Eigen::MatrixXd inverse = blocks.middleCols(b * size, size).inverse();
    for (int c = 0; c < size; ++c)
      for (int r = 0; r < size; ++r) B.insert(b * size + r, b * size + c) = inverse(r, c);
  }
  B.makeCompressed();
}

void block_diagonal_inverse(const Eigen::MatrixXd& blocks, int size,
                            Eigen::SparseMatrix<double>& B) {
  if (size == 1) return invert_blocks<1>(blocks, B);
  if (size == 2) return invert_blocks<2>(blocks, B);
  if (size == 3) return invert_blocks<3>(blocks, B);
  invert_blocks_dynamic(blocks, size, B);
}

/// RB's structure: every node a row of R touches, as a whole block of `size` columns; and for
/// every entry of R, the position in RB of the first entry of its node's block.
template <int Size>
void build_rb_structure(const RowMatrix& R, int block_size, RowMatrix& RB,
                        std::vector<int>& block_of_entry) {
  const int size = Size > 0 ? Size : block_size;  // a constant divisor: no integer division per entry
  const int m = static_cast<int>(R.rows());
  const int* outer = R.outerIndexPtr();
  const int* inner = R.innerIndexPtr();
  std::vector<int> start(m + 1, 0);
  for (int k = 0; k < m; ++k) {
    int blocks = 0, last = -1;
    for (int p = outer[k]; p < outer[k + 1]; ++p)
      if (inner[p] / size != last) last = inner[p] / size, ++blocks;
    start[k + 1] = start[k] + blocks * size;
  }
  RB.resize(m, R.cols());
  RB.resizeNonZeros(start[m]);
  std::copy(start.begin(), start.end(), RB.outerIndexPtr());
  block_of_entry.resize(R.nonZeros());
  for (int k = 0; k < m; ++k) {
    int q = start[k] - size, last = -1;
    for (int p = outer[k]; p < outer[k + 1]; ++p) {
      const int node = inner[p] / size;
      if (node != last) {
        last = node;
        q += size;
        for (int d = 0; d < size; ++d) RB.innerIndexPtr()[q + d] = node * size + d;
      }
      block_of_entry[p] = q;
    }
  }
}

/// The incidence node -> (rows touching it, ascending; their block's position in RB). Rows of
/// weight 0 are in it too: their entries are zeros, so their couplings are, but the structure
/// does not depend on the weights.
template <int Size>
void build_incidence(const RowMatrix& RB, int block_size, int nodes, SchurPattern& pattern) {
  const int size = Size > 0 ? Size : block_size;
  const int m = static_cast<int>(RB.rows());
  const int* outer = RB.outerIndexPtr();
  const int* inner = RB.innerIndexPtr();
  pattern.node_start.assign(nodes + 1, 0);
  for (int k = 0; k < m; ++k)
    for (int q = outer[k]; q < outer[k + 1]; q += size) ++pattern.node_start[inner[q] / size + 1];
  for (int i = 0; i < nodes; ++i) pattern.node_start[i + 1] += pattern.node_start[i];
  pattern.node_row.resize(pattern.node_start[nodes]);
  pattern.node_offset.resize(pattern.node_start[nodes]);
  std::vector<int> fill(pattern.node_start.begin(), pattern.node_start.end() - 1);
  for (int k = 0; k < m; ++k)
    for (int q = outer[k]; q < outer[k + 1]; q += size) {
      const int t = fill[inner[q] / size]++;
      pattern.node_row[t] = k;
      pattern.node_offset[t] = q;
    }
}

/// S's structure (CSC, its lower triangle, the diagonal first in each column): rows k and l are
/// coupled where they share a node. The upper part of each column is gathered unsorted (the rows
/// k < l sharing a node with row l: at each node those before l, its rows being ascending) and
/// put in order by a transpose, which makes it the lower triangle (S is symmetric), O(nnz).
template <int Size>
void build_s_structure(const RowMatrix& RB, int block_size, SchurPattern& pattern,
                       Eigen::SparseMatrix<double>& S) {
  const int size = Size > 0 ? Size : block_size;
  const int m = static_cast<int>(RB.rows());
  const int* outer = RB.outerIndexPtr();
  const int* inner = RB.innerIndexPtr();
  const int* node_row = pattern.node_row.data();
  // Every visit writes its row and advances the cursor only for a row new to column l: about
  // two visits in three repeat a row, unpredictably, and a branch there cost more than the
  // write (the buffer holds all visits: the diagonal plus, over row l's nodes, their rows
  // k < l). A node touched by c rows is visited by each of them once per row before it:
  // c (c - 1) / 2 visits in all.
  size_t visits = static_cast<size_t>(m);
  for (size_t i = 0; i + 1 < pattern.node_start.size(); ++i) {
    const size_t c = static_cast<size_t>(pattern.node_start[i + 1] - pattern.node_start[i]);
    visits += c * (c - 1) / 2;
  }
  std::vector<int> marker(m, -1), start(m + 1, 0);
  // Kept across builds: grown, never cleared (every entry read is written first).
  std::vector<int>& rows = pattern.visits;
  if (rows.size() < visits) rows.resize(visits + visits / 4);
  int* out = rows.data();
  long count = 0;
  for (int l = 0; l < m; ++l) {
    out[count++] = l;
    marker[l] = l;
    for (int q = outer[l]; q < outer[l + 1]; q += size) {
      const int node = inner[q] / size;
      for (int t = pattern.node_start[node]; node_row[t] < l; ++t) {
        const int k = node_row[t];
        out[count] = k;
        count += marker[k] != l;
        marker[k] = l;
      }
    }
    start[l + 1] = static_cast<int>(count);
  }
  assert(static_cast<size_t>(count) <= visits);
  // Entry (k, l), k <= l, of the upper part becomes (l, k) of column k: columns are visited in
  // ascending l, so each column of the lower triangle comes out sorted, its diagonal first.
  std::vector<int> lower_start(m + 1, 0);
  for (long p = 0; p < count; ++p) ++lower_start[rows[p] + 1];
  for (int k = 0; k < m; ++k) lower_start[k + 1] += lower_start[k];
  S.resize(m, m);
  S.resizeNonZeros(count);
  std::copy(lower_start.begin(), lower_start.end(), S.outerIndexPtr());
  std::vector<int> cursor(lower_start.begin(), lower_start.end() - 1);
  for (int l = 0; l < m; ++l)
    for (int p = start[l]; p < start[l + 1]; ++p) S.innerIndexPtr()[cursor[rows[p]]++] = l;
  std::fill(S.valuePtr(), S.valuePtr() + count, 0.0);
  pattern.position.assign(m, 0);
}

/// Whether every node a row of R touches has all `size` of its entries in that row (then R and
/// R B^{-1} have the same structure, block for block).
template <int Size>
bool whole_node_blocks(const RowMatrix& R, int block_size) {
  const int size = Size > 0 ? Size : block_size;
  const int* inner = R.innerIndexPtr();
  for (int k = 0; k < R.rows(); ++k) {
    const int end = R.outerIndexPtr()[k + 1];
    for (int p = R.outerIndexPtr()[k]; p < end; p += size) {
      if (inner[p] % size != 0 || p + size > end) return false;
      for (int d = 1; d < size; ++d)
        if (inner[p + d] != inner[p] + d) return false;
    }
  }
  return true;
}

template <int Size>
void build_pattern(const StructuredHessian& h, SchurSystem& system) {
  SchurPattern& pattern = system.pattern;
  const RowMatrix& R = h.rows;
  const int m = static_cast<int>(R.rows());
  pattern.rows_outer.assign(R.outerIndexPtr(), R.outerIndexPtr() + m + 1);
  pattern.rows_inner.assign(R.innerIndexPtr(), R.innerIndexPtr() + R.nonZeros());
  pattern.block_size = h.block_size;
  system.Ra = R;
  pattern.whole_blocks = whole_node_blocks<Size>(R, h.block_size);
  build_rb_structure<Size>(R, h.block_size, system.RB, pattern.block_of_entry);
  build_incidence<Size>(system.RB, h.block_size, h.nodes(), pattern);
  build_s_structure<Size>(system.RB, h.block_size, pattern, system.S);
  system.active.resize(m);
  for (int k = 0; k < m; ++k) system.active[k] = k;
  pattern.valid = true;
  ++system.pattern_builds;
}

bool same_structure(const SchurPattern& pattern, const StructuredHessian& h) {
  const RowMatrix& R = h.rows;
  return pattern.valid && pattern.block_size == h.block_size &&
         static_cast<long>(pattern.rows_outer.size()) == R.rows() + 1 &&
         static_cast<long>(pattern.rows_inner.size()) == R.nonZeros() &&
         std::equal(pattern.rows_outer.begin(), pattern.rows_outer.end(), R.outerIndexPtr()) &&
         std::equal(pattern.rows_inner.begin(), pattern.rows_inner.end(), R.innerIndexPtr());
}

/// Ra = R with the rows of weight 0 zeroed; RB = Ra B^{-1}, node block by node block. Size: the
/// block size, or 0 for any (as fill_s).
template <int Size>
void fill_rows(const StructuredHessian& h, SchurSystem& system) {
  const std::vector<int>& block_of_entry = system.pattern.block_of_entry;
  const int size = Size > 0 ? Size : h.block_size;
  const int m = static_cast<int>(h.rows.rows());
  const int* outer = h.rows.outerIndexPtr();
  const int* inner = h.rows.innerIndexPtr();
  const double* r = h.rows.valuePtr();
  double* ra = system.Ra.valuePtr();
  double* rb = system.RB.valuePtr();
  const double* binv = system.B_inverse.valuePtr();  // column c: B^{-1}(base .. base + size, c)
  if (Size > 0 && system.pattern.whole_blocks) {
    // Every block of RB is one block of R: written once, in the order of the sums below (from
    // 0, entry by entry), without zeroing RB first.
    for (int k = 0; k < m; ++k) {
      const bool carried = h.weights[k] > 0;
      for (int p = outer[k]; p < outer[k + 1]; p += Size) {
        double v[Size > 0 ? Size : 1];
        for (int d = 0; d < Size; ++d) ra[p + d] = v[d] = carried ? r[p + d] : 0.0;
        const double* column = binv + static_cast<long>(inner[p]) * Size;  // Size columns
        double* block = rb + block_of_entry[p];
        for (int c = 0; c < Size; ++c) {
          double sum = 0.0;
          for (int d = 0; d < Size; ++d) sum += column[d * Size + c] * v[d];
          block[c] = sum;
        }
      }
    }
    return;
  }
  std::fill(rb, rb + system.RB.nonZeros(), 0.0);
  for (int k = 0; k < m; ++k) {
    const bool carried = h.weights[k] > 0;
    for (int p = outer[k]; p < outer[k + 1]; ++p) {
      const double v = carried ? r[p] : 0.0;
      ra[p] = v;
      if (v == 0.0) continue;
      // (r^T B^{-1})_c = sum_c' r_c' B^{-1}(c', c), B^{-1} symmetric: column inner[p] of B^{-1}.
      const double* column = binv + static_cast<long>(inner[p]) * size;
      double* block = rb + block_of_entry[p];
      for (int d = 0; d < size; ++d) block[d] += column[d] * v;
    }
  }
}

/// S_kl = W^{-1}_kl + sum_c RB_k(c) R_l(c), k >= l, on the fixed pattern: column l summed over
/// the entries of row l (in column order: the same sums whatever other rows S carries). Rows of
/// weight 0 get 1 on the diagonal. Size: the block size, or 0 for any (given at run time; the
/// fixed sizes let the compiler unroll the block sums).
template <int Size>
void fill_s(const StructuredHessian& h, SchurSystem& system) {
  SchurPattern& pattern = system.pattern;
  const int size = Size > 0 ? Size : h.block_size;
  const int m = system.size();
  Eigen::SparseMatrix<double>& S = system.S;
  const int* s_outer = S.outerIndexPtr();
  const int* s_inner = S.innerIndexPtr();
  double* s = S.valuePtr();
  std::fill(s, s + S.nonZeros(), 0.0);
  const int* outer = system.Ra.outerIndexPtr();
  const int* inner = system.Ra.innerIndexPtr();
  const double* ra = system.Ra.valuePtr();
  const double* rb = system.RB.valuePtr();
  int* position = pattern.position.data();
  const int* rows = pattern.node_row.data();
  std::vector<double> v(size);
  // Row l's first entry among a node's rows: the node's rows are ascending and rows visit
  // their nodes in that same order, so the carried row l is the next one at each of its nodes.
  std::vector<int> next_at_node(pattern.node_start.begin(), pattern.node_start.end() - 1);
  for (int l = 0; l < m; ++l) {
    for (int p = s_outer[l]; p < s_outer[l + 1]; ++p) position[s_inner[p]] = p;
    // Row l's entries node by node (columns are sorted: a node's entries are consecutive):
    // one pass over the rows sharing the node adds the whole block's sum r_l,i . RB_k,i.
    for (int e = outer[l]; e < outer[l + 1];) {
      const int node = inner[e] / size;
      bool any = false;
      if (Size > 0 && pattern.whole_blocks) {
        for (int d = 0; d < size; ++d, ++e) {
          v[d] = ra[e];
          any = any || ra[e] != 0.0;
        }
      } else {
        std::fill(v.begin(), v.end(), 0.0);
        for (; e < outer[l + 1] && inner[e] / size == node; ++e) {
          v[inner[e] % size] = ra[e];
          any = any || ra[e] != 0.0;
        }
      }
      int t = next_at_node[node]++;
      assert(rows[t] == l);
      if (!any) continue;
      const int end = pattern.node_start[node + 1];
      for (; t < end; ++t) {
        const double* block = rb + pattern.node_offset[t];
        double sum = 0;
        for (int d = 0; d < size; ++d) sum += block[d] * v[d];
        s[position[rows[t]]] += sum;
      }
    }
    s[s_outer[l]] += h.weights[l] > 0 ? 1.0 / h.weights[l] : 1.0;  // the diagonal comes first
  }
}

/// The pattern (built where R's structure changed), then the values, for one block size (0: any).
template <int Size>
void form_on_pattern(const StructuredHessian& h, SchurSystem& system) {
  if (!same_structure(system.pattern, h)) build_pattern<Size>(h, system);
  fill_rows<Size>(h, system);
  fill_s<Size>(h, system);
}

}  // namespace

void form_schur_system(const StructuredHessian& h, SchurSystem& system) {
  if (h.has_extra())
    throw std::invalid_argument(
        "the Schur step needs H = B + R^T W R (no extra part): use the full solve");
  block_diagonal_inverse(h.blocks, h.block_size, system.B_inverse);
  if (h.rows.rows() == 0) {
    system.active.clear();
    system.S.resize(0, 0);
    system.pattern.valid = false;
    return;
  }
  if (h.block_size == 2)
    form_on_pattern<2>(h, system);
  else if (h.block_size == 3)
    form_on_pattern<3>(h, system);
  else
    form_on_pattern<0>(h, system);
}

bool schur_row_names(const StructuredHessian& hessian, const SchurSystem& system, std::vector<int>& names) {
  names.clear();
  if (static_cast<long>(hessian.row_owner.size()) != hessian.rows.rows()) return false;
  names.reserve(system.active.size());
  for (const int k : system.active) names.push_back(hessian.row_owner[k]);
  return true;
}

Eigen::SparseMatrix<double> whole_schur_matrix(const SchurSystem& system) {
  return system.S.selfadjointView<Eigen::Lower>();
}

Eigen::VectorXd schur_rhs(const SchurSystem& system, const Eigen::VectorXd& rhs) {
  return system.RB * rhs;
}

Eigen::VectorXd schur_back_substitute(const SchurSystem& system, const Eigen::VectorXd& rhs,
                                      const Eigen::VectorXd& lambda) {
  if (system.size() == 0) return system.B_inverse * rhs;
  Eigen::VectorXd reduced = rhs;  // rhs - R_a^T lambda, row by row
  const RowMatrix& Ra = system.Ra;
  for (int k = 0; k < Ra.rows(); ++k) {
    const double l = lambda[k];
    for (int p = Ra.outerIndexPtr()[k]; p < Ra.outerIndexPtr()[k + 1]; ++p)
      reduced[Ra.innerIndexPtr()[p]] -= Ra.valuePtr()[p] * l;
  }
  return system.B_inverse * reduced;
}

}  // namespace ipsph
