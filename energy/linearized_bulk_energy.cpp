#include "energy/linearized_bulk_energy.hpp"

#include "energy/assembly.hpp"

namespace ipsph {

template <int Dim>
void LinearizedBulkEnergy<Dim>::begin_step(const StepStart<Dim>& step) {
  start_ = step.position;
  start_state_.time = step.time_next;
  start_state_.update(start_);
  const double rho0 = world_.rest_density;
  std::vector<int> particles(start_.cols()), samples;
  for (int i = 0; i < start_.cols(); ++i) particles[i] = i;
  const bool sample_rows = bulk_.settings().boundary_energy && start_state_.has_boundary() &&
                           static_cast<int>(start_state_.sample_density.size()) == start_state_.boundary().size();
  if (sample_rows)
    for (int b = 0; b < start_state_.boundary().size(); ++b)
      if (start_state_.sample_density[b] > 0) samples.push_back(b);
  rows_ = BulkEnergy<Dim>::volume_ratio_rows(start_state_, particles, samples);
  const int n = static_cast<int>(particles.size()), m = n + static_cast<int>(samples.size());
  start_ratio_.resize(m);
  volume_.resize(m);
  owner_ = particles;
  for (int i = 0; i < n; ++i) {
    start_ratio_[i] = rho0 / start_state_.density[i];
    volume_[i] = world_.fluid.rest_volume;
  }
  for (int k = n; k < m; ++k) {
    const int b = samples[k - n];
    start_ratio_[k] = rho0 / start_state_.sample_density[b];
    volume_[k] = start_state_.boundary().volume[b];
    owner_.push_back(-1 - b);
  }
  sticky_.assign(bulk_.settings().monotone_active_set ? m : 0, 0);
}

template <int Dim>
Eigen::VectorXd LinearizedBulkEnergy<Dim>::volume_ratios(const Points<Dim>& x) const {
  const Points<Dim> displacement = x - start_;
  return start_ratio_ + rows_ * Eigen::Map<const Eigen::VectorXd>(displacement.data(), displacement.size());
}

template <int Dim>
Eigen::VectorXd LinearizedBulkEnergy<Dim>::strains(const Points<Dim>& x) const {
  Eigen::VectorXd e = volume_ratios(x).array() - 1.0;
  if (bulk_.settings().compression_only) e = e.cwiseMin(0.0);
  return e;
}

template <int Dim>
double LinearizedBulkEnergy<Dim>::value(const ParticleState<Dim>& state) const {
  const Eigen::VectorXd e = strains(state.position);
  return 0.5 * bulk_.settings().bulk_modulus * volume_.dot(e.cwiseAbs2());
}

template <int Dim>
void LinearizedBulkEnergy<Dim>::add_gradient(const ParticleState<Dim>& state,
                                             Eigen::VectorXd& gradient) const {
  const Eigen::VectorXd e = strains(state.position);
  gradient += rows_.transpose() * (bulk_.settings().bulk_modulus * volume_.cwiseProduct(e));
}

template <int Dim>
void LinearizedBulkEnergy<Dim>::add_hessian(const ParticleState<Dim>& state, double weight,
                                            HessianMode mode, StructuredHessian& hessian) {
  // Exact: kappa V chi dJ dJ^T per active row. The PSD modes keep the bulk term's anti-chatter
  // rows (J < 1 + margin, and the monotone active set), at full weight: at the nonlinear
  // model's model_row_weight this quadratic model took 4.1 / 50.6 linear solves per step at
  // h = 2 / 5 ms on the real-water dam break, against 3.5 / 21.3 (docs/solver.md).
  const Eigen::VectorXd J = volume_ratios(state.position);
  const BulkSettings& s = bulk_.settings();
  std::vector<int> active;
  for (int k = 0; k < J.size(); ++k) {
    const bool compressed = s.compression_only ? J[k] < 1.0 : true;
    const bool keep = mode != HessianMode::exact &&
                      (J[k] < 1.0 + s.active_margin || (!sticky_.empty() && sticky_[k]));
    if (compressed || keep) active.push_back(k);
  }
  using RowMatrix = Eigen::SparseMatrix<double, Eigen::RowMajor>;
  RowMatrix R(static_cast<int>(active.size()), rows_.cols());
  long nonzeros = 0;
  for (int k : active) nonzeros += rows_.outerIndexPtr()[k + 1] - rows_.outerIndexPtr()[k];
  R.reserve(nonzeros);
  Eigen::VectorXd w(static_cast<int>(active.size()));
  std::vector<int> owners;
  for (int r = 0; r < static_cast<int>(active.size()); ++r) {
    const int k = active[r];
    R.startVec(r);
    for (RowMatrix::InnerIterator it(rows_, k); it; ++it) R.insertBack(r, it.col()) = it.value();
    w[r] = weight * volume_[k] * s.bulk_modulus;
    owners.push_back(owner_[k]);
    if (!sticky_.empty() && owner_[k] >= 0) sticky_[k] = 1;
  }
  R.finalize();
  append_rows(hessian, std::move(R), std::move(w), std::move(owners));
}

template class LinearizedBulkEnergy<2>;
template class LinearizedBulkEnergy<3>;

}  // namespace ipsph
