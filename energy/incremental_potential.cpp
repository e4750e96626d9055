#include "energy/incremental_potential.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

namespace ipsph {

namespace {
double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}
}  // namespace

template <int Dim>
template <class Term>
Term* IncrementalPotential<Dim>::add_term(std::unique_ptr<Term> term, bool step_squared) {
  Term* raw = term.get();
  terms_.push_back(WeightedTerm{std::move(term), step_squared});
  return raw;
}

template <int Dim>
IncrementalPotential<Dim>::IncrementalPotential(const World<Dim>& world,
                                                const PotentialSettings& settings)
    : world_(world), settings_(settings), state_(world), probe_(world), near_(world) {
  const double mass = world.fluid.mass;
  add_term(std::make_unique<InertiaEnergy<Dim>>(mass), false);
  if (world.has_gravity()) add_term(std::make_unique<GravityEnergy<Dim>>(mass, world.gravity), true);
  BulkSettings bulk = settings.bulk;
  bulk.monotone_active_set = settings.monotone_active_set;
  if (settings.linearized_bulk) {
    add_term(std::make_unique<LinearizedBulkEnergy<Dim>>(world, bulk), true);
    standalone_bulk_ = std::make_unique<BulkEnergy<Dim>>(bulk);
    bulk_ = standalone_bulk_.get();
  } else {
    bulk_ = add_term(std::make_unique<BulkEnergy<Dim>>(bulk), true);
  }
  barrier_distance_ = settings.barrier_distance > 0 ? settings.barrier_distance : 0.5 * world.spacing;
  for (const Collider<Dim>& c : world.colliders)
    barriers_.push_back(add_term(
        std::make_unique<BarrierEnergy<Dim>>(c, barrier_distance_, settings.barrier_stiffness, mass), true));
  state_.set_skin(settings.neighbor_skin * world.support_radius());
  probe_.set_skin(settings.neighbor_skin * world.support_radius());
  if (settings.neighbor_skin == 0 && settings.search_skin > 0) {
    auto candidates = std::make_shared<NeighborCandidates<Dim>>();
    state_.share_candidates(candidates, settings.search_skin * world.support_radius());
    probe_.share_candidates(candidates, settings.search_skin * world.support_radius());
  }
}

template <int Dim>
std::vector<std::string> IncrementalPotential<Dim>::term_names() const {
  std::vector<std::string> names;
  for (const WeightedTerm& t : terms_) names.push_back(t.term->name());
  return names;
}

template <int Dim>
void IncrementalPotential<Dim>::begin_step(const Points<Dim>& position, const Points<Dim>& velocity,
                                           double dt, double time_next) {
  dt_ = dt;
  const StepStart<Dim> step{position, velocity, dt, time_next};
  for (WeightedTerm& t : terms_) t.term->begin_step(step);
  prediction_ = position + dt * velocity;
  if (world_.has_gravity()) prediction_.colwise() += dt * dt * world_.gravity;
  // The states depend on the time only through moving colliders: with fixed ones the state
  // at x^n (built for the viscosity solve) stays valid for the new step.
  if (world_.has_moving_colliders()) state_.valid = probe_.valid = false;
  state_.time = probe_.time = time_next;
}

template <int Dim>
void IncrementalPotential<Dim>::rewind_to(double time) {
  if (world_.has_moving_colliders()) state_.valid = probe_.valid = false;
  state_.time = probe_.time = time;
}

template <int Dim>
const ParticleState<Dim>& IncrementalPotential<Dim>::state_at(const Points<Dim>& x) {
  auto at = [&](const ParticleState<Dim>& s) {
    return s.valid && s.position.cols() == x.cols() && s.position == x;
  };
  if (at(state_)) return state_;
  // The stop test's probe at x + p is where a full Newton step lands: take it over.
  if (at(probe_)) {
    std::swap(state_, probe_);
    return state_;
  }
  state_.update(x);
  return state_;
}

template <int Dim>
double IncrementalPotential<Dim>::sum_of_values(const Points<Dim>& x, bool potential_only) {
  // Feasibility first: no neighbour search for a point a barrier rejects.
  if (!feasible(x)) return std::numeric_limits<double>::infinity();
  return sum_of_values(state_at(x), potential_only);
}

template <int Dim>
bool IncrementalPotential<Dim>::feasible(const Points<Dim>& x) const {
  for (const WeightedTerm& t : terms_)
    if (!t.term->feasible(x, state_.time)) return false;
  return true;
}

template <int Dim>
double IncrementalPotential<Dim>::sum_of_values(const ParticleState<Dim>& s,
                                                bool potential_only) const {
  double sum = 0;
  for (const WeightedTerm& t : terms_) {
    if (potential_only && !t.step_squared) continue;
    sum += (potential_only ? 1.0 : weight(t)) * t.term->value(s);
  }
  return sum;
}

