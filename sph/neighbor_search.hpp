#pragma once
// Uniform cell grid neighbour search (cell size = search radius), parallel with OpenMP.
//
// The grid is built over one point set (the "sources"); queries come from any point set.
// Results are compressed rows (CSR) with neighbours of every query point sorted by index,
// so they are identical to a brute-force search and independent of the thread count.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <omp.h>
#include <stdexcept>
#include <vector>

#include "sph/types.hpp"

namespace ipsph {

/// Compressed neighbour lists: the neighbours of query point i are
/// index[offset[i] .. offset[i+1]).
struct NeighborList {
  std::vector<int> offset{0};
  std::vector<int> index;

  int size() const { return static_cast<int>(offset.size()) - 1; }
  int count(int i) const { return offset[i + 1] - offset[i]; }
  template <class F>
  void for_each(int i, F&& f) const {
    for (int k = offset[i]; k < offset[i + 1]; ++k) f(index[k]);
  }
};

template <int Dim>
class CellGrid {
 public:
  /// Builds the grid over the columns of `sources` with cell size `radius`.
  void build(const Points<Dim>& sources, double radius) {
    if (!(radius > 0)) throw std::invalid_argument("CellGrid: radius must be positive");
    radius_ = radius;
    sources_ = &sources;
    const int n = static_cast<int>(sources.cols());
    cell_of_.assign(n, 0);
    order_.resize(n);
    if (n == 0) {
      cell_start_.assign(2, 0);
      dense_ = true;
      cells_ = Eigen::Matrix<int64_t, Dim, 1>::Ones();
      origin_.setZero();
      return;
    }
    if (!sources.allFinite()) throw std::runtime_error("CellGrid: non-finite particle position");
    origin_ = sources.rowwise().minCoeff();
    const Vec<Dim> extent = sources.rowwise().maxCoeff() - origin_;
    double total = 1;
    for (int d = 0; d < Dim; ++d) {
      cells_[d] = static_cast<int64_t>(std::floor(extent[d] / radius)) + 1;
      total *= static_cast<double>(cells_[d]);
    }
    if (total > 9.0e18) throw std::runtime_error("CellGrid: particle cloud too large for the grid");
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) cell_of_[i] = key(coords(sources.col(i)));
    // Dense counting sort when the grid is small against the point count, else a sorted index.
    dense_ = total <= std::max(8.0 * n, 1.0e6);
    if (dense_) {
      const int64_t ncell = static_cast<int64_t>(total);
      cell_start_.assign(ncell + 1, 0);
      for (int i = 0; i < n; ++i) ++cell_start_[cell_of_[i] + 1];
      for (int64_t c = 0; c < ncell; ++c) cell_start_[c + 1] += cell_start_[c];
      std::vector<int> fill(cell_start_.begin(), cell_start_.end() - 1);
      for (int i = 0; i < n; ++i) order_[fill[cell_of_[i]]++] = i;
    } else {
      for (int i = 0; i < n; ++i) order_[i] = i;
      std::stable_sort(order_.begin(), order_.end(),
                       [&](int a, int b) { return cell_of_[a] < cell_of_[b]; });
      sorted_keys_.resize(n);
      for (int i = 0; i < n; ++i) sorted_keys_[i] = cell_of_[order_[i]];
    }
  }

  double radius() const { return radius_; }

  /// Calls f(j) for every source j with |p - x_j| < radius (strict), in no particular order.
  template <class F>
  void for_each_near(const Vec<Dim>& p, F&& f) const {
    const double r2 = radius_ * radius_;
    for_each_cell_near(p, [&](int begin, int end) {
      for (int t = begin; t < end; ++t) {
        const int j = order_[t];
        if ((sources_->col(j) - p).squaredNorm() < r2) f(j);
      }
    });
  }

  /// Writes to out[used ..], unsorted, every source j != skip with |p - x_j| < radius (the
  /// sources for_each_near finds), growing `out` as needed, and returns the new used length.
  /// Branch-free on the distance test: about two candidates in three of the block of cells
  /// lie outside the radius, unpredictably.
  size_t append_near(const Vec<Dim>& p, int skip, std::vector<int>& out, size_t used) const {
    size_t candidates = 0;
    for_each_cell_near(p, [&](int begin, int end) { candidates += static_cast<size_t>(end - begin); });
    if (out.size() < used + candidates) out.resize(std::max(2 * out.size(), used + candidates));
    const double r2 = radius_ * radius_;
    int* write = out.data() + used;
    size_t found = 0;
    for_each_cell_near(p, [&](int begin, int end) {
      for (int t = begin; t < end; ++t) {
        const int j = order_[t];
        write[found] = j;
        found += static_cast<size_t>(((sources_->col(j) - p).squaredNorm() < r2) & (j != skip));
      }
    });
    return used + found;
  }

