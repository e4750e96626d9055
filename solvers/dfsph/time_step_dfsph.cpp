#include "solvers/dfsph/time_step_dfsph.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>
#include <utility>

#include "solvers/sph_step/explicit_terms.hpp"
#include "sph/density.hpp"

namespace ipsph {

namespace {
/// Points of the lattice s Z^Dim other than 0 within the support radius: the neighbour count
/// of a particle inside the initial block (8 in 2D and 26 in 3D at r_s = 2 s).
template <int Dim>
int lattice_neighbors(double support_over_spacing) {
  const int reach = static_cast<int>(std::ceil(support_over_spacing));
  const double r2 = support_over_spacing * support_over_spacing;
  int count = 0;
  const int side = 2 * reach + 1;
  const int total = Dim == 2 ? side * side : side * side * side;
  for (int code = 0; code < total; ++code) {
    int rest = code, squared = 0;
    for (int d = 0; d < Dim; ++d) {
      const int k = rest % side - reach;
      rest /= side;
      squared += k * k;
    }
    if (squared > 0 && squared < r2) ++count;
  }
  return count;
}

}  // namespace

template <int Dim>
TimeStepDfsph<Dim>::TimeStepDfsph(World<Dim>& world, const DfsphSettings& settings, double step_cap)
    : world_(world),
      settings_(settings),
      max_dt_(settings.max_dt > 0 ? settings.max_dt : step_cap),
      first_(world),
      second_(world) {
  sound_speed_ = settings.sound_speed > 0 ? settings.sound_speed
                                          : std::sqrt(world.bulk_modulus / world.rest_density);
  // A particle with fewer than about three quarters of a full neighbourhood sits at the free
  // surface, where a positive velocity divergence is the fluid spreading, not compressing
  // (the reference implementation's 20 of 26 in 3D).
  const int full = lattice_neighbors<Dim>(world.support_radius() / world.spacing);
  deficient_below_ = static_cast<int>(std::ceil(0.75 * full));
  const int n = world.fluid.size();
  ids_ = world.fluid.id;
  kappa_.assign(n, 0.0);
  kappa_divergence_.assign(n, 0.0);
  pressure_warm_.assign(n, 0.0);
  impulse_.assign(n, 0.0);
  acceleration_.resize(Dim, n);
  acceleration_.colwise() = world.gravity;
  last_dt_ = max_dt_;
}

template <int Dim>
void TimeStepDfsph<Dim>::follow_reordering() {
  const std::vector<int>& ids = world_.fluid.id;
  if (ids == ids_) return;
  std::unordered_map<int, int> old_index;
  for (int k = 0; k < static_cast<int>(ids_.size()); ++k) old_index[ids_[k]] = k;
  const std::vector<double> kappa = kappa_, kappa_divergence = kappa_divergence_;
  const std::vector<double> pressure_warm = pressure_warm_, impulse = impulse_;
  const Points<Dim> acceleration = acceleration_;
  for (int i = 0; i < static_cast<int>(ids.size()); ++i) {
    const int k = old_index.at(ids[i]);
    kappa_[i] = kappa[k];
    kappa_divergence_[i] = kappa_divergence[k];
    pressure_warm_[i] = pressure_warm[k];
    impulse_[i] = impulse[k];
    acceleration_.col(i) = acceleration.col(k);
  }
  ids_ = ids;
  prepared_ = false;
}

template <int Dim>
double TimeStepDfsph<Dim>::stable_dt() {
  follow_reordering();
  const Points<Dim>& v = world_.fluid.velocity;
  double speed2 = 0;
  for (int i = 0; i < v.cols(); ++i)
    speed2 = std::max(speed2, (v.col(i) + last_dt_ * acceleration_.col(i)).squaredNorm());
  const double dt = speed2 > 0 ? settings_.cfl * world_.spacing / std::sqrt(speed2)
                               : std::numeric_limits<double>::infinity();
  return std::min({dt, max_dt_, step_limit_});
}

template <int Dim>
void TimeStepDfsph<Dim>::prepare(double t) {
  const Points<Dim>& x = world_.fluid.position;
  const bool reusable =
      prepared_ && prepared_position_.cols() == x.cols() && prepared_position_ == x;
  if (!reusable) {
    now_->update(world_, x, t);
    now_->density(world_, x, density_);
  }
  prepared_ = false;
  compute_factors();
}

template <int Dim>
void TimeStepDfsph<Dim>::compute_factors() {
  const Points<Dim>& x = world_.fluid.position;
  const NeighborList& fluid = now_->fluid();
  const NeighborList& boundary = now_->boundary();
  const BoundarySamples<Dim>& samples = now_->samples();
  const bool walls = now_->has_walls();
  const double volume = world_.fluid.rest_volume;
  const int n = world_.fluid.size();
  fluid_gradient_.resize(fluid.index.size());
  boundary_gradient_.resize(walls ? boundary.index.size() : 0);
  boundary_velocity_.resize(boundary_gradient_.size());
  boundary_share_.resize(boundary_gradient_.size());
  pair_sum_.resize(n);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    double pair_sum = 0;
    for (int k = fluid.offset[i]; k < fluid.offset[i + 1]; ++k) {
      const Vec<Dim> g = volume * world_.kernel.gradient(x.col(i) - x.col(fluid.index[k]));
      fluid_gradient_[k] = g;
      pair_sum += g.squaredNorm();
    }
    pair_sum_[i] = pair_sum;
    for (int k = boundary.offset[i]; walls && k < boundary.offset[i + 1]; ++k) {
      const int b = boundary.index[k];
      const Vec<Dim> r = x.col(i) - samples.position.col(b);
      boundary_gradient_[k] = samples.volume[b] * world_.kernel.gradient(r);
      boundary_share_[k] = world_.kernel.value(r);  // W_ib until weigh_samples
      boundary_velocity_[k] = world_.colliders[samples.collider[b]].velocity;
    }
  }
  if (walls) weigh_samples();
  compute_alpha();
}

