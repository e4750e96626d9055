#pragma once
// Inertia: 1/2 sum_i m |x_i - x_tilde_i|^2 with x_tilde = x^n + h v^n (gravity is its own
// term). Weight 1 in the incremental potential; its Hessian is m I per particle.

#include "energy/energy_term.hpp"

namespace ipsph {

template <int Dim>
class InertiaEnergy : public EnergyTerm<Dim> {
 public:
  explicit InertiaEnergy(double mass) : mass_(mass) {}
  void set_target(const Points<Dim>& target) { target_ = target; }
  const Points<Dim>& target() const { return target_; }

  std::string name() const override { return "inertia"; }
  void begin_step(const StepStart<Dim>& step) override {
    target_ = step.position + step.dt * step.velocity;
  }
  double value(const ParticleState<Dim>& state) const override {
    return 0.5 * mass_ * (state.position - target_).squaredNorm();
  }
  void add_gradient(const ParticleState<Dim>& state, Eigen::VectorXd& gradient) const override {
    const Points<Dim> diff = mass_ * (state.position - target_);
    gradient += Eigen::Map<const Eigen::VectorXd>(diff.data(), diff.size());
  }
  void add_hessian(const ParticleState<Dim>& state, double weight, HessianMode,
                   StructuredHessian& hessian) override {
    for (int i = 0; i < state.size(); ++i)
      hessian.block<Dim>(i) += weight * mass_ * Mat<Dim>::Identity();
  }

 private:
  double mass_;
  Points<Dim> target_;
};

/// Gravity as a potential: -sum_i m g . x_i (linear: no Hessian).
template <int Dim>
class GravityEnergy : public EnergyTerm<Dim> {
 public:
  GravityEnergy(double mass, const Vec<Dim>& gravity) : mass_(mass), gravity_(gravity) {}
  std::string name() const override { return "gravity"; }
  double value(const ParticleState<Dim>& state) const override {
    return -mass_ * (gravity_.transpose() * state.position).sum();
  }
  void add_gradient(const ParticleState<Dim>& state, Eigen::VectorXd& gradient) const override {
    for (int i = 0; i < state.size(); ++i) gradient.template segment<Dim>(Dim * i) -= mass_ * gravity_;
  }
  void add_hessian(const ParticleState<Dim>&, double, HessianMode, StructuredHessian&) override {}

 private:
  double mass_;
  Vec<Dim> gravity_;
};

}  // namespace ipsph