  /// Sorts a neighbour list in place: insertion sort for the lists of a few dozen a query
  /// finds (std::sort's introsort paid its partitioning on them), std::sort beyond.
  static void sort_short(int* first, int* last) {
    if (last - first > 64) return std::sort(first, last);
    for (int* p = first + 1; p < last; ++p) {
      const int v = *p;
      int* q = p;
      for (; q > first && q[-1] > v; --q) *q = q[-1];
      *q = v;
    }
  }

  /// Neighbour lists of every column of `queries` among the sources (sorted by index).
  /// With exclude_self, query i skips source i (use when queries and sources are one set).
  /// One pass over the cells: each thread gathers its contiguous (static) share of the queries
  /// into a buffer of its own, and the buffers are concatenated in thread order.
  NeighborList query(const Points<Dim>& queries, bool exclude_self) const {
    const int n = static_cast<int>(queries.cols());
    NeighborList list;
    list.offset.assign(n + 1, 0);
    std::vector<std::vector<int>> found(omp_get_max_threads());
#pragma omp parallel
    {
      std::vector<int>& mine = found[omp_get_thread_num()];
      size_t used = 0;
#pragma omp for schedule(static)
      for (int i = 0; i < n; ++i) {
        const size_t begin = used;
        used = append_near(queries.col(i), exclude_self ? i : -1, mine, used);
        sort_short(mine.data() + begin, mine.data() + used);
        list.offset[i + 1] = static_cast<int>(used - begin);
      }
      mine.resize(used);
    }
    for (int i = 0; i < n; ++i) list.offset[i + 1] += list.offset[i];
    list.index.reserve(list.offset[n]);
    for (const std::vector<int>& part : found) list.index.insert(list.index.end(), part.begin(), part.end());
    return list;
  }

 private:
  /// Calls visit(begin, end) with the range of order_ of every cell within one cell of p's.
  template <class Visit>
  void for_each_cell_near(const Vec<Dim>& p, Visit&& visit) const {
    if (sources_ == nullptr || sources_->cols() == 0) return;
    Eigen::Matrix<int64_t, Dim, 1> lo, hi;
    for (int d = 0; d < Dim; ++d) {
      const double u = (p[d] - origin_[d]) / radius_;
      if (!(u > -2.0 && u < static_cast<double>(cells_[d]) + 1.0)) return;  // also NaN
      // Sources were binned with their own rounding: a pair at distance just below the radius
      // can sit two rounded cells apart, so widen the range by a relative hair.
      const double slack = 1e-9 * (1.0 + std::abs(u));
      lo[d] = std::max<int64_t>(static_cast<int64_t>(std::floor(u - 1.0 - slack)), 0);
      hi[d] = std::min<int64_t>(static_cast<int64_t>(std::floor(u + 1.0 + slack)), cells_[d] - 1);
      if (lo[d] > hi[d]) return;
    }
    Eigen::Matrix<int64_t, Dim, 1> q = lo;
    while (true) {
      int begin, end;
      range(key(q), begin, end);
      if (begin < end) visit(begin, end);
      int d = 0;
      for (; d < Dim; ++d) {
        if (++q[d] <= hi[d]) break;
        q[d] = lo[d];
      }
      if (d == Dim) break;
    }
  }

  Eigen::Matrix<int64_t, Dim, 1> coords(const Vec<Dim>& p) const {
    Eigen::Matrix<int64_t, Dim, 1> c;
    for (int d = 0; d < Dim; ++d) {
      c[d] = static_cast<int64_t>(std::floor((p[d] - origin_[d]) / radius_));
      c[d] = std::clamp<int64_t>(c[d], 0, cells_[d] - 1);
    }
    return c;
  }
  int64_t key(const Eigen::Matrix<int64_t, Dim, 1>& c) const {
    int64_t k = c[Dim - 1];
    for (int d = Dim - 2; d >= 0; --d) k = k * cells_[d] + c[d];
    return k;
  }
  void range(int64_t k, int& begin, int& end) const {
    if (dense_) {
      begin = cell_start_[k];
      end = cell_start_[k + 1];
    } else {
      auto lo = std::lower_bound(sorted_keys_.begin(), sorted_keys_.end(), k);
      auto hi = std::upper_bound(lo, sorted_keys_.end(), k);
      begin = static_cast<int>(lo - sorted_keys_.begin());
      end = static_cast<int>(hi - sorted_keys_.begin());
    }
  }

