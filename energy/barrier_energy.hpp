#pragma once
// Boundary barrier against one analytic collider (docs/design.md §1; Li et al. 2020):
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
  /// stiffness kappa_b > 0 stays fixed; 0 makes it m / h^2 at every step (mass = particle
  /// mass), so that h^2 kappa_b b(d) = m b(d): the barrier scales like inertia.
  BarrierEnergy(const Collider<Dim>& collider, double activation_distance, double stiffness,
                double mass = 0)
      : collider_(collider),
        activation_distance_(activation_distance),
        stiffness_(stiffness),
        fixed_stiffness_(stiffness),
        mass_(mass) {}

  std::string name() const override { return std::string("barrier:") + to_string(collider_.type); }
  double activation_distance() const { return activation_distance_; }
  double stiffness() const { return stiffness_; }
  void set_stiffness(double stiffness) { stiffness_ = stiffness; }
  const Collider<Dim>& collider() const { return collider_; }

  void begin_step(const StepStart<Dim>& step) override {
    stiffness_ = fixed_stiffness_ > 0 ? fixed_stiffness_ : mass_ / (step.dt * step.dt);
  }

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
                   StructuredHessian& hessian) override {
#pragma omp parallel for schedule(static)
    for (int i = 0; i < state.size(); ++i) {
      for (int f = 0; f < collider_.face_count(); ++f) {
        Vec<Dim> grad = Vec<Dim>::Zero();
        Mat<Dim> hess = Mat<Dim>::Zero();
        const double d = collider_.distance(f, state.position.col(i), state.time, &grad, &hess);
        if (d >= activation_distance_) continue;
        Mat<Dim> block = barrier_second_derivative(d, activation_distance_) * grad * grad.transpose();
        if (mode == HessianMode::exact) block += barrier_first_derivative(d, activation_distance_) * hess;
        hessian.block<Dim>(i) += weight * stiffness_ * block;
      }
    }
  }

  bool feasible(const Points<Dim>& x, double time) const override {
    for (int i = 0; i < x.cols(); ++i)
      if (collider_.distance(x.col(i), time) <= 0) return false;
    return true;
  }

  double max_step(const Points<Dim>& x, const Points<Dim>& direction, double time) const override {
    double alpha = std::numeric_limits<double>::infinity();
    for (int i = 0; i < x.cols(); ++i)
      alpha = std::min(alpha, collider_.max_step(x.col(i), direction.col(i), time));
    return alpha;
  }

  /// Smallest distance of any particle of x to this collider at `time`.
  double min_distance(const Points<Dim>& x, double time) const {
    double d = std::numeric_limits<double>::infinity();
    for (int i = 0; i < x.cols(); ++i) d = std::min(d, collider_.distance(x.col(i), time));
    return d;
  }

 private:
  Collider<Dim> collider_;
  double activation_distance_, stiffness_, fixed_stiffness_, mass_;
};

}  // namespace ipsph
