#include "energy/incremental_potential.hpp"

namespace ipsph {

namespace {
double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}
}  // namespace

template <int Dim>
IncrementalPotential<Dim>::IncrementalPotential(const World<Dim>& world,
                                                const PotentialSettings& settings)
    : world_(world),
      settings_(settings),
      inertia_(world.fluid.mass),
      state_(world),
      probe_(world) {
  if (world.has_gravity()) gravity_ = std::make_unique<GravityEnergy<Dim>>(world.fluid.mass, world.gravity);
  bulk_ = std::make_unique<BulkEnergy<Dim>>(settings.bulk);
  if (settings.monotone_active_set) bulk_->set_sticky_rows(&sticky_rows_);
  state_.set_skin(settings.neighbor_skin * world.support_radius());
  probe_.set_skin(settings.neighbor_skin * world.support_radius());
  barrier_distance_ = settings.barrier_distance > 0 ? settings.barrier_distance : 0.5 * world.spacing;
  for (const Collider<Dim>& c : world.colliders)
    barriers_.push_back(std::make_unique<BarrierEnergy<Dim>>(c, barrier_distance_, settings.barrier_stiffness));
}

template <int Dim>
std::vector<std::string> IncrementalPotential<Dim>::term_names() const {
  std::vector<std::string> names = {inertia_.name()};
  if (gravity_) names.push_back(gravity_->name());
  names.push_back(bulk_->name());
  for (const auto& b : barriers_) names.push_back(b->name());
  return names;
}

template <int Dim>
void IncrementalPotential<Dim>::begin_step(const Points<Dim>& position, const Points<Dim>& velocity,
                                           double dt, double time_next) {
  dt_ = dt;
  inertia_.set_target(position + dt * velocity);
  prediction_ = inertia_.target();
  if (gravity_) prediction_.colwise() += dt * dt * world_.gravity;
  // kappa_b = m / h^2 makes h^2 kappa_b b(d) = m b(d): the barrier scales like inertia.
  for (auto& b : barriers_)
    b->set_stiffness(settings_.barrier_stiffness > 0 ? settings_.barrier_stiffness
                                                     : world_.fluid.mass / (dt * dt));
  sticky_rows_.assign(position.cols(), 0);
  state_.time = probe_.time = time_next;
  state_.valid = probe_.valid = false;
}

template <int Dim>
const ParticleState<Dim>& IncrementalPotential<Dim>::state_at(const Points<Dim>& x) {
  if (!state_.valid || state_.position.cols() != x.cols() || state_.position != x) state_.update(x);
  return state_;
}

template <int Dim>
double IncrementalPotential<Dim>::value(const Points<Dim>& x) {
  // Feasibility first: no neighbour search for a point the barrier rejects.
  for (const auto& b : barriers_)
    for (int i = 0; i < x.cols(); ++i)
      if (b->collider().distance(x.col(i), state_.time) <= 0) return std::numeric_limits<double>::infinity();
  const ParticleState<Dim>& s = state_at(x);
  const double h2 = dt_ * dt_;
  double e = inertia_.value(s);
  if (gravity_) e += h2 * gravity_->value(s);
  e += h2 * bulk_->value(s);
  for (const auto& b : barriers_) e += h2 * b->value(s);
  return e;
}

template <int Dim>
void IncrementalPotential<Dim>::gradient(const Points<Dim>& x, Eigen::VectorXd& gradient) {
  const ParticleState<Dim>& s = state_at(x);
  const auto start = std::chrono::steady_clock::now();
  const double h2 = dt_ * dt_;
  gradient.setZero(Dim * x.cols());
  Eigen::VectorXd part = Eigen::VectorXd::Zero(gradient.size());
  inertia_.add_gradient(s, gradient);
  if (gravity_) gravity_->add_gradient(s, part);
  bulk_->add_gradient(s, part);
  for (const auto& b : barriers_) b->add_gradient(s, part);
  gradient += h2 * part;
  assembly_seconds_ += seconds_since(start);
}

template <int Dim>
void IncrementalPotential<Dim>::hessian(const Points<Dim>& x, HessianParts<Dim>& parts) {
  const ParticleState<Dim>& s = state_at(x);
  const auto start = std::chrono::steady_clock::now();
  const double h2 = dt_ * dt_;
  parts.reset(s.size());
  inertia_.add_hessian(s, 1.0, settings_.hessian_mode, parts);
  bulk_->add_hessian(s, h2, settings_.hessian_mode, parts);
  for (const auto& b : barriers_) b->add_hessian(s, h2, settings_.hessian_mode, parts);
  if (settings_.monotone_active_set)
    for (int i : parts.row_particle)
      if (i >= 0) sticky_rows_[i] = 1;  // sample rows (negative) are not sticky
  assembly_seconds_ += seconds_since(start);
}

template <int Dim>
double IncrementalPotential<Dim>::max_step(const Points<Dim>& x, const Points<Dim>& p) {
  double alpha = std::numeric_limits<double>::infinity();
  if (barriers_.empty()) return alpha;
  const ParticleState<Dim>& s = state_at(x);
  for (const auto& b : barriers_) alpha = std::min(alpha, b->max_step(s, p));
  return alpha;
}

template <int Dim>
double IncrementalPotential<Dim>::max_density_change(const Points<Dim>& x, const Points<Dim>& p) {
  const std::vector<double> before = state_at(x).density;
  probe_.update(x + p);
  double change = 0;
  for (size_t i = 0; i < before.size(); ++i)
    change = std::max(change, std::abs(probe_.density[i] - before[i]));
  return change / world_.rest_density;
}

template <int Dim>
double IncrementalPotential<Dim>::min_boundary_distance(const Points<Dim>& x) {
  double d = std::numeric_limits<double>::infinity();
  for (const auto& b : barriers_)
    for (int i = 0; i < x.cols(); ++i) d = std::min(d, b->collider().distance(x.col(i), state_.time));
  return d;
}

template class IncrementalPotential<2>;
template class IncrementalPotential<3>;

}  // namespace ipsph