template <int Dim>
void TimeStepDfsph<Dim>::weigh_samples() {
  // A sample's stiffness is extrapolated from the fluid around it (Adami et al. 2012, the
  // pressure boundaries of Band et al. 2018): kappa_b = sum_i w_ib kappa_i + G_b, with the
  // Shepard weights w_ib = W_ib / sum_i W_ib and the hydrostatic part
  // G_b = sum_i w_ib g . (x_b - x_i) (clamped at 0: no wall pulls). Mirroring the particle's
  // own kappa instead (kappa_b = kappa_i) carries no pressure gradient along a wall: the
  // column beside a side wall of a still tank lacked 15 % of its support and slid down,
  // driving a circulation (docs/solver.md).
  const Points<Dim>& x = world_.fluid.position;
  const NeighborList& boundary = now_->boundary();
  const BoundarySamples<Dim>& samples = now_->samples();
  const int n = world_.fluid.size();
  std::vector<double> weight(samples.size(), 0.0);
  sample_gravity_.assign(samples.size(), 0.0);
  for (int i = 0; i < n; ++i) {  // in index order: the same sums on any thread count
    for (int k = boundary.offset[i]; k < boundary.offset[i + 1]; ++k) {
      const int b = boundary.index[k];
      weight[b] += boundary_share_[k];
      sample_gravity_[b] +=
          boundary_share_[k] * world_.gravity.dot(samples.position.col(b) - x.col(i));
    }
  }
  for (int b = 0; b < samples.size(); ++b)
    sample_gravity_[b] = weight[b] > 0 ? std::max(sample_gravity_[b] / weight[b], 0.0) : 0.0;
  for (size_t k = 0; k < boundary.index.size(); ++k) {
    const double w = weight[boundary.index[k]];
    boundary_share_[k] = w > 0 ? boundary_share_[k] / w : 0.0;
  }
}

