#pragma once
// Boundary barrier against one analytic collider (DESIGN §1; Li et al. 2020):
//   Psi = kappa_b sum_i sum_faces b(d_f(x_i)),  b the IPC log barrier of energy/barrier.hpp.
// Gradient kappa_b b' grad d; Hessian kappa_b (b'' grad d grad d^T + b' hess d), a Dim x Dim
// block per particle. b'' >= 0 and b' <= 0 inside (0, d_hat), and hess d is PSD for every
// shape here (0 for planes, (I - n n^T)/r for a sphere), so the projection drops b' hess d.
// The term owns its step bound: the closed-form largest step keeping every d > 0.

#include "energy/barrier.hpp"
#include "energy/energy_term.hpp"
#include "sph/colliders.hpp"

namespace ipsph {

template <int Dim>
class BarrierEnergy : public EnergyTerm<Dim> {
 public:
  BarrierEnergy(const Collider<Dim>& collider, double activation_distance, double stiffness)
      : collider_(collider), activation_distance_(activation_distance), stiffness_(stiffness) {}

  std::string name() const override { return std::string("barrier:") + to_string(collider_.type); }
  double activation_distance() const { return activation_distance_; }
  double stiffness() const { return stiffness_; }
  void set_stiffness(double stiffness) { stiffness_ = stiffness; }
  const Collider<Dim>& collider() const { return collider_; }

  double value(const ParticleState<Dim>& state) const override {
    double sum = 0;
    for (int i = 0; i < state.size(); ++i)
      for (int f = 0; f < collider_.face_count(); ++f)
        sum += barrier(collider_.distance(f, state.position.col(i), state.time), activation_distance_);
    return stiffness_ * sum;
  }

  void add_gradient(const ParticleState<Dim>& state, Eigen::VectorXd& gradient) const override {
#pragma omp parallel for schedule(static)
    for (int i = 0; i < state.size(); ++i) {
      for (int f = 0; f < collider_.face_count(); ++f) {
        Vec<Dim> grad = Vec<Dim>::Zero();
        const double d = collider_.distance(f, state.position.col(i), state.time, &grad);
        if (d >= activation_distance_) continue;
        gradient.template segment<Dim>(Dim * i) +=
            stiffness_ * barrier_first_derivative(d, activation_distance_) * grad;
      }
    }
  }

  void add_hessian(const ParticleState<Dim>& state, double weight, HessianMode mode,
                   HessianParts<Dim>& parts) const override {
#pragma omp parallel for schedule(static)
    for (int i = 0; i < state.size(); ++i) {
      for (int f = 0; f < collider_.face_count(); ++f) {
        Vec<Dim> grad = Vec<Dim>::Zero();
        Mat<Dim> hess = Mat<Dim>::Zero();
        const double d = collider_.distance(f, state.position.col(i), state.time, &grad, &hess);
        if (d >= activation_distance_) continue;
        Mat<Dim> block = barrier_second_derivative(d, activation_distance_) * grad * grad.transpose();
        if (mode == HessianMode::exact) block += barrier_first_derivative(d, activation_distance_) * hess;
        parts.blocks[i] += weight * stiffness_ * block;
      }
    }
  }

  double max_step(const ParticleState<Dim>& state, const Points<Dim>& direction) const override {
    double alpha = std::numeric_limits<double>::infinity();
    for (int i = 0; i < state.size(); ++i)
      alpha = std::min(alpha, collider_.max_step(state.position.col(i), direction.col(i), state.time));
    return alpha;
  }

  /// Smallest distance of any particle to this collider.
  double min_distance(const ParticleState<Dim>& state) const {
    double d = std::numeric_limits<double>::infinity();
    for (int i = 0; i < state.size(); ++i)
      d = std::min(d, collider_.distance(state.position.col(i), state.time));
    return d;
  }

 private:
  Collider<Dim> collider_;
  double activation_distance_, stiffness_;
};

}  // namespace ipsph
