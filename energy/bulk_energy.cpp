#include "energy/bulk_energy.hpp"

#include <omp.h>

namespace ipsph {

namespace {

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

}  // namespace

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
void BulkEnergy<Dim>::add_gradient(const ParticleState<Dim>& state,
                                   Eigen::VectorXd& gradient) const {
  // Gathered per particle (race-free, deterministic): with a_i = dPsi_i/drho_i,
  //   g_k = sum_j m (a_k + a_j) grad W(x_k - x_j) + a_k sum_b rho0 V_b grad W(x_k - x_b).
  const World<Dim>& world = state.world();
  const int n = state.size();
  const double rho0 = world.rest_density, m = world.fluid.mass;
  const double scale = world.fluid.rest_volume * settings_.bulk_modulus;
  std::vector<double> a(n);
  for (int i = 0; i < n; ++i) {
    const double rho = state.density[i];
    a[i] = -scale * strain(rho, rho0) * rho0 / (rho * rho);
  }
  // Samples' own a_b = dPsi_b/drho_b (0 where they carry no energy).
  std::vector<double> a_sample;
  const bool samples = samples_carry_energy(state);
  if (samples) {
    a_sample.assign(state.boundary().size(), 0.0);
    for (int b = 0; b < state.boundary().size(); ++b) {
      const double rho = state.sample_density[b];
      if (rho > 0)
        a_sample[b] = -state.boundary().volume[b] * settings_.bulk_modulus * strain(rho, rho0) * rho0 / (rho * rho);
    }
  }
  const Points<Dim>& x = state.position;
#pragma omp parallel for schedule(static)
  for (int k = 0; k < n; ++k) {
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
bool BulkEnergy<Dim>::samples_carry_energy(const ParticleState<Dim>& state) const {
  return settings_.boundary_energy && state.has_boundary() &&
         static_cast<int>(state.sample_density.size()) == state.boundary().size();
}

template <int Dim>
std::vector<double> BulkEnergy<Dim>::sample_pair_coefficients(const ParticleState<Dim>& state,
                                                              double weight) const {
  // c2_b = -weight V_b kappa e_b rho0 / rho_b^2 (empty when samples carry no energy).
  std::vector<double> c2;
  if (!samples_carry_energy(state)) return c2;
  const double rho0 = state.world().rest_density;
  c2.assign(state.boundary().size(), 0.0);
  for (int b = 0; b < state.boundary().size(); ++b) {
    const double rho = state.sample_density[b];
    if (rho > 0)
      c2[b] = -weight * state.boundary().volume[b] * settings_.bulk_modulus * strain(rho, rho0) * rho0 / (rho * rho);
  }
  return c2;
}

template <int Dim>
void BulkEnergy<Dim>::add_lumped_pair_blocks(const ParticleState<Dim>& state, double weight,
                                             HessianParts<Dim>& parts) const {
  // The projected pair blocks c2_i [A -A; -A A] keep only their diagonal blocks: particle k
  // gets sum_j (c2_k + c2_j) proj(m hess W(x_kj)) + c2_k sum_b proj(rho0 V_b hess W(x_kb)),
  // gathered per particle (race-free). diag(A, A) >= [A -A; -A A] for PSD A, so the model
  // over-estimates curvature: a conservative, still block-diagonal, PSD Hessian.
  const World<Dim>& world = state.world();
  const int n = state.size();
  const double rho0 = world.rest_density, m = world.fluid.mass;
  const double scale = world.fluid.rest_volume * settings_.bulk_modulus;
  const Points<Dim>& x = state.position;
  std::vector<double> c2(n);
  for (int i = 0; i < n; ++i) {
    const double rho = state.density[i];
    c2[i] = -weight * scale * strain(rho, rho0) * rho0 / (rho * rho);
  }
  const std::vector<double> c2_sample = sample_pair_coefficients(state, weight);
  const bool samples = !c2_sample.empty();
#pragma omp parallel for schedule(static)
  for (int k = 0; k < n; ++k) {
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
    parts.blocks[k] += block;
  }
}

template <int Dim>
void BulkEnergy<Dim>::add_hessian(const ParticleState<Dim>& state, double weight,
                                  HessianMode mode, HessianParts<Dim>& parts) const {
  const World<Dim>& world = state.world();
  const int n = state.size();
  const double rho0 = world.rest_density, m = world.fluid.mass;
  const double scale = world.fluid.rest_volume * settings_.bulk_modulus;
  const Points<Dim>& x = state.position;
  const Kernel<Dim>& kernel = world.kernel;

  // Rank-one coefficient (in units of V kappa) of a particle or sample with volume ratio J.
  auto rank_one = [&](double J, double e, bool sticky) {
    const bool active = settings_.compression_only ? J < 1.0 : true;
    double c = 0;
    if (mode == HessianMode::exact) {
      c = (active ? 1.0 : 0.0) + 2.0 * e / J;
    } else if (mode == HessianMode::projected) {
      if (active) c = std::max(0.0, 1.0 + 2.0 * e / J);
      else if (J < 1.0 + settings_.active_margin) c = 1.0;
    } else {
      c = (active || J < 1.0 + settings_.active_margin) ? 1.0 : 0.0;
    }
    if (mode != HessianMode::exact && sticky) c = std::max(c, 1.0);
    return c;
  };
  std::vector<double> coefficient(n, 0.0);
  std::vector<int> row_particle;
  for (int i = 0; i < n; ++i) {
    const double J = rho0 / state.density[i];
    const double c = rank_one(J, strain(state.density[i], rho0), sticky_ && (*sticky_)[i]);
    if (c != 0) {
      coefficient[i] = c;
      row_particle.push_back(i);
    }
  }
  // Boundary samples with fluid neighbours carry rows too (row_particle -1 - b).
  std::vector<int> sample_rows;
  std::vector<double> sample_coefficient;
  if (samples_carry_energy(state)) {
    for (int b = 0; b < state.boundary().size(); ++b) {
      const double rho = state.sample_density[b];
      if (rho <= 0) continue;
      const double c = rank_one(rho0 / rho, strain(rho, rho0), false);
      if (c != 0) {
        sample_rows.push_back(b);
        sample_coefficient.push_back(c);
      }
    }
  }

  // Rows dJ_i/dx in CSR, columns sorted (neighbour lists are sorted; i is merged in).
  const int fluid_rows = static_cast<int>(row_particle.size());
  const int rows = fluid_rows + static_cast<int>(sample_rows.size());
  Eigen::SparseMatrix<double, Eigen::RowMajor> R(rows, Dim * n);
  std::vector<int> start(rows + 1, 0);
  for (int r = 0; r < fluid_rows; ++r)
    start[r + 1] = start[r] + Dim * (1 + state.fluid_neighbors.count(row_particle[r]));
  for (int r = fluid_rows; r < rows; ++r)
    start[r + 1] = start[r] + Dim * state.sample_neighbors.count(sample_rows[r - fluid_rows]);
  R.resizeNonZeros(start[rows]);
  for (int r = 0; r <= rows; ++r) R.outerIndexPtr()[r] = start[r];
  Eigen::VectorXd w(rows);
#pragma omp parallel for schedule(static)
  for (int r = 0; r < fluid_rows; ++r) {
    const int i = row_particle[r];
    const double rho = state.density[i];
    const double factor = rho0 / (rho * rho);
    Vec<Dim> self = Vec<Dim>::Zero();
    state.fluid_neighbors.for_each(i, [&](int j) { self += m * kernel.gradient(x.col(i) - x.col(j)); });
    if (state.has_boundary()) {
      state.boundary_neighbors.for_each(i, [&](int b) {
        self += rho0 * world.boundary.volume[b] *
                kernel.gradient(x.col(i) - state.boundary().position.col(b));
      });
    }
    int k = start[r];
    auto put = [&](int particle, const Vec<Dim>& value) {
      for (int d = 0; d < Dim; ++d) {
        R.innerIndexPtr()[k] = Dim * particle + d;
        R.valuePtr()[k] = value[d];
        ++k;
      }
    };
    bool placed = false;
    state.fluid_neighbors.for_each(i, [&](int j) {
      if (!placed && j > i) {
        put(i, -factor * self);
        placed = true;
      }
      put(j, factor * m * kernel.gradient(x.col(i) - x.col(j)));
    });
    if (!placed) put(i, -factor * self);
    w[r] = weight * scale * coefficient[i];
  }
  // Sample rows: dJ_b/dx_k = -(rho0 / rho_b^2) m grad W(x_k - x_b), weight h^2 V_b kappa c_b.
#pragma omp parallel for schedule(static)
  for (int r = fluid_rows; r < rows; ++r) {
    const int b = sample_rows[r - fluid_rows];
    const double rho = state.sample_density[b];
    const double factor = rho0 / (rho * rho);
    const Vec<Dim> xb = state.boundary().position.col(b);
    int k = start[r];
    state.sample_neighbors.for_each(b, [&](int j) {
      const Vec<Dim> value = -factor * m * kernel.gradient(Vec<Dim>(x.col(j) - xb));
      for (int d = 0; d < Dim; ++d) {
        R.innerIndexPtr()[k] = Dim * j + d;
        R.valuePtr()[k] = value[d];
        ++k;
      }
    });
    w[r] = weight * state.boundary().volume[b] * settings_.bulk_modulus * sample_coefficient[r - fluid_rows];
  }
  for (int b : sample_rows) row_particle.push_back(-1 - b);
  // Append to any rows already present (terms are summed).
  if (parts.rows.rows() == 0) {
    parts.rows = std::move(R);
    parts.weights = std::move(w);
    parts.row_particle = std::move(row_particle);
  } else {
    Eigen::SparseMatrix<double, Eigen::RowMajor> stacked(parts.rows.rows() + rows, Dim * n);
    stacked.reserve(parts.rows.nonZeros() + R.nonZeros());
    for (int r = 0; r < parts.rows.rows(); ++r) {
      stacked.startVec(r);
      for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(parts.rows, r); it; ++it)
        stacked.insertBack(r, it.col()) = it.value();
    }
    for (int r = 0; r < rows; ++r) {
      stacked.startVec(parts.rows.rows() + r);
      for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(R, r); it; ++it)
        stacked.insertBack(parts.rows.rows() + r, it.col()) = it.value();
    }
    stacked.finalize();
    parts.rows = std::move(stacked);
    Eigen::VectorXd all(parts.weights.size() + rows);
    all << parts.weights, w;
    parts.weights = std::move(all);
    parts.row_particle.insert(parts.row_particle.end(), row_particle.begin(), row_particle.end());
  }

  if (mode == HessianMode::gauss_newton) return;
  if (mode == HessianMode::lumped) {
    add_lumped_pair_blocks(state, weight, parts);
    return;
  }
  // Pair blocks: c2_i = -e_i (rho0 / rho_i^2) V0 kappa times d2 rho_i.
  const bool project = mode == HessianMode::projected;
  const int threads = omp_get_max_threads();
  std::vector<std::vector<Eigen::Triplet<double>>> local(threads);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    const double rho = state.density[i];
    const double e = strain(rho, rho0);
    if (e == 0) continue;
    const double c2 = -weight * scale * e * rho0 / (rho * rho);
    auto& out = local[omp_get_thread_num()];
    auto add = [&](int a, int b, const Mat<Dim>& block) {
      for (int r = 0; r < Dim; ++r)
        for (int c = 0; c < Dim; ++c) out.emplace_back(Dim * a + r, Dim * b + c, block(r, c));
    };
    Mat<Dim> self = Mat<Dim>::Zero();
    state.fluid_neighbors.for_each(i, [&](int j) {
      const Mat<Dim> A = pair_block(kernel, Vec<Dim>(x.col(i) - x.col(j)), c2 * m, project);
      self += A;
      add(j, j, A);
      add(i, j, -A);
      add(j, i, -A);
    });
    if (state.has_boundary()) {
      state.boundary_neighbors.for_each(i, [&](int b) {
        self += pair_block(kernel, Vec<Dim>(x.col(i) - state.boundary().position.col(b)),
                           c2 * rho0 * world.boundary.volume[b], project);
      });
    }
    add(i, i, self);
  }
  // The samples' energies: d2 rho_b has only (k, k) blocks m hess W(x_k - x_b).
  const std::vector<double> c2_sample = sample_pair_coefficients(state, weight);
  if (!c2_sample.empty()) {
    auto& out = local[0];
    for (int k = 0; k < n; ++k) {
      Mat<Dim> block = Mat<Dim>::Zero();
      state.boundary_neighbors.for_each(k, [&](int b) {
        if (c2_sample[b] != 0)
          block += pair_block(kernel, Vec<Dim>(x.col(k) - state.boundary().position.col(b)), c2_sample[b] * m, project);
      });
      for (int r = 0; r < Dim; ++r)
        for (int c = 0; c < Dim; ++c) out.emplace_back(Dim * k + r, Dim * k + c, block(r, c));
    }
  }
  for (auto& v : local) parts.extra.insert(parts.extra.end(), v.begin(), v.end());
}

template class BulkEnergy<2>;
template class BulkEnergy<3>;

}  // namespace ipsph