template <int Dim>
void TimeStepDfsph<Dim>::compute_alpha() {
  // The diagonal of the Jacobi system: kappa_i moves v_i by -h (g_f + g_b + g_e) kappa_i
  // (g_e = sum_b w_ib V_b grad W_ib: through the samples it feeds) and each neighbour j by
  // h V_j grad W_ij kappa_i; the residual sees v_i through g_f + g_b. Left out: what kappa_i
  // does to a neighbour j through a sample both see (a w_ib-weighted term of j's samples).
  const NeighborList& fluid = now_->fluid();
  const NeighborList& boundary = now_->boundary();
  const bool walls = now_->has_walls();
  const double floor = 1e-6 / (world_.spacing * world_.spacing);
  const int n = world_.fluid.size();
  alpha_.resize(n);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    Vec<Dim> g_fluid = Vec<Dim>::Zero(), g_boundary = Vec<Dim>::Zero(), g_fed = Vec<Dim>::Zero();
    for (int k = fluid.offset[i]; k < fluid.offset[i + 1]; ++k) g_fluid += fluid_gradient_[k];
    for (int k = boundary.offset[i]; walls && k < boundary.offset[i + 1]; ++k) {
      g_boundary += boundary_gradient_[k];
      g_fed += boundary_share_[k] * boundary_gradient_[k];
    }
    const double diagonal = (g_fluid + g_boundary + g_fed).dot(g_fluid + g_boundary) + pair_sum_[i];
    alpha_[i] = diagonal > floor ? 1.0 / diagonal : 0.0;
  }
}

template <int Dim>
double TimeStepDfsph<Dim>::residuals(Solve solve, double dt, std::vector<double>& residual) const {
  const Points<Dim>& v = world_.fluid.velocity;
  const NeighborList& fluid = now_->fluid();
  const NeighborList& boundary = now_->boundary();
  const bool walls = now_->has_walls();
  const double rho0 = world_.rest_density;
  const int n = world_.fluid.size();
  residual.resize(n);
  std::vector<double> error(n);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    // D rho_i / Dt / rho0 = sum_j V_j (v_i - v_j) . grad W_ij + sum_b V_b (v_i - v_b) . grad W_ib
    double rate = 0;
    int neighbors = fluid.count(i);
    for (int k = fluid.offset[i]; k < fluid.offset[i + 1]; ++k)
      rate += (v.col(i) - v.col(fluid.index[k])).dot(fluid_gradient_[k]);
    if (walls) {
      neighbors += boundary.count(i);
      for (int k = boundary.offset[i]; k < boundary.offset[i + 1]; ++k)
        rate += (v.col(i) - boundary_velocity_[k]).dot(boundary_gradient_[k]);
    }
    if (solve == Solve::density) {
      residual[i] = density_[i] / rho0 + dt * rate - 1.0 + density_offset_[i];
      error[i] = std::max(residual[i], 0.0);
    } else {
      residual[i] = neighbors < deficient_below_ ? 0.0 : rate;
      error[i] = std::max(residual[i], 0.0) * dt;
    }
  }
  double sum = 0;  // in index order: the same on any thread count
  for (double e : error) sum += e;
  return n > 0 ? sum / n : 0.0;
}

template <int Dim>
void TimeStepDfsph<Dim>::apply(const std::vector<double>& delta_kappa, double dt) {
  Points<Dim>& v = world_.fluid.velocity;
  const NeighborList& fluid = now_->fluid();
  const NeighborList& boundary = now_->boundary();
  const bool walls = now_->has_walls();
  const int n = world_.fluid.size();
  // The samples' stiffness, extrapolated from the particles around them (weigh_samples).
  std::vector<double>& sample = sample_kappa_;
  sample.assign(walls ? now_->samples().size() : 0, 0.0);
  for (int i = 0; i < n && walls; ++i)  // in index order: the same on any thread count
    for (int k = boundary.offset[i]; k < boundary.offset[i + 1]; ++k)
      sample[boundary.index[k]] += boundary_share_[k] * delta_kappa[i];
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    const double own = delta_kappa[i];
    Vec<Dim> change = Vec<Dim>::Zero();
    for (int k = fluid.offset[i]; k < fluid.offset[i + 1]; ++k)
      change += (own + delta_kappa[fluid.index[k]]) * fluid_gradient_[k];
    for (int k = boundary.offset[i]; walls && k < boundary.offset[i + 1]; ++k)
      change += (own + sample[boundary.index[k]]) * boundary_gradient_[k];
    v.col(i) -= dt * change;
  }
}