  double radius_ = 1;
  const Points<Dim>* sources_ = nullptr;
  Vec<Dim> origin_ = Vec<Dim>::Zero();
  Eigen::Matrix<int64_t, Dim, 1> cells_;
  bool dense_ = true;
  std::vector<int64_t> cell_of_;
  std::vector<int> order_;
  std::vector<int> cell_start_;
  std::vector<int64_t> sorted_keys_;
};

/// The pairs of `candidates` (lists of queries among sources, sorted) within `radius`, by the
/// comparison CellGrid makes (|x_j - p|^2 < radius^2, strict): when the candidates hold every
/// pair within `radius`, this is CellGrid<Dim>::query's list, bit for bit, without a search.
template <int Dim>
NeighborList filter_within(const NeighborList& candidates, const Points<Dim>& queries,
                           const Points<Dim>& sources, double radius) {
  const int n = candidates.size();
  const double r2 = radius * radius;
  NeighborList list;
  list.offset.assign(n + 1, 0);
  list.index.resize(candidates.index.size());
  // Each query's survivors are compacted in place within its own candidate range, branch-free;
  // the ranges are then closed up in order.
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    const Vec<Dim> p = queries.col(i);
    int* write = list.index.data() + candidates.offset[i];
    int kept = 0;
    for (int k = candidates.offset[i]; k < candidates.offset[i + 1]; ++k) {
      const int j = candidates.index[k];
      write[kept] = j;
      kept += static_cast<int>((sources.col(j) - p).squaredNorm() < r2);
    }
    list.offset[i + 1] = kept;
  }
  int at = 0;
  for (int i = 0; i < n; ++i) {
    const int kept = list.offset[i + 1];
    if (at < candidates.offset[i])  // moved down: the target starts before the source
      std::copy_n(list.index.begin() + candidates.offset[i], kept, list.index.begin() + at);
    at += kept;
    list.offset[i + 1] = at;
  }
  list.index.resize(at);
  return list;
}

/// Brute-force reference (O(N M)); used by tests and as a definition.
template <int Dim>
NeighborList brute_force_neighbors(const Points<Dim>& queries, const Points<Dim>& sources,
                                   double radius, bool exclude_self) {
  NeighborList list;
  const double r2 = radius * radius;
  for (int i = 0; i < queries.cols(); ++i) {
    for (int j = 0; j < sources.cols(); ++j) {
      if (exclude_self && i == j) continue;
      if ((queries.col(i) - sources.col(j)).squaredNorm() < r2) list.index.push_back(j);
    }
    list.offset.push_back(static_cast<int>(list.index.size()));
  }
  return list;
}

/// Permutation that orders points along a Morton (Z-order) curve of cells of size `cell`:
/// result[k] is the old index of the point that goes to position k.
template <int Dim>
std::vector<int> morton_order(const Points<Dim>& points, double cell) {
  const int n = static_cast<int>(points.cols());
  std::vector<int> perm(n);
  for (int i = 0; i < n; ++i) perm[i] = i;
  if (n == 0) return perm;
  const Vec<Dim> origin = points.rowwise().minCoeff();
  const int bits = 63 / Dim;
  std::vector<uint64_t> code(n, 0);
  for (int i = 0; i < n; ++i) {
    uint64_t c = 0;
    uint64_t coord[3] = {0, 0, 0};
    for (int d = 0; d < Dim; ++d) {
      double v = std::floor((points(d, i) - origin[d]) / cell);
      v = std::clamp(v, 0.0, static_cast<double>((uint64_t{1} << bits) - 1));
      coord[d] = static_cast<uint64_t>(v);
    }
    for (int b = bits - 1; b >= 0; --b)
      for (int d = Dim - 1; d >= 0; --d) c = (c << 1) | ((coord[d] >> b) & 1u);
    code[i] = c;
  }
  std::stable_sort(perm.begin(), perm.end(), [&](int a, int b) { return code[a] < code[b]; });
  return perm;
}

}  // namespace ipsph