template <int Dim>
double IncrementalPotential<Dim>::value_near(const Points<Dim>& x) {
  // Lists of a point farther than a hundredth of the support are not "within a hair".
  const double hair = 0.01 * world_.support_radius();
  if (!state_.valid || state_.position.cols() != x.cols() ||
      (x - state_.position).colwise().squaredNorm().maxCoeff() > hair * hair)
    return value(x);
  if (!feasible(x)) return std::numeric_limits<double>::infinity();
  near_ = state_;
  near_.update_keeping_lists(x);
  return sum_of_values(near_, false);
}

template <int Dim>
double IncrementalPotential<Dim>::value(const Points<Dim>& x) {
  return sum_of_values(x, false);
}

template <int Dim>
double IncrementalPotential<Dim>::potential_energy(const Points<Dim>& x) {
  return sum_of_values(x, true);
}

template <int Dim>
void IncrementalPotential<Dim>::gradient(const Points<Dim>& x, Eigen::VectorXd& gradient) {
  gradient_at(state_at(x), nullptr, gradient);
}

template <int Dim>
void IncrementalPotential<Dim>::gradient_and_hessian(const Points<Dim>& x, Eigen::VectorXd& gradient,
                                                     StructuredHessian& hessian) {
  const ParticleState<Dim>& s = state_at(x);
  hessian_at(s, hessian);
  gradient_at(s, &hessian, gradient);
}

template <int Dim>
void IncrementalPotential<Dim>::gradient_at(const ParticleState<Dim>& s, const StructuredHessian* hessian,
                                            Eigen::VectorXd& gradient) {
  const auto start = std::chrono::steady_clock::now();
  // Terms of equal weight are summed first and scaled once (consecutive in the list).
  gradient.setZero(Dim * s.size());
  for (size_t k = 0; k < terms_.size();) {
    const double w = weight(terms_[k]);
    weighted_gradient_.setZero(gradient.size());
    for (; k < terms_.size() && weight(terms_[k]) == w; ++k) {
      const bool from_rows = hessian && terms_[k].term.get() == static_cast<EnergyTerm<Dim>*>(bulk_) &&
                             bulk_->add_gradient_from_rows(s, *hessian, weighted_gradient_);
      if (!from_rows) terms_[k].term->add_gradient(s, weighted_gradient_);
    }
    gradient += w * weighted_gradient_;
  }
  assembly_seconds_ += seconds_since(start);
}

template <int Dim>
void IncrementalPotential<Dim>::hessian(const Points<Dim>& x, StructuredHessian& hessian) {
  hessian_at(state_at(x), hessian);
}

template <int Dim>
void IncrementalPotential<Dim>::hessian_at(const ParticleState<Dim>& s, StructuredHessian& hessian) {
  const auto start = std::chrono::steady_clock::now();
  hessian.reset(Dim, s.size());
  for (WeightedTerm& t : terms_) t.term->add_hessian(s, weight(t), settings_.hessian_mode, hessian);
  assembly_seconds_ += seconds_since(start);
}

template <int Dim>
double IncrementalPotential<Dim>::max_step(const Points<Dim>& x, const Points<Dim>& p) {
  double alpha = std::numeric_limits<double>::infinity();
  for (const WeightedTerm& t : terms_) alpha = std::min(alpha, t.term->max_step(x, p, state_.time));
  return alpha;
}

template <int Dim>
double IncrementalPotential<Dim>::max_density_change(const Points<Dim>& x, const Points<Dim>& p) {
  const std::vector<double> before = state_at(x).density;
  probe_.update(x + p);
  double change = 0;
  // A compression-only bulk energy has nothing below rho0: there only the compressed part
  // max(rho - rho0, 0) counts, the quantity the energy and the reported compression see. Only
  // with the Gauss-Newton model: the lumped and projected models put the (projected) pair
  // curvature of compressed neighbours on free particles, more than E has, so a free
  // particle's small model step does not mean it has arrived, and its density change is what
  // says so.
  const bool compressed_part =
      bulk_->settings().compression_only && settings_.hessian_mode == HessianMode::gauss_newton;
  const double rho_floor =
      compressed_part ? world_.rest_density : -std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < before.size(); ++i) {
    const double after = std::max(probe_.density[i], rho_floor);
    change = std::max(change, std::abs(after - std::max(before[i], rho_floor)));
  }
  return change / world_.rest_density;
}

template <int Dim>
double IncrementalPotential<Dim>::min_boundary_distance(const Points<Dim>& x) {
  double d = std::numeric_limits<double>::infinity();
  for (const BarrierEnergy<Dim>* b : barriers_) d = std::min(d, b->min_distance(x, state_.time));
  return d;
}

template class IncrementalPotential<2>;
template class IncrementalPotential<3>;

}  // namespace ipsph
