#include "energy/bulk_energy.hpp"

#include "energy/assembly.hpp"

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
    for (int b = 0; b < state.boundary().size(); ++b) {
      const double rho = state.sample_density[b];
      if (rho <= 0) continue;
      const double c = rank_one_coefficient(rho0 / rho, strain(rho, rho0), false, mode);
      if (c != 0) {
        active.samples.push_back(b);
        active.sample_coefficient.push_back(c);
      }
    }
  }
  return active;
}

template <int Dim>
Eigen::SparseMatrix<double, Eigen::RowMajor> BulkEnergy<Dim>::volume_ratio_rows(
    const ParticleState<Dim>& state, const std::vector<int>& particles, const std::vector<int>& samples) {
  const World<Dim>& world = state.world();
  const double rho0 = world.rest_density, m = world.fluid.mass;
  const Points<Dim>& x = state.position;
  const Kernel<Dim>& kernel = world.kernel;
  // Rows dJ_i/dx in CSR, columns sorted (neighbour lists are sorted; i is merged in).
  const int fluid_rows = static_cast<int>(particles.size());
  const int rows = fluid_rows + static_cast<int>(samples.size());
  RowMatrix R(rows, Dim * state.size());
  std::vector<int> start(rows + 1, 0);
  for (int r = 0; r < fluid_rows; ++r) start[r + 1] = start[r] + Dim * (1 + state.fluid_neighbors.count(particles[r]));
  for (int r = fluid_rows; r < rows; ++r)
    start[r + 1] = start[r] + Dim * state.sample_neighbors.count(samples[r - fluid_rows]);
  R.resizeNonZeros(start[rows]);
  for (int r = 0; r <= rows; ++r) R.outerIndexPtr()[r] = start[r];
#pragma omp parallel
  {
    std::vector<Vec<Dim>> pair_gradient;  // grad W(x_i - x_j) over i's fluid neighbours
#pragma omp for schedule(static)
    for (int r = 0; r < fluid_rows; ++r) {
      const int i = particles[r];
      const double rho = state.density[i];
      const double factor = rho0 / (rho * rho);
      pair_gradient.clear();
      Vec<Dim> self = Vec<Dim>::Zero();
      state.fluid_neighbors.for_each(i, [&](int j) {
        pair_gradient.push_back(kernel.gradient(x.col(i) - x.col(j)));
        self += m * pair_gradient.back();
      });
      if (state.has_boundary()) {
        state.boundary_neighbors.for_each(i, [&](int b) {
          self += rho0 * world.boundary.volume[b] * kernel.gradient(x.col(i) - state.boundary().position.col(b));
        });
      }
      int k = start[r];
      bool placed = false;
      int n = 0;
      state.fluid_neighbors.for_each(i, [&](int j) {
        if (!placed && j > i) {
          put_entry<Dim>(R, k, i, -factor * self);
          placed = true;
        }
        put_entry<Dim>(R, k, j, factor * m * pair_gradient[n++]);
      });
      if (!placed) put_entry<Dim>(R, k, i, -factor * self);
    }
  }
  // Sample rows: dJ_b/dx_k = -(rho0 / rho_b^2) m grad W(x_k - x_b).
#pragma omp parallel for schedule(static)
  for (int r = fluid_rows; r < rows; ++r) {
    const int b = samples[r - fluid_rows];
    const double rho = state.sample_density[b];
    const double factor = rho0 / (rho * rho);
    const Vec<Dim> xb = state.boundary().position.col(b);
    int k = start[r];
    state.sample_neighbors.for_each(b, [&](int j) {
      put_entry<Dim>(R, k, j, Vec<Dim>(-factor * m * kernel.gradient(Vec<Dim>(x.col(j) - xb))));
    });
  }
  return R;
}

template <int Dim>
void BulkEnergy<Dim>::add_rows(const ParticleState<Dim>& state, double weight,
                               const ActiveRows& active, StructuredHessian& hessian) const {
  // Weights h^2 V kappa c of the rows dJ/dx (V0 for particles, V_b for samples).
  const double scale = state.world().fluid.rest_volume * settings_.bulk_modulus;
  const int fluid_rows = static_cast<int>(active.particles.size());
  Eigen::VectorXd w(fluid_rows + static_cast<int>(active.samples.size()));
  for (int r = 0; r < fluid_rows; ++r) w[r] = weight * scale * active.particle_coefficient[active.particles[r]];
  for (int r = fluid_rows; r < w.size(); ++r)
    w[r] = weight * state.boundary().volume[active.samples[r - fluid_rows]] * settings_.bulk_modulus *
           active.sample_coefficient[r - fluid_rows];
  std::vector<int> owners = active.particles;
  for (int b : active.samples) owners.push_back(-1 - b);
  append_rows(hessian, volume_ratio_rows(state, active.particles, active.samples), std::move(w), std::move(owners));
}

template <int Dim>
void BulkEnergy<Dim>::add_hessian(const ParticleState<Dim>& state, double weight,
                                  HessianMode mode, StructuredHessian& hessian) {
  const ActiveRows active = active_rows(state, mode);
  add_rows(state, weight, active, hessian);
  if (!sticky_.empty())
    for (int i : active.particles) sticky_[i] = 1;  // sample rows are not sticky
  if (mode == HessianMode::lumped) add_lumped_pair_blocks(state, weight, hessian);
  if (mode == HessianMode::exact || mode == HessianMode::projected)
    add_pair_blocks(state, weight, mode == HessianMode::projected, hessian);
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