template <int Dim>
std::vector<double> TimeStepDfsph<Dim>::warm_started(Solve solve, double dt,
                                                     const std::vector<double>& stored,
                                                     double factor) {
  std::vector<double> kappa(world_.fluid.size(), 0.0);
  if (!settings_.warm_start) return kappa;
  std::vector<double> residual;
  residuals(solve, dt, residual);
  // Only where the particle is being compressed now: elsewhere the old stiffness would push
  // apart particles that are already separating.
  for (size_t i = 0; i < kappa.size(); ++i) kappa[i] = residual[i] > 0 ? factor * stored[i] : 0.0;
  apply(kappa, dt);
  return kappa;
}

template <int Dim>
int TimeStepDfsph<Dim>::iterate(Solve solve, double dt, std::vector<double>& kappa,
                                double tolerance, int min_iterations, int max_iterations,
                                double& error, bool& cap_hit) {
  // kappa increment max(r_i, 0) alpha_i / h^2 (density: r = rho*/rho0 - 1) or
  // max(r_i, 0) alpha_i / h (divergence: r = D rho/Dt / rho0). Only compression is corrected,
  // so kappa grows monotonically within a solve: a projected update that may also lower kappa
  // diverged on the dam break (the free-surface rows drive it).
  const double scale = solve == Solve::density ? dt * dt : dt;
  const int n = world_.fluid.size();
  std::vector<double> residual, delta(n);
  error = residuals(solve, dt, residual);
  int iterations = 0;
  while ((error > tolerance || iterations < min_iterations) && iterations < max_iterations) {
    for (int i = 0; i < n; ++i) {
      delta[i] = std::max(residual[i], 0.0) * alpha_[i] / scale;
      kappa[i] += delta[i];
    }
    apply(delta, dt);
    error = residuals(solve, dt, residual);
    ++iterations;
  }
  cap_hit = error > tolerance;
  return iterations;
}

template <int Dim>
void TimeStepDfsph<Dim>::add_non_pressure(double dt) {
  const Points<Dim>& x = world_.fluid.position;
  Points<Dim>& v = world_.fluid.velocity;
  const ViscousPairs<Dim> viscous(world_, settings_.artificial_viscosity, sound_speed_);
  const bool viscosity = viscous.alpha > 0 || viscous.nu > 0;
  const NeighborList& fluid = now_->fluid();
  const NeighborList& boundary = now_->boundary();
  const bool walls = now_->has_walls();
  const double volume = world_.fluid.rest_volume, m = world_.fluid.mass;
  const BoundarySamples<Dim>& samples = now_->samples();
  const int n = world_.fluid.size();
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    Vec<Dim> a = world_.gravity;
    for (int k = fluid.offset[i]; viscosity && k < fluid.offset[i + 1]; ++k) {
      const int j = fluid.index[k];
      const Vec<Dim> grad_w = fluid_gradient_[k] / volume, between = x.col(i) - x.col(j);
      const double approach = (v.col(i) - v.col(j)).dot(between), d2 = between.squaredNorm();
      a -= m * viscous.artificial(approach, d2, 0.5 * (density_[i] + density_[j])) * grad_w;
      if (viscous.nu > 0) a += viscous.laminar(density_[j], approach, d2, grad_w);
    }
    for (int k = boundary.offset[i]; walls && k < boundary.offset[i + 1]; ++k) {
      const int b = boundary.index[k];
      // The samples' hydrostatic part G_b: the wall carrying the weight (weigh_samples).
      a -= sample_gravity_[b] * boundary_gradient_[k];
      if (viscous.alpha <= 0) continue;
      const Vec<Dim> between = x.col(i) - samples.position.col(b);
      const double approach = (v.col(i) - boundary_velocity_[k]).dot(between);
      // boundary_gradient_ holds V_b grad W: the AV force rho0 V_b Pi grad W
      a -= world_.rest_density * viscous.artificial(approach, between.squaredNorm(), density_[i]) *
           boundary_gradient_[k];
    }
    acceleration_.col(i) = a;
  }
  v += dt * acceleration_;
}

