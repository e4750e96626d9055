#include "energy/bulk_energy.hpp"

#include "energy/assembly.hpp"
#include "energy/pair_slopes.hpp"

#include <algorithm>
#include <initializer_list>
#include <iterator>

namespace ipsph {

namespace {

using RowMatrix = Eigen::SparseMatrix<double, Eigen::RowMajor>;

/// Pair-block matrix c * hess W(r), projected to PSD when `project` (closed form: the
/// eigenvectors are r_hat with eigenvalue c W'' and the directions across it with c W'/r).
template <int Dim>
Mat<Dim> pair_block(const Kernel<Dim>& kernel, const Vec<Dim>& r, double c, bool project) {
  const double len = r.norm();
  const KernelRadial k = kernel.radial(len);
  if (len <= 1e-12 * kernel.support_radius()) {
    const double e = c * k.second;
    return (project ? std::max(e, 0.0) : e) * Mat<Dim>::Identity();
  }
  double along = c * k.second, across = c * k.first / len;
  if (project) {
    along = std::max(along, 0.0);
    across = std::max(across, 0.0);
  }
  const Vec<Dim> dir = r / len;
  const Mat<Dim> outer = dir * dir.transpose();
  return along * outer + across * (Mat<Dim>::Identity() - outer);
}

/// Writes a Dim-vector into row storage at position k (advancing k).
template <int Dim>
void put_entry(RowMatrix& R, int& k, int particle, const Vec<Dim>& value) {
  for (int d = 0; d < Dim; ++d) {
    R.innerIndexPtr()[k] = Dim * particle + d;
    R.valuePtr()[k] = value[d];
    ++k;
  }
}

}  // namespace

template <int Dim>
void BulkEnergy<Dim>::begin_step(const StepStart<Dim>& step) {
  sticky_.assign(settings_.monotone_active_set ? step.position.cols() : 0, 0);
  pattern_.valid = false;
}

template <int Dim>
double BulkEnergy<Dim>::value(const ParticleState<Dim>& state) const {
  const World<Dim>& world = state.world();
  const double rho0 = world.rest_density;
  double sum = 0;
  for (int i = 0; i < state.size(); ++i) {
    const double e = strain(state.density[i], rho0);
    sum += e * e;
  }
  double samples = 0;
  if (samples_carry_energy(state)) {
    for (int b = 0; b < state.boundary().size(); ++b) {
      if (state.sample_density[b] <= 0) continue;
      const double e = strain(state.sample_density[b], rho0);
      samples += state.boundary().volume[b] * e * e;
    }
  }
  return 0.5 * settings_.bulk_modulus * (world.fluid.rest_volume * sum + samples);
}

template <int Dim>
bool BulkEnergy<Dim>::samples_carry_energy(const ParticleState<Dim>& state) const {
  return settings_.boundary_energy && state.has_boundary() &&
         static_cast<int>(state.sample_density.size()) == state.boundary().size();
}

template <int Dim>
std::vector<double> BulkEnergy<Dim>::particle_slopes(const ParticleState<Dim>& state,
                                                     double weight) const {
  const World<Dim>& world = state.world();
  std::vector<double> a(state.size());
  for (int i = 0; i < state.size(); ++i)
    a[i] = slope(state.density[i], world.rest_density, world.fluid.rest_volume, weight);
  return a;
}

template <int Dim>
std::vector<double> BulkEnergy<Dim>::sample_slopes(const ParticleState<Dim>& state,
                                                   double weight) const {
  std::vector<double> a;
  if (!samples_carry_energy(state)) return a;
  a.assign(state.boundary().size(), 0.0);
  for (int b = 0; b < state.boundary().size(); ++b) {
    const double rho = state.sample_density[b];
    if (rho > 0) a[b] = slope(rho, state.world().rest_density, state.boundary().volume[b], weight);
  }
  return a;
}

template <int Dim>
void BulkEnergy<Dim>::add_gradient(const ParticleState<Dim>& state,
                                   Eigen::VectorXd& gradient) const {
  // Gathered per particle (race-free, deterministic): with a_i = dPsi_i/drho_i,
  //   g_k = sum_j m (a_k + a_j) grad W(x_k - x_j) + a_k sum_b rho0 V_b grad W(x_k - x_b).
  const World<Dim>& world = state.world();
  const double rho0 = world.rest_density, m = world.fluid.mass;
  const std::vector<double> a = particle_slopes(state, 1.0);
  const std::vector<double> a_sample = sample_slopes(state, 1.0);
  const bool samples = !a_sample.empty();
  const Points<Dim>& x = state.position;
#pragma omp parallel for schedule(static)
  for (int k = 0; k < state.size(); ++k) {
    Vec<Dim> g = Vec<Dim>::Zero();
    state.fluid_neighbors.for_each(k, [&](int j) {
      if (a[k] != 0 || a[j] != 0) g += m * (a[k] + a[j]) * world.kernel.gradient(x.col(k) - x.col(j));
    });
    if (state.has_boundary()) {
      state.boundary_neighbors.for_each(k, [&](int b) {
        // Pair form with the sample: (a_k rho0 V_b + a_b m) grad W (rho0 V_b = m on the lattice).
        const double c = a[k] * rho0 * world.boundary.volume[b] + (samples ? a_sample[b] * m : 0.0);
        if (c != 0) g += c * world.kernel.gradient(x.col(k) - state.boundary().position.col(b));
      });
    }
    gradient.template segment<Dim>(Dim * k) += g;
  }
}

template <int Dim>
bool BulkEnergy<Dim>::add_gradient_from_rows(const ParticleState<Dim>& state, const StructuredHessian& hessian,
                                             Eigen::VectorXd& gradient) const {
  const World<Dim>& world = state.world();
  const double rho0 = world.rest_density, kappa = settings_.bulk_modulus;
  const bool samples = samples_carry_energy(state);
  if (first_row_ + row_count_ > hessian.rows.rows() ||
      static_cast<long>(hessian.row_owner.size()) != hessian.rows.rows())
    return false;
  // Every particle and sample with energy (e != 0) must own a row: count both.
  long with_energy = 0;
  for (int i = 0; i < state.size(); ++i) with_energy += strain(state.density[i], rho0) != 0;
  if (samples)
    for (int b = 0; b < state.boundary().size(); ++b)
      with_energy += state.sample_density[b] > 0 && strain(state.sample_density[b], rho0) != 0;
  std::vector<double> c(row_count_, 0.0);
  std::vector<char> seen(state.size() + (samples ? state.boundary().size() : 0), 0);
  long covered = 0;  // distinct owners with energy
  for (int r = 0; r < row_count_; ++r) {
    const int owner = hessian.row_owner[first_row_ + r];
    const bool particle = owner >= 0;
    if (!particle && !samples) continue;
    const double rho = particle ? state.density[owner] : state.sample_density[-1 - owner];
    if (!(rho > 0)) continue;
    const double e = strain(rho, rho0);
    const double volume = particle ? world.fluid.rest_volume : state.boundary().volume[-1 - owner];
    c[r] = volume * kappa * e;
    char& mark = seen[particle ? owner : state.size() - 1 - owner];
    if (mark && e != 0) return false;  // an owner's energy counted twice
    covered += e != 0;
    mark = 1;
  }
  if (covered != with_energy) return false;
  const auto& R = hessian.rows;
  for (int r = 0; r < row_count_; ++r) {
    if (c[r] == 0) continue;
    for (int p = R.outerIndexPtr()[first_row_ + r]; p < R.outerIndexPtr()[first_row_ + r + 1]; ++p)
      gradient[R.innerIndexPtr()[p]] += c[r] * R.valuePtr()[p];
  }
  return true;
}

template <int Dim>
double BulkEnergy<Dim>::rank_one_coefficient(double J, double e, bool sticky, HessianMode mode) const {
  const bool active = settings_.compression_only ? J < 1.0 : true;
  const bool in_margin = J < 1.0 + settings_.active_margin;
  double c = 0;
  if (mode == HessianMode::exact) {
    c = (active ? 1.0 : 0.0) + 2.0 * e / J;
  } else if (mode == HessianMode::projected) {
    if (active) c = std::max(0.0, 1.0 + 2.0 * e / J);
    else if (in_margin) c = 1.0;
  } else {
    c = (active || in_margin) ? 1.0 : 0.0;
  }
  if (mode != HessianMode::exact && sticky) c = std::max(c, 1.0);
  // The model's own rows: in the margin, and beyond it held only by the monotone active set.
  if (!active) c *= in_margin ? settings_.model_row_weight : settings_.monotone_row_weight;
  return c;
}

template <int Dim>
typename BulkEnergy<Dim>::ActiveRows BulkEnergy<Dim>::active_rows(const ParticleState<Dim>& state,
                                                                  HessianMode mode) const {
  const double rho0 = state.world().rest_density;
  ActiveRows active;
  active.particle_coefficient.assign(state.size(), 0.0);
  for (int i = 0; i < state.size(); ++i) {
    const double J = rho0 / state.density[i];
    const bool sticky = !sticky_.empty() && sticky_[i];
    const double c = rank_one_coefficient(J, strain(state.density[i], rho0), sticky, mode);
    if (c != 0) {
      active.particle_coefficient[i] = c;
      active.particles.push_back(i);
    }
  }
  // Boundary samples with fluid neighbours carry rows too (owner -1 - b).
  if (samples_carry_energy(state)) {
    active.sample_coefficient.assign(state.boundary().size(), 0.0);
    for (int b = 0; b < state.boundary().size(); ++b) {
      const double rho = state.sample_density[b];
      if (rho <= 0) continue;
      const double c = rank_one_coefficient(rho0 / rho, strain(rho, rho0), false, mode);
      if (c != 0) {
        active.samples.push_back(b);
        active.sample_coefficient[b] = c;
      }
    }
  }
  return active;
}

namespace {

/// A row's columns: a range of a neighbour list.
struct Columns {
  const int* begin;
  const int* end;
};

inline Columns columns_of(const NeighborList& list, int row) {
  const int* index = list.index.data();
  return {index + list.offset[row], index + list.offset[row + 1]};
}

/// Rows dJ/dx in CSR, columns sorted: particle row r has the columns fluid(r) (ascending, with
/// the particle merged in), sample row r those of sample_fluid(r).
template <int Dim, class FluidColumns, class SampleColumns>
RowMatrix rows_on(const ParticleState<Dim>& state, const std::vector<int>& particles, FluidColumns fluid,
                  const std::vector<int>& samples, SampleColumns sample_fluid) {
  const World<Dim>& world = state.world();
  const double rho0 = world.rest_density, m = world.fluid.mass;
  const int fluid_rows = static_cast<int>(particles.size());
  const int rows = fluid_rows + static_cast<int>(samples.size());
  RowMatrix R(rows, Dim * state.size());
  std::vector<int> start(rows + 1, 0);
  for (int r = 0; r < fluid_rows; ++r) {
    const Columns c = fluid(r);
    start[r + 1] = start[r] + Dim * static_cast<int>(1 + (c.end - c.begin));
  }
  for (int r = fluid_rows; r < rows; ++r) {
    const Columns c = sample_fluid(r - fluid_rows);
    start[r + 1] = start[r] + Dim * static_cast<int>(c.end - c.begin);
  }
  R.resizeNonZeros(start[rows]);
  for (int r = 0; r <= rows; ++r) R.outerIndexPtr()[r] = start[r];
  const PairSlopes<Dim> slopes(state);
#pragma omp parallel
  {
    std::vector<Vec<Dim>> pair_gradient;  // grad W(x_i - x_j) over i's columns
#pragma omp for schedule(static)
    for (int r = 0; r < fluid_rows; ++r) {
      const int i = particles[r];
      const double rho = state.density[i];
      const double factor = rho0 / (rho * rho);
      const Columns c = fluid(r);
      pair_gradient.clear();
      Vec<Dim> self = Vec<Dim>::Zero();
      int listed = slopes.fluid_begin(i);  // i's exact list runs along c (both ascending)
      for (const int* j = c.begin; j != c.end; ++j) {
        pair_gradient.push_back(slopes.fluid_gradient(i, *j, listed));
        self += m * pair_gradient.back();
      }
      if (state.has_boundary()) {
        const NeighborList& near = state.boundary_neighbors;
        for (int q = near.offset[i]; q < near.offset[i + 1]; ++q)
          self += rho0 * world.boundary.volume[near.index[q]] * slopes.boundary_gradient(i, q);
      }
      int k = start[r];
      bool placed = false;
      int n = 0;
      for (const int* j = c.begin; j != c.end; ++j) {
        if (!placed && *j > i) {
          put_entry<Dim>(R, k, i, -factor * self);
          placed = true;
        }
        put_entry<Dim>(R, k, *j, factor * m * pair_gradient[n++]);
      }
      if (!placed) put_entry<Dim>(R, k, i, -factor * self);
    }
  }
  // Sample rows: dJ_b/dx_k = -(rho0 / rho_b^2) m grad W(x_k - x_b).
#pragma omp parallel for schedule(static)
  for (int r = fluid_rows; r < rows; ++r) {
    const int b = samples[r - fluid_rows];
    const double rho = state.sample_density[b];
    const double factor = rho > 0 ? rho0 / (rho * rho) : 0.0;
    const Columns c = sample_fluid(r - fluid_rows);
    int k = start[r];
    for (const int* j = c.begin; j != c.end; ++j)
      put_entry<Dim>(R, k, *j, Vec<Dim>(-factor * m * slopes.sample_gradient(*j, b)));
  }
  return R;
}

}  // namespace

template <int Dim>
Eigen::SparseMatrix<double, Eigen::RowMajor> BulkEnergy<Dim>::volume_ratio_rows(
    const ParticleState<Dim>& state, const std::vector<int>& particles, const std::vector<int>& samples) {
  return rows_on<Dim>(
      state, particles, [&](int r) { return columns_of(state.fluid_neighbors, particles[r]); }, samples,
      [&](int r) { return columns_of(state.sample_neighbors, samples[r]); });
}

template <int Dim>
Eigen::SparseMatrix<double, Eigen::RowMajor> BulkEnergy<Dim>::volume_ratio_rows(
    const ParticleState<Dim>& state, const std::vector<int>& particles, const NeighborList& fluid,
    const std::vector<int>& samples, const NeighborList& sample_fluid) {
  return rows_on<Dim>(
      state, particles, [&](int r) { return columns_of(fluid, r); }, samples,
      [&](int r) { return columns_of(sample_fluid, r); });
}

template <int Dim>
void BulkEnergy<Dim>::add_rows(const ParticleState<Dim>& state, double weight,
                               const ActiveRows& active, StructuredHessian& hessian) const {
  // Weights h^2 V kappa c of the rows dJ/dx (V0 for particles, V_b for samples); 0 for a row of
  // the step's pattern that is not active.
  const double scale = state.world().fluid.rest_volume * settings_.bulk_modulus;
  const bool patterned = pattern_.valid;
  const std::vector<int>& particles = patterned ? pattern_.particles : active.particles;
  const std::vector<int>& samples = patterned ? pattern_.samples : active.samples;
  const int fluid_rows = static_cast<int>(particles.size());
  Eigen::VectorXd w(fluid_rows + static_cast<int>(samples.size()));
  for (int r = 0; r < fluid_rows; ++r) w[r] = weight * scale * active.particle_coefficient[particles[r]];
  for (int r = fluid_rows; r < w.size(); ++r) {
    const int b = samples[r - fluid_rows];
    w[r] = weight * state.boundary().volume[b] * settings_.bulk_modulus * active.sample_coefficient[b];
  }
  std::vector<int> owners = particles;
  for (int b : samples) owners.push_back(-1 - b);
  // The row slopes h^2 V kappa (J - 1): this term's gradient is R^T of them (add_gradient_from_rows).
  const double rho0 = state.world().rest_density;
  const bool sample_energy = samples_carry_energy(state);
  Eigen::VectorXd slopes = Eigen::VectorXd::Zero(w.size());
  for (int r = 0; r < fluid_rows; ++r) slopes[r] = weight * scale * strain(state.density[particles[r]], rho0);
  for (int r = fluid_rows; r < w.size() && sample_energy; ++r) {
    const int b = samples[r - fluid_rows];
    const double rho = state.sample_density[b];
    if (rho > 0) slopes[r] = weight * state.boundary().volume[b] * settings_.bulk_modulus * strain(rho, rho0);
  }
  append_rows(hessian,
              patterned && pattern_keeps_pairs()
                  ? volume_ratio_rows(state, particles, pattern_.fluid, samples, pattern_.sample_fluid)
                        : volume_ratio_rows(state, particles, samples),
              std::move(w), std::move(owners), std::move(slopes));
}

namespace {

/// Position of every item among `rows` (-1 for the others), for `count` items.
std::vector<int> row_of(const std::vector<int>& rows, int count) {
  std::vector<int> row(count, -1);
  for (size_t r = 0; r < rows.size(); ++r) row[rows[r]] = static_cast<int>(r);
  return row;
}

/// Whether every entry of `part` (ascending) is in `whole` (ascending).
bool includes(Columns whole, Columns part) { return std::includes(whole.begin, whole.end, part.begin, part.end); }

/// Appends the union of ascending ranges to `out`.
void append_union(std::initializer_list<Columns> ranges, std::vector<int>& out, std::vector<int>& scratch) {
  const size_t first = out.size();
  for (const Columns& c : ranges) {
    scratch.assign(out.begin() + static_cast<long>(first), out.end());
    out.resize(first);
    std::set_union(scratch.begin(), scratch.end(), c.begin, c.end, std::back_inserter(out));
  }
}

}  // namespace

template <int Dim>
bool BulkEnergy<Dim>::pattern_covers(const ParticleState<Dim>& state, const ActiveRows& active) const {
  if (!pattern_.valid) return false;
  const std::vector<int> row = row_of(pattern_.particles, state.size());
  for (int i : active.particles)
    if (row[i] < 0) return false;
  const std::vector<int> sample_row = row_of(pattern_.samples, state.boundary().size());
  for (int b : active.samples)
    if (sample_row[b] < 0) return false;
  if (!pattern_keeps_pairs()) return true;  // rows only: its pairs are the lists'
  for (size_t r = 0; r < pattern_.particles.size(); ++r)
    if (!includes(columns_of(pattern_.fluid, static_cast<int>(r)),
                  columns_of(state.fluid_neighbors, pattern_.particles[r])))
      return false;
  for (size_t r = 0; r < pattern_.samples.size(); ++r)
    if (!includes(columns_of(pattern_.sample_fluid, static_cast<int>(r)),
                  columns_of(state.sample_neighbors, pattern_.samples[r])))
      return false;
  return true;
}

template <int Dim>
void BulkEnergy<Dim>::grow_pattern(const ParticleState<Dim>& state, const ActiveRows& active) {
  const double rho0 = state.world().rest_density;
  const double limit = 1.0 + settings_.active_margin + settings_.pattern_margin;
  const bool pairs = pattern_keeps_pairs();
  NeighborList padded, padded_samples;
  if (pairs)
    state.lists_within(state.world().support_radius() * (1.0 + settings_.pattern_skin), padded, padded_samples);
  // The rows: the pattern's, the active ones, and those within the pattern's margin.
  const std::vector<int> old_row = row_of(pattern_.valid ? pattern_.particles : std::vector<int>{}, state.size());
  std::vector<char> row(state.size(), 0);
  for (int i = 0; i < state.size(); ++i) row[i] = old_row[i] >= 0 || rho0 / state.density[i] < limit;
  for (int i : active.particles) row[i] = 1;
  const bool samples = samples_carry_energy(state);
  const int sample_count = samples ? state.boundary().size() : 0;
  const std::vector<int> old_sample_row =
      row_of(pattern_.valid ? pattern_.samples : std::vector<int>{}, sample_count);
  std::vector<char> sample_row(sample_count, 0);
  for (int b = 0; b < sample_count; ++b) {
    const double rho = state.sample_density[b];
    sample_row[b] = old_sample_row[b] >= 0 || (rho > 0 && rho0 / rho < limit);
  }
  for (int b : active.samples) sample_row[b] = 1;

  RowPattern next;
  std::vector<int> scratch;
  const Columns none{nullptr, nullptr};
  for (int i = 0; i < state.size(); ++i) {
    if (!row[i]) continue;
    next.particles.push_back(i);
    if (!pairs) continue;
    append_union({old_row[i] >= 0 ? columns_of(pattern_.fluid, old_row[i]) : none, columns_of(padded, i),
                  columns_of(state.fluid_neighbors, i)},
                 next.fluid.index, scratch);
    next.fluid.offset.push_back(static_cast<int>(next.fluid.index.size()));
  }
  for (int b = 0; b < sample_count; ++b) {
    if (!sample_row[b]) continue;
    next.samples.push_back(b);
    if (!pairs) continue;
    append_union({old_sample_row[b] >= 0 ? columns_of(pattern_.sample_fluid, old_sample_row[b]) : none,
                  padded_samples.size() == sample_count ? columns_of(padded_samples, b) : none,
                  columns_of(state.sample_neighbors, b)},
                 next.sample_fluid.index, scratch);
    next.sample_fluid.offset.push_back(static_cast<int>(next.sample_fluid.index.size()));
  }
  next.valid = true;
  pattern_ = std::move(next);
  ++pattern_growths_;
}

template <int Dim>
void BulkEnergy<Dim>::add_hessian(const ParticleState<Dim>& state, double weight,
                                  HessianMode mode, StructuredHessian& hessian) {
  const ActiveRows active = active_rows(state, mode);
  if ((settings_.pattern_rows || pattern_keeps_pairs()) && !pattern_covers(state, active))
    grow_pattern(state, active);
  first_row_ = static_cast<int>(hessian.rows.rows());
  add_rows(state, weight, active, hessian);
  row_count_ = static_cast<int>(hessian.rows.rows()) - first_row_;
  hessian_weight_ = weight;
  if (!sticky_.empty())
    for (int i : active.particles) sticky_[i] = 1;  // sample rows are not sticky
  if (mode == HessianMode::lumped) add_lumped_pair_blocks(state, weight, hessian);
  if (mode == HessianMode::exact || mode == HessianMode::projected)
    add_pair_blocks(state, weight, mode == HessianMode::projected, hessian);
}

template <int Dim>
void BulkEnergy<Dim>::activations(const ParticleState<Dim>& state, const StructuredHessian& hessian,
                                  const Eigen::VectorXd& p, double threshold,
                                  std::vector<RowActivation>& out) const {
  // The rows must be the ones add_hessian wrote last (by position and owner count).
  if (!settings_.compression_only || first_row_ + row_count_ > hessian.rows.rows() ||
      static_cast<long>(hessian.row_owner.size()) != hessian.rows.rows())
    return;
  const double rho0 = state.world().rest_density;
  for (int k = first_row_; k < first_row_ + row_count_; ++k) {
    const int owner = hessian.row_owner[k];
    const double rho = owner >= 0 ? state.density[owner] : state.sample_density[-1 - owner];
    if (!(rho > 0)) continue;
    const double J = rho0 / rho;
    if (J < 1.0) continue;  // already compressed: the row is the energy's own
    const double predicted = J - 1.0 + hessian.rows.row(k).dot(p);
    if (!(predicted < -threshold)) continue;
    const double volume = owner >= 0 ? state.world().fluid.rest_volume : state.boundary().volume[-1 - owner];
    out.push_back({k, hessian_weight_ * volume * settings_.bulk_modulus, J - 1.0});
  }
}

template <int Dim>
void BulkEnergy<Dim>::add_lumped_pair_blocks(const ParticleState<Dim>& state, double weight,
                                             StructuredHessian& hessian) const {
  // The projected pair blocks c2_i [A -A; -A A] keep only their diagonal blocks: particle k
  // gets sum_j (c2_k + c2_j) proj(m hess W(x_kj)) + c2_k sum_b proj(rho0 V_b hess W(x_kb)),
  // gathered per particle (race-free). diag(A, A) >= [A -A; -A A] for PSD A, so the model
  // over-estimates curvature: a conservative, still block-diagonal, PSD Hessian.
  const World<Dim>& world = state.world();
  const double rho0 = world.rest_density, m = world.fluid.mass;
  const Points<Dim>& x = state.position;
  const std::vector<double> c2 = particle_slopes(state, weight);
  const std::vector<double> c2_sample = sample_slopes(state, weight);
  const bool samples = !c2_sample.empty();
#pragma omp parallel for schedule(static)
  for (int k = 0; k < state.size(); ++k) {
    Mat<Dim> block = Mat<Dim>::Zero();
    state.fluid_neighbors.for_each(k, [&](int j) {
      const double c = c2[k] + c2[j];
      if (c != 0) block += pair_block(world.kernel, Vec<Dim>(x.col(k) - x.col(j)), c * m, true);
    });
    if (state.has_boundary()) {
      state.boundary_neighbors.for_each(k, [&](int b) {
        const double c = c2[k] * rho0 * world.boundary.volume[b] + (samples ? c2_sample[b] * m : 0.0);
        if (c != 0)
          block += pair_block(world.kernel, Vec<Dim>(x.col(k) - state.boundary().position.col(b)), c, true);
      });
    }
    hessian.block<Dim>(k) += block;
  }
}

template <int Dim>
void BulkEnergy<Dim>::add_pair_blocks(const ParticleState<Dim>& state, double weight,
                                      bool project, StructuredHessian& hessian) const {
  // Pair blocks c2_i d2 rho_i with c2_i = weight dPsi_i/drho_i, projected or exact, as
  // triplets of the extra part.
  const World<Dim>& world = state.world();
  const double rho0 = world.rest_density, m = world.fluid.mass;
  const Points<Dim>& x = state.position;
  const Kernel<Dim>& kernel = world.kernel;
  const std::vector<double> c2 = particle_slopes(state, weight);
  ThreadTriplets triplets;
#pragma omp parallel for schedule(static)
  for (int i = 0; i < state.size(); ++i) {
    if (c2[i] == 0) continue;
    Mat<Dim> self = Mat<Dim>::Zero();
    state.fluid_neighbors.for_each(i, [&](int j) {
      const Mat<Dim> A = pair_block(kernel, Vec<Dim>(x.col(i) - x.col(j)), c2[i] * m, project);
      self += A;
      triplets.add<Dim>(j, j, A);
      triplets.add<Dim>(i, j, -A);
      triplets.add<Dim>(j, i, -A);
    });
    if (state.has_boundary()) {
      state.boundary_neighbors.for_each(i, [&](int b) {
        self += pair_block(kernel, Vec<Dim>(x.col(i) - state.boundary().position.col(b)),
                           c2[i] * rho0 * world.boundary.volume[b], project);
      });
    }
    triplets.add<Dim>(i, i, self);
  }
  triplets.gather(hessian.extra);
  // The samples' energies: d2 rho_b has only (k, k) blocks m hess W(x_k - x_b).
  const std::vector<double> c2_sample = sample_slopes(state, weight);
  if (c2_sample.empty()) return;
  for (int k = 0; k < state.size(); ++k) {
    Mat<Dim> block = Mat<Dim>::Zero();
    state.boundary_neighbors.for_each(k, [&](int b) {
      if (c2_sample[b] != 0)
        block += pair_block(kernel, Vec<Dim>(x.col(k) - state.boundary().position.col(b)), c2_sample[b] * m, project);
    });
    for (int r = 0; r < Dim; ++r)
      for (int c = 0; c < Dim; ++c) hessian.extra.emplace_back(Dim * k + r, Dim * k + c, block(r, c));
  }
}

template class BulkEnergy<2>;
template class BulkEnergy<3>;

}  // namespace ipsph
