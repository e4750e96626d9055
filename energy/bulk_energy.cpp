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
  return 0.5 * world.fluid.rest_volume * settings_.bulk_modulus * sum;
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
  const Points<Dim>& x = state.position;
#pragma omp parallel for schedule(static)
  for (int k = 0; k < n; ++k) {
    Vec<Dim> g = Vec<Dim>::Zero();
    state.fluid_neighbors.for_each(k, [&](int j) {
      if (a[k] != 0 || a[j] != 0) g += m * (a[k] + a[j]) * world.kernel.gradient(x.col(k) - x.col(j));
    });
    if (a[k] != 0 && state.has_boundary()) {
      state.boundary_neighbors.for_each(k, [&](int b) {
        g += a[k] * rho0 * world.boundary.volume[b] *
             world.kernel.gradient(x.col(k) - state.boundary().position.col(b));
      });
    }
    gradient.template segment<Dim>(Dim * k) += g;
  }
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
#pragma omp parallel for schedule(static)
  for (int k = 0; k < n; ++k) {
    Mat<Dim> block = Mat<Dim>::Zero();
    state.fluid_neighbors.for_each(k, [&](int j) {
      const double c = c2[k] + c2[j];
      if (c != 0) block += pair_block(world.kernel, Vec<Dim>(x.col(k) - x.col(j)), c * m, true);
    });
    if (c2[k] != 0 && state.has_boundary()) {
      state.boundary_neighbors.for_each(k, [&](int b) {
        block += pair_block(world.kernel, Vec<Dim>(x.col(k) - state.boundary().position.col(b)),
                            c2[k] * rho0 * world.boundary.volume[b], true);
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

  // Rank-one coefficient per particle (in units of V0 kappa) and the rows that carry one.
  std::vector<double> coefficient(n, 0.0);
  std::vector<int> row_of(n, -1);
  std::vector<int> row_particle;
  for (int i = 0; i < n; ++i) {
    const double J = rho0 / state.density[i];
    const double e = strain(state.density[i], rho0);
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
    if (mode != HessianMode::exact && sticky_ && (*sticky_)[i]) c = std::max(c, 1.0);
    if (c != 0) {
      coefficient[i] = c;
      row_of[i] = static_cast<int>(row_particle.size());
      row_particle.push_back(i);
    }
  }

  // Rows dJ_i/dx in CSR, columns sorted (neighbour lists are sorted; i is merged in).
  const int rows = static_cast<int>(row_particle.size());
  Eigen::SparseMatrix<double, Eigen::RowMajor> R(rows, Dim * n);
  std::vector<int> start(rows + 1, 0);
  for (int r = 0; r < rows; ++r)
    start[r + 1] = start[r] + Dim * (1 + state.fluid_neighbors.count(row_particle[r]));
  R.resizeNonZeros(start[rows]);
  for (int r = 0; r <= rows; ++r) R.outerIndexPtr()[r] = start[r];
  Eigen::VectorXd w(rows);
#pragma omp parallel for schedule(static)
  for (int r = 0; r < rows; ++r) {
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
  for (auto& v : local) parts.extra.insert(parts.extra.end(), v.begin(), v.end());
}

template class BulkEnergy<2>;
template class BulkEnergy<3>;

}  // namespace ipsph