template <int Dim>
DfsphStepStats TimeStepDfsph<Dim>::step(double t, double dt) {
  follow_reordering();
  DfsphStepStats stats = advance(t, dt, 0);
  time_ = t + dt;
  // After a halved step the next ones grow back by at most half of themselves at a time.
  step_limit_ = stats.rejected > 0 ? last_dt_ : 1.5 * step_limit_;
  return stats;
}

template <int Dim>
typename TimeStepDfsph<Dim>::Saved TimeStepDfsph<Dim>::save() const {
  return {world_.fluid.position, world_.fluid.velocity,
          acceleration_,         kappa_divergence_,
          pressure_warm_,        impulse_,
          impulse_time_,         last_dt_};
}

template <int Dim>
void TimeStepDfsph<Dim>::restore(const Saved& saved) {
  world_.fluid.position = saved.position;
  world_.fluid.velocity = saved.velocity;
  acceleration_ = saved.acceleration;
  kappa_divergence_ = saved.kappa_divergence;
  pressure_warm_ = saved.pressure_warm;
  impulse_ = saved.impulse;
  impulse_time_ = saved.impulse_time;
  last_dt_ = saved.last_dt;
  prepared_ = false;
}

template <int Dim>
DfsphStepStats TimeStepDfsph<Dim>::advance(double t, double dt, int halvings) {
  // A step whose positions end above the tolerance (or not finite) is taken again as two
  // halves, down to dt / 2^max_halvings: from rest the CFL step is the free-fall one (about
  // sqrt(cfl s / g), 10 ms on the dam break), and one solve would have to build the whole
  // column's pressure with the first-order prediction of the density far off.
  const Saved saved = save();
  const DfsphStepStats whole = attempt(t, dt);
  const bool met = whole.finite && !whole.pressure_cap_hit && !whole.divergence_cap_hit;
  if (met || halvings == max_halvings) return whole;
  restore(saved);
  const double half = 0.5 * dt;
  const DfsphStepStats first = advance(t, half, halvings + 1);
  DfsphStepStats stats = first.finite ? advance(t + half, dt - half, halvings + 1) : first;
  if (first.finite) {
    stats.pressure_iterations += first.pressure_iterations;
    stats.divergence_iterations += first.divergence_iterations;
    stats.density_corrections += first.density_corrections;
    stats.wall_contacts += first.wall_contacts;
    stats.rejected += first.rejected;
    stats.substeps += first.substeps;
  }
  // The rejected attempt's work counts too.
  stats.pressure_iterations += whole.pressure_iterations;
  stats.divergence_iterations += whole.divergence_iterations;
  stats.density_corrections += whole.density_corrections;
  ++stats.rejected;
  return stats;
}

template <int Dim>
DfsphStepStats TimeStepDfsph<Dim>::attempt(double t, double dt) {
  prepare(t);
  DfsphStepStats stats;
  const int n = world_.fluid.size();
  if (settings_.divergence_solver) {
    // kappa_v h is stored; the reference implementation warm-starts with half of it.
    std::vector<double> kappa = warm_started(Solve::divergence, dt, kappa_divergence_, 0.5 / dt);
    const std::vector<double> warm = kappa;
    stats.divergence_iterations = iterate(
        Solve::divergence, dt, kappa, settings_.max_divergence_error, 1,
        settings_.max_divergence_iterations, stats.divergence_error, stats.divergence_cap_hit);
    for (int i = 0; i < n; ++i) {
      kappa_divergence_[i] = (kappa[i] - warm[i]) * dt;
      impulse_[i] += kappa[i] * dt;
    }
  }
  add_non_pressure(dt);
  density_offset_.assign(n, 0.0);
  kappa_ = warm_started(Solve::density, dt, pressure_warm_, 1.0);
  const std::vector<double> warm = kappa_;
  stats.pressure_iterations =
      iterate(Solve::density, dt, kappa_, settings_.max_density_error, settings_.min_iterations,
              settings_.max_iterations, stats.predicted_density_error, stats.pressure_cap_hit);
  move_and_check(t, dt, stats);
  for (int i = 0; i < n; ++i) {
    pressure_warm_[i] = kappa_[i] - warm[i];
    impulse_[i] += kappa_[i] * dt;
  }
  impulse_time_ += dt;
  last_dt_ = dt;
  time_ = t + dt;
  return stats;
}

