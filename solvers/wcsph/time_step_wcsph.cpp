#include "solvers/wcsph/time_step_wcsph.hpp"

#include <cmath>
#include <limits>

namespace ipsph {

template <int Dim>
TimeStepWcsph<Dim>::TimeStepWcsph(World<Dim>& world, const WcsphSettings& settings)
    : world_(world), settings_(settings) {
  sound_speed_ = settings.sound_speed > 0 ? settings.sound_speed
                                          : std::sqrt(world.bulk_modulus / world.rest_density);
  tait_stiffness_ = world.rest_density * sound_speed_ * sound_speed_ / gamma;
  boundary_ = world.boundary;
  if (boundary_.size() > 0) boundary_grid_.build(boundary_.position, world.support_radius());
  acceleration_.setZero(Dim, world.fluid.size());
}

template <int Dim>
double TimeStepWcsph<Dim>::stable_dt() const {
  const Points<Dim>& v = world_.fluid.velocity;
  const double v_max = v.cols() > 0 ? v.colwise().norm().maxCoeff() : 0.0;
  double dt = settings_.cfl * world_.support_radius() / (sound_speed_ + v_max);
  if (max_acceleration_ > 0)
    dt = std::min(dt, 0.25 * std::sqrt(0.5 * world_.support_radius() / max_acceleration_));
  if (settings_.max_dt > 0) dt = std::min(dt, settings_.max_dt);
  return dt;
}

template <int Dim>
void TimeStepWcsph<Dim>::compute_density_and_pressure(double t) {
  const Points<Dim>& x = world_.fluid.position;
  time_ = t;
  if (world_.has_moving_colliders() && boundary_.size() > 0) {
    world_.boundary_at(t, boundary_);
    boundary_grid_.build(boundary_.position, world_.support_radius());
  }
  fluid_grid_.build(x, world_.support_radius());
  fluid_neighbors_ = fluid_grid_.query(x, true);
  const bool walls = boundary_.size() > 0;
  if (walls) boundary_neighbors_ = boundary_grid_.query(x, false);
  compute_density(world_.kernel, x, world_.fluid.mass, fluid_neighbors_, boundary_,
                  walls ? &boundary_neighbors_ : nullptr, world_.rest_density, density_);
  pressure_.resize(density_.size());
  const double rho0 = world_.rest_density;
  for (size_t i = 0; i < density_.size(); ++i)
    pressure_[i] = tait_stiffness_ * (std::pow(density_[i] / rho0, gamma) - 1.0);
  if (settings_.clamp_pressure)
    for (double& p : pressure_) p = std::max(0.0, p);
}

template <int Dim>
void TimeStepWcsph<Dim>::evaluate(std::vector<double>& density, std::vector<double>& pressure) {
  compute_density_and_pressure(time_);
  density = density_;
  pressure = pressure_;
}

template <int Dim>
WcsphStepStats TimeStepWcsph<Dim>::step(double t, double dt) {
  WcsphStepStats stats;
  compute_density_and_pressure(t);
  density_error(density_, world_.rest_density, stats.max_density_error, stats.mean_density_error);

  FluidParticles<Dim>& fluid = world_.fluid;
  const int n = fluid.size();
  const Points<Dim>& x = fluid.position;
  const Points<Dim>& v = fluid.velocity;
  const double m = fluid.mass, rho0 = world_.rest_density;
  const double smoothing = 0.5 * world_.support_radius();  // h = r_s / 2 for the AV terms
  const double eps2 = 0.01 * smoothing * smoothing;
  const double alpha = settings_.artificial_viscosity, nu = world_.viscosity;
  const Kernel<Dim>& kernel = world_.kernel;
  const bool walls = world_.boundary.size() > 0;
  acceleration_.resize(Dim, n);

#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    Vec<Dim> a = world_.gravity;
    const double pi_over_rho2 = pressure_[i] / (density_[i] * density_[i]);
    fluid_neighbors_.for_each(i, [&](int j) {
      const Vec<Dim> r = x.col(i) - x.col(j);
      const Vec<Dim> grad = kernel.gradient(r);
      double coefficient = pi_over_rho2 + pressure_[j] / (density_[j] * density_[j]);
      const double vr = (v.col(i) - v.col(j)).dot(r);
      const double r2 = r.squaredNorm();
      if (alpha > 0 && vr < 0) {
        const double mu = smoothing * vr / (r2 + eps2);
        coefficient += -alpha * sound_speed_ * mu / (0.5 * (density_[i] + density_[j]));
      }
      a -= m * coefficient * grad;
      if (nu > 0) a += m * 2.0 * (Dim + 2) * nu / density_[j] * vr / (r2 + eps2) * grad;
    });
    if (walls) {
      boundary_neighbors_.for_each(i, [&](int b) {
        const Vec<Dim> r = x.col(i) - boundary_.position.col(b);
        const Vec<Dim> grad = kernel.gradient(r);
        double coefficient = 2.0 * pi_over_rho2;
        const double vr = (v.col(i) - world_.colliders[boundary_.collider[b]].velocity).dot(r);
        if (alpha > 0 && vr < 0) {
          const double mu = smoothing * vr / (r.squaredNorm() + eps2);
          coefficient += -alpha * sound_speed_ * mu / density_[i];
        }
        a -= rho0 * boundary_.volume[b] * coefficient * grad;
      });
    }
    acceleration_.col(i) = a;
  }

  // Symplectic Euler: v^{n+1} = v^n + dt a(x^n, v^n), x^{n+1} = x^n + dt v^{n+1}.
  fluid.velocity += dt * acceleration_;
  if (settings_.xsph > 0) {
    Points<Dim> smoothed = fluid.velocity;
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
      Vec<Dim> correction = Vec<Dim>::Zero();
      fluid_neighbors_.for_each(i, [&](int j) {
        correction += m / (0.5 * (density_[i] + density_[j])) *
                      (fluid.velocity.col(j) - fluid.velocity.col(i)) *
                      kernel.value(x.col(i) - x.col(j));
      });
      smoothed.col(i) += settings_.xsph * correction;
    }
    fluid.position += dt * smoothed;
  } else {
    fluid.position += dt * fluid.velocity;
  }
  max_acceleration_ = n > 0 ? acceleration_.colwise().norm().maxCoeff() : 0.0;
  stats.finite = fluid.position.allFinite() && fluid.velocity.allFinite();
  stats.max_speed = n > 0 && stats.finite ? fluid.velocity.colwise().norm().maxCoeff() : 0.0;
  if (stats.finite) stats.penetrations = count_penetrations(world_, fluid.position, t + dt);
  time_ = t + dt;  // evaluate() sees the state at the end of the step
  return stats;
}

template class TimeStepWcsph<2>;
template class TimeStepWcsph<3>;

}  // namespace ipsph
