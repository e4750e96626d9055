#include "solvers/wcsph/time_step_wcsph.hpp"

#include <cmath>
#include <limits>

#include "solvers/sph_step/explicit_terms.hpp"

namespace ipsph {

template <int Dim>
TimeStepWcsph<Dim>::TimeStepWcsph(World<Dim>& world, const WcsphSettings& settings)
    : world_(world), settings_(settings), neighborhood_(world) {
  sound_speed_ = settings.sound_speed > 0 ? settings.sound_speed
                                          : std::sqrt(world.bulk_modulus / world.rest_density);
  tait_stiffness_ = world.rest_density * sound_speed_ * sound_speed_ / gamma;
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
  neighborhood_.update(world_, x, t);
  neighborhood_.density(world_, x, density_);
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
  const ViscousPairs<Dim> viscous(world_, settings_.artificial_viscosity, sound_speed_);
  const Kernel<Dim>& kernel = world_.kernel;
  const NeighborList& fluid_neighbors = neighborhood_.fluid();
  const NeighborList& boundary_neighbors = neighborhood_.boundary();
  const BoundarySamples<Dim>& samples = neighborhood_.samples();
  const bool walls = world_.boundary.size() > 0;
  acceleration_.resize(Dim, n);

#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    Vec<Dim> a = world_.gravity;
    const double pi_over_rho2 = pressure_[i] / (density_[i] * density_[i]);
    fluid_neighbors.for_each(i, [&](int j) {
      const Vec<Dim> r = x.col(i) - x.col(j);
      const Vec<Dim> grad = kernel.gradient(r);
      double coefficient = pi_over_rho2 + pressure_[j] / (density_[j] * density_[j]);
      const double vr = (v.col(i) - v.col(j)).dot(r);
      const double r2 = r.squaredNorm();
      coefficient += viscous.artificial(vr, r2, 0.5 * (density_[i] + density_[j]));
      a -= m * coefficient * grad;
      if (viscous.nu > 0) a += viscous.laminar(density_[j], vr, r2, grad);
    });
    if (walls) {
      boundary_neighbors.for_each(i, [&](int b) {
        const Vec<Dim> r = x.col(i) - samples.position.col(b);
        const Vec<Dim> grad = kernel.gradient(r);
        double coefficient = 2.0 * pi_over_rho2;
        const double vr = (v.col(i) - world_.colliders[samples.collider[b]].velocity).dot(r);
        coefficient += viscous.artificial(vr, r.squaredNorm(), density_[i]);
        a -= rho0 * samples.volume[b] * coefficient * grad;
      });
    }
    acceleration_.col(i) = a;
  }

  // Symplectic Euler: v^{n+1} = v^n + dt a(x^n, v^n), x^{n+1} = x^n + dt v^{n+1}.
  fluid.velocity += dt * acceleration_;
  advance_positions(world_, fluid_neighbors, density_, settings_.xsph, dt);
  max_acceleration_ = n > 0 ? acceleration_.colwise().norm().maxCoeff() : 0.0;
  const StepEnd end = end_of_step(world_, t + dt);
  stats.finite = end.finite;
  stats.max_speed = end.max_speed;
  stats.penetrations = end.penetrations;
  time_ = t + dt;  // evaluate() sees the state at the end of the step
  return stats;
}

template class TimeStepWcsph<2>;
template class TimeStepWcsph<3>;

}  // namespace ipsph