template <int Dim>
int TimeStepDfsph<Dim>::keep_off_walls(double t, double dt) {
  // The samples hold a particle off a wall only through its density. One short of fluid
  // neighbours (a front sliding on the floor, a splash, the column's corner) stays below rho0
  // and the density solve lets it close in until the samples make its density up: a lone
  // particle beside a flat wall reaches rho0 only 0.06 s behind the wall plane. So the step
  // also keeps every particle `clearance` off each collider face at its end, removing the
  // approach that would take it closer (an inelastic contact; the fluid's first row at rest
  // is at s / 2, twice as far, so a still or pressed fluid never meets it).
  const double clearance = 0.25 * world_.spacing;
  const Points<Dim>& x = world_.fluid.position;
  Points<Dim>& v = world_.fluid.velocity;
  const int n = world_.fluid.size();
  int contacts = 0;
#pragma omp parallel for schedule(static) reduction(+ : contacts)
  for (int i = 0; i < n; ++i) {
    bool touched = false;
    for (const Collider<Dim>& c : world_.colliders) {
      for (int f = 0; f < c.face_count(); ++f) {
        Vec<Dim> normal;
        const double d = c.distance(f, x.col(i), t, &normal);
        const double reached = d + dt * (v.col(i) - c.velocity).dot(normal);
        if (reached >= clearance) continue;
        v.col(i) += (clearance - reached) / dt * normal;
        touched = true;
      }
    }
    contacts += touched;
  }
  return contacts;
}

template <int Dim>
bool TimeStepDfsph<Dim>::move(double t, double dt, DfsphStepStats& stats) {
  stats.wall_contacts = keep_off_walls(t, dt);
  advance_positions(world_, now_->fluid(), density_, settings_.xsph, dt);
  const StepEnd end = end_of_step(world_, t + dt);
  stats.finite = end.finite;
  stats.max_speed = end.max_speed;
  stats.penetrations = end.penetrations;
  if (!end.finite) return false;
  const Points<Dim>& x = world_.fluid.position;
  next_->update(world_, x, t + dt);
  next_->density(world_, x, next_density_);
  density_error(next_density_, world_.rest_density, stats.max_density_error,
                stats.mean_density_error);
  return true;
}

template <int Dim>
void TimeStepDfsph<Dim>::move_and_check(double t, double dt, DfsphStepStats& stats) {
  // The solve predicts rho* to first order in h; the step checks the density of the positions
  // it reaches. Where their mean compression is above the tolerance, the difference to the
  // prediction becomes an offset of the residual and the solve continues from x^n (a defect
  // correction, one neighbour search per round). A round that leaves the mean compression
  // higher than before (steps too large for the linearisation) is undone and ends the step.
  const Points<Dim> start = world_.fluid.position;
  const double rho0 = world_.rest_density, tolerance = settings_.max_density_error;
  const int n = world_.fluid.size();
  if (!move(t, dt, stats)) return;
  while (stats.mean_density_error > tolerance &&
         stats.pressure_iterations < settings_.max_iterations) {
    const DfsphStepStats before = stats;
    const Points<Dim> velocity = world_.fluid.velocity, reached = world_.fluid.position;
    const std::vector<double> kappa = kappa_;
    std::vector<double> residual;
    residuals(Solve::density, dt, residual);
    for (int i = 0; i < n; ++i) density_offset_[i] += next_density_[i] / rho0 - 1.0 - residual[i];
    world_.fluid.position = start;
    stats.pressure_iterations += iterate(Solve::density, dt, kappa_, tolerance, 1,
                                         settings_.max_iterations - stats.pressure_iterations,
                                         stats.predicted_density_error, stats.pressure_cap_hit);
    ++stats.density_corrections;
    if (move(t, dt, stats) && stats.mean_density_error < before.mean_density_error) continue;
    world_.fluid.velocity = velocity;
    world_.fluid.position = reached;
    kappa_ = kappa;
    const int iterations = stats.pressure_iterations, corrections = stats.density_corrections;
    next_->update(world_, reached, t + dt);
    next_->density(world_, reached, next_density_);
    stats = before;
    stats.pressure_iterations = iterations;
    stats.density_corrections = corrections;
    break;
  }
  stats.pressure_cap_hit = stats.mean_density_error > tolerance;
  // The next step starts from these positions: keep their lists and densities.
  std::swap(now_, next_);
  density_.swap(next_density_);
  prepared_position_ = world_.fluid.position;
  prepared_ = true;
}

template <int Dim>
void TimeStepDfsph<Dim>::evaluate(std::vector<double>& density, std::vector<double>& pressure,
                                  std::vector<double>* particle_pressure) {
  follow_reordering();
  const Points<Dim>& x = world_.fluid.position;
  if (!(prepared_ && prepared_position_.cols() == x.cols() && prepared_position_ == x)) {
    now_->update(world_, x, time_);
    now_->density(world_, x, density_);
    prepared_position_ = x;
    prepared_ = true;
  }
  density = density_;
  // The mean stiffness since the last call (both solves: each applies a pressure impulse).
  const int n = static_cast<int>(density.size());
  const double span = impulse_time_ > 0 ? impulse_time_ : 1.0, rho0 = world_.rest_density;
  std::vector<double> own(n);
  for (int i = 0; i < n; ++i) own[i] = density[i] * density[i] * (impulse_[i] / span) / rho0;
  std::fill(impulse_.begin(), impulse_.end(), 0.0);
  impulse_time_ = 0;
  // Written: the kernel average of that per-particle value over the fluid around it. The
  // per-particle stiffness carries modes the pressure force does not see (a still tank's
  // particles rest while its floor rows swing +-10 % from particle to particle around
  // rho0 g (H - y)); the average removes them (docs/solver.md). Wall samples with their
  // extrapolated stiffness left out: measured slightly worse (1.9 % against 1.8 %).
  kernel_average(world_.kernel, x, now_->fluid(), own, pressure);
  if (particle_pressure) *particle_pressure = std::move(own);
}

namespace {
std::vector<double> flat(const Eigen::MatrixXd& m) { return {m.data(), m.data() + m.size()}; }
}  // namespace

template <int Dim>
nlohmann::json TimeStepDfsph<Dim>::save_state() const {
  nlohmann::json state;
  state["ids"] = ids_;
  state["kappa_divergence"] = kappa_divergence_;
  state["pressure_warm"] = pressure_warm_;
  state["impulse"] = impulse_;
  state["impulse_time"] = impulse_time_;
  state["acceleration"] = flat(acceleration_);
  state["last_dt"] = last_dt_;
  state["time"] = time_;
  // JSON has no infinity: -1 is "no limit".
  state["step_limit"] = std::isfinite(step_limit_) ? step_limit_ : -1.0;
  return state;
}

template <int Dim>
void TimeStepDfsph<Dim>::load_state(const nlohmann::json& state) {
  ids_ = state.at("ids").get<std::vector<int>>();
  kappa_divergence_ = state.at("kappa_divergence").get<std::vector<double>>();
  pressure_warm_ = state.at("pressure_warm").get<std::vector<double>>();
  impulse_ = state.at("impulse").get<std::vector<double>>();
  impulse_time_ = state.at("impulse_time").get<double>();
  const std::vector<double> a = state.at("acceleration").get<std::vector<double>>();
  acceleration_ = Eigen::Map<const Points<Dim>>(a.data(), Dim, static_cast<int>(a.size()) / Dim);
  last_dt_ = state.at("last_dt").get<double>();
  time_ = state.at("time").get<double>();
  const double limit = state.at("step_limit").get<double>();
  step_limit_ = limit >= 0 ? limit : std::numeric_limits<double>::infinity();
  kappa_.assign(ids_.size(), 0.0);
  prepared_ = false;
}

template class TimeStepDfsph<2>;
template class TimeStepDfsph<3>;

}  // namespace ipsph
