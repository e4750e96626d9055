// The IP solver (docs/design.md §1-2): one implicit Euler step = one minimization of the
// incremental potential by projected Newton. Glue between energy/ (the potential) and optim/
// (the minimizer), which know nothing of each other.
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "app/solver.hpp"
#include "energy/incremental_potential.hpp"
#include "energy/viscosity_energy.hpp"
#include "optim/lbfgs_nlopt.hpp"
#include "optim/projected_newton.hpp"
#include "sph/wcsph.hpp"

namespace ipsph {

namespace {

template <int Dim>
Eigen::Map<const Points<Dim>> as_points(const Eigen::VectorXd& x) {
  return Eigen::Map<const Points<Dim>>(x.data(), Dim, x.size() / Dim);
}

/// The incremental potential seen as an optim::Problem.
template <int Dim>
class PotentialProblem : public Problem {
 public:
  PotentialProblem(IncrementalPotential<Dim>& potential, double density_tolerance)
      : potential_(potential), density_tolerance_(density_tolerance) {}

  double value(const Eigen::VectorXd& x) override { return potential_.value(as_points<Dim>(x)); }
  void gradient(const Eigen::VectorXd& x, Eigen::VectorXd& g) override {
    potential_.gradient(as_points<Dim>(x), g);
  }
  void hessian(const Eigen::VectorXd& x, StructuredHessian& h) override {
    potential_.hessian(as_points<Dim>(x), parts_);
    const int n = static_cast<int>(parts_.blocks.size());
    h.block_size = Dim;
    h.blocks.resize(Dim, Dim * n);
    for (int i = 0; i < n; ++i) h.blocks.template middleCols<Dim>(Dim * i) = parts_.blocks[i];
    h.rows.swap(parts_.rows);
    h.weights.swap(parts_.weights);
    row_particle_ = parts_.row_particle;
    linearization_density_ = potential_.state_at(as_points<Dim>(x)).density;
    if (!parts_.extra.empty()) {
      h.extra.resize(Dim * n, Dim * n);
      h.extra.setFromTriplets(parts_.extra.begin(), parts_.extra.end());
    } else {
      h.extra.resize(0, 0);
    }
  }
  double max_step(const Eigen::VectorXd& x, const Eigen::VectorXd& p) override {
    return potential_.max_step(as_points<Dim>(x), as_points<Dim>(p));
  }
  bool accept_stop(const Eigen::VectorXd& x, const Eigen::VectorXd& p) override {
    if (!(density_tolerance_ > 0)) return true;
    return potential_.max_density_change(as_points<Dim>(x), as_points<Dim>(p)) <= density_tolerance_;
  }
  const std::vector<int>& row_particle() const { return row_particle_; }
  /// Densities at the point of the last Hessian (where the last multipliers belong).
  const std::vector<double>& linearization_density() const { return linearization_density_; }

 private:
  IncrementalPotential<Dim>& potential_;
  double density_tolerance_;
  HessianParts<Dim> parts_;
  std::vector<int> row_particle_;
  std::vector<double> linearization_density_;
};

HessianMode hessian_mode(IpHessianModel model) {
  switch (model) {
    case IpHessianModel::gauss_newton: return HessianMode::gauss_newton;
    case IpHessianModel::projected: return HessianMode::projected;
    case IpHessianModel::lumped: return HessianMode::lumped;
  }
  throw std::invalid_argument("unknown hessian model");
}

PotentialSettings potential_settings(const Scene& scene) {
  PotentialSettings p;
  p.bulk.bulk_modulus = scene.fluid.bulk_modulus;
  p.bulk.compression_only = scene.ip.compression_only;
  p.bulk.active_margin = scene.ip.active_margin;
  p.bulk.boundary_energy = scene.ip.boundary_energy;
  p.hessian_mode = hessian_mode(scene.ip.hessian);
  p.barrier_distance = scene.ip.barrier_distance;
  p.barrier_stiffness = scene.ip.barrier_stiffness;
  p.monotone_active_set = scene.ip.monotone_active_set;
  p.neighbor_skin = scene.ip.neighbor_skin;
  return p;
}

}  // namespace

template <int Dim>
class IpSolver : public Solver<Dim> {
 public:
  IpSolver(World<Dim>& world, const Scene& scene, double dt)
      : world_(world),
        settings_(scene.ip),
        dt_(dt > 0 ? dt : scene.ip.dt),
        potential_(world, potential_settings(scene)),
        newton_(NewtonSettings{}, make_newton_step_solver(linear_name(scene))),
        problem_(potential_, scene.ip.density_tolerance) {
    newton_.settings().max_iterations = settings_.max_iterations;
    // Characteristic speed: the fastest initial particle or the free-fall speed over the
    // fluid's height, whichever is larger (the velocity bound scales with it, docs/design.md §2a).
    const Points<Dim>& x = world.fluid.position;
    const double height = x.row(world.has_gravity() ? 1 : 0).maxCoeff() - x.row(world.has_gravity() ? 1 : 0).minCoeff() + world.spacing;
    const double v0 = world.fluid.velocity.cols() ? world.fluid.velocity.colwise().norm().maxCoeff() : 0.0;
    characteristic_speed_ = std::max(v0, std::sqrt(2.0 * world.gravity.norm() * height));
    if (!(characteristic_speed_ > 0)) characteristic_speed_ = world.spacing / dt_;
    pressure_.assign(world.fluid.size(), 0.0);
    const double viscosity = scene.fluid.viscosity + scene.ip.numerical_viscosity;
    if (viscosity > 0) viscosity_ = std::make_unique<ViscosityEnergy<Dim>>(viscosity);
  }

  static std::string linear_name(const Scene& scene) {
    // The Schur path needs the Gauss-Newton structure; the projected model has pair blocks.
    return scene.ip.hessian == IpHessianModel::projected ? to_string(IpLinearSolve::full)
                                                          : to_string(scene.ip.linear);
  }

  std::string name() const override { return "ip"; }

  double preferred_dt(double) override {
    double dt = dt_;
    if (settings_.max_displacement > 0) {
      const double v_max = world_.fluid.velocity.cols() ? world_.fluid.velocity.colwise().norm().maxCoeff() : 0.0;
      if (v_max > 0) dt = std::min(dt, settings_.max_displacement * world_.support_radius() / v_max);
    }
    return dt;
  }

  StepResult step(double t, double dt) override {
    FluidParticles<Dim>& fluid = world_.fluid;
    const Points<Dim> x_old = fluid.position;
    Points<Dim> velocity = fluid.velocity;
    if (viscosity_) {
      const auto start = std::chrono::steady_clock::now();
      viscosity_iterations_ += viscosity_->implicit_update(potential_.state_at(x_old), dt, velocity);
      viscosity_s_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }
    potential_.begin_step(x_old, velocity, dt, t + dt);
    const double speed_scale = std::max(dt * world_.gravity.norm(), characteristic_speed_);
    newton_.settings().step_tolerance = settings_.velocity_tolerance * speed_scale * dt;

    // Start from the feasible point nearest the prediction along x^n -> x_tilde.
    const Points<Dim> toward = (settings_.start_point == IpStartPoint::inertial
                                    ? Points<Dim>(x_old + dt * velocity)
                                    : potential_.prediction()) - x_old;
    const double alpha = std::min(1.0, 0.9 * potential_.max_step(x_old, toward));
    Eigen::VectorXd x = Eigen::Map<const Eigen::VectorXd>(x_old.data(), x_old.size());
    x += alpha * Eigen::Map<const Eigen::VectorXd>(toward.data(), toward.size());

    StepResult r;
    NewtonReport report;
    try {
      if (settings_.minimizer == IpMinimizer::lbfgs) {
        // The comparison minimizer: same E and grad E, no Hessian (docs/design.md §2).
        LbfgsSettings lbfgs;
        lbfgs.step_tolerance = newton_.settings().step_tolerance;
        const LbfgsReport l = minimize_lbfgs(problem_, x, lbfgs);
        report.iterations = l.evaluations;
        report.converged = l.converged;
        report.final_energy = l.final_energy;
        if (!l.converged) {
          r.failed = true;
          r.message = "L-BFGS (NLopt) stopped with '" + l.result + "' at t = " + std::to_string(t);
        }
      } else {
        report = newton_.minimize(problem_, x);
      }
    } catch (const std::exception& e) {
      r.failed = true;
      r.finite = fluid.position.allFinite();
      r.message = std::string("Newton solve failed at t = ") + std::to_string(t) + ": " + e.what();
      return r;
    }
    fluid.position = as_points<Dim>(x);
    fluid.velocity = (fluid.position - x_old) / dt;

    // Statistics.
    iterations_total_ += report.iterations;
    iterations_max_ = std::max(iterations_max_, report.iterations);
    backtracks_ += report.backtracks;
    energy_increase_events_ += report.energy_increase_events;
    line_search_failures_ += report.line_search_failures;
    if (report.hit_cap) ++cap_hits_;
    hessian_s_ += report.hessian_s;
    line_search_s_ += report.line_search_s;
    factorization_s_ += report.linear.factorization_s;
    solve_s_ += report.linear.solve_s;
    analyses_ += report.linear.analyses;
    analysis_s_ += report.linear.analysis_s;
    ++steps_;
    min_distance_ = std::min(min_distance_, potential_.min_boundary_distance(fluid.position));

    const ParticleState<Dim>& state = potential_.state_at(fluid.position);
    density_error(state.density, world_.rest_density, r.max_density_error, r.mean_density_error);
    // Pressure: from the last Newton multipliers where they exist (docs/design.md §2b),
    //   p_i = kappa max(1 - J_i, 0) - lambda_i / (h^2 V0)  at the last linearization point,
    // else kappa (1 - J_i) from the density.
    const double h2v = dt * dt * world_.fluid.rest_volume;
    for (int i = 0; i < fluid.size(); ++i)
      pressure_[i] = potential_.bulk().pressure(state.density[i], world_.rest_density);
    multiplier_pressure_ = report.multipliers.size() > 0;
    if (multiplier_pressure_) {
      const auto& rows = problem_.row_particle();
      const auto& rho = problem_.linearization_density();
      for (size_t k = 0; k < rows.size() && k < static_cast<size_t>(report.multipliers.size()); ++k) {
        const int i = rows[k];
        if (i < 0) continue;  // a boundary sample's row
        pressure_[i] = potential_.bulk().pressure(rho[i], world_.rest_density) - report.multipliers[k] / h2v;
      }
    }
    r.finite = r.finite && fluid.position.allFinite() && fluid.velocity.allFinite();
    r.max_speed = r.finite ? fluid.velocity.colwise().norm().maxCoeff() : 0.0;
    r.penetrations = count_penetrations(world_, fluid.position, t + dt);
    r.extra = {static_cast<double>(report.iterations), report.final_step_norm / dt,
               static_cast<double>(report.backtracks), report.hit_cap ? 1.0 : 0.0,
               r.max_speed * dt / world_.support_radius()};
    if (r.failed) {
      // the minimizer's message stands
    } else if (!r.finite) {
      r.failed = true;
      r.message = "non-finite particle state";
    } else if (report.hit_cap && settings_.on_max_iterations == OnIterationCap::fail) {
      r.failed = true;
      r.message = "Newton hit the iteration cap (" + std::to_string(settings_.max_iterations) +
                  ") at t = " + std::to_string(t);
    }
    return r;
  }

  void fields(std::vector<double>& density, std::vector<double>& pressure) override {
    const ParticleState<Dim>& state = potential_.state_at(world_.fluid.position);
    density = state.density;
    if (steps_ == 0) {
      pressure.resize(density.size());
      for (size_t i = 0; i < density.size(); ++i)
        pressure[i] = potential_.bulk().pressure(density[i], world_.rest_density);
    } else {
      pressure = pressure_;
    }
  }

  std::vector<std::string> extra_columns() const override {
    return {"newton_iterations", "final_step_velocity", "line_search_backtracks", "iteration_cap_hit", "cfl"};
  }

  void add_summary(nlohmann::json& summary) const override {
    std::vector<std::string> terms = potential_.term_names();
    if (viscosity_) terms.push_back(viscosity_->name());
    summary["energy_terms"] = terms;
    if (viscosity_) {
      summary["viscosity"] = {{"kinematic_viscosity", viscosity_->viscosity()},
                              {"cg_iterations_total", viscosity_iterations_},
                              {"seconds", viscosity_s_}};
    }
    summary["newton_iterations_total"] = iterations_total_;
    summary["newton_iterations_max"] = iterations_max_;
    summary["newton_iterations_mean"] = steps_ ? static_cast<double>(iterations_total_) / steps_ : 0.0;
    summary["line_search_backtracks"] = backtracks_;
    summary["line_search_failures"] = line_search_failures_;
    summary["energy_increase_events"] = energy_increase_events_;
    summary["iteration_cap_hits"] = cap_hits_;
    summary["min_boundary_distance"] = std::isfinite(min_distance_) ? nlohmann::json(min_distance_) : nlohmann::json(nullptr);
    summary["symbolic_analyses"] = analyses_;
    summary["neighbor_rebuilds"] = potential_.neighbor_rebuilds();
    summary["pressure_source"] = multiplier_pressure_ ? "newton_multipliers" : "density";
    summary["timing"] = {{"neighbors_s", potential_.neighbor_seconds()},
                         {"assembly_s", potential_.assembly_seconds()},
                         {"hessian_and_gradient_s", hessian_s_},
                         {"factorization_s", factorization_s_},
                         {"symbolic_analysis_s", analysis_s_},
                         {"solve_s", solve_s_},
                         {"line_search_s", line_search_s_}};
    summary["ip"] = {{"dt", dt_},
                     {"hessian", to_string(settings_.hessian)},
                     {"linear", newton_.linear_solver().name()},
                     {"minimizer", to_string(settings_.minimizer)},
                     {"compression_only", settings_.compression_only},
                     {"velocity_tolerance", settings_.velocity_tolerance},
                     {"characteristic_speed", characteristic_speed_},
                     {"density_tolerance", settings_.density_tolerance},
                     {"max_iterations", settings_.max_iterations},
                     {"barrier_distance", potential_.barrier_distance()}};
  }

 private:
  World<Dim>& world_;
  IpSettings settings_;
  double dt_;
  IncrementalPotential<Dim> potential_;
  ProjectedNewton newton_;
  PotentialProblem<Dim> problem_;
  std::unique_ptr<ViscosityEnergy<Dim>> viscosity_;
  long viscosity_iterations_ = 0;
  double viscosity_s_ = 0;
  double characteristic_speed_ = 1;
  std::vector<double> pressure_;
  bool multiplier_pressure_ = false;
  long iterations_total_ = 0, backtracks_ = 0, steps_ = 0;
  int iterations_max_ = 0, energy_increase_events_ = 0, line_search_failures_ = 0, cap_hits_ = 0;
  int analyses_ = 0;
  double hessian_s_ = 0, line_search_s_ = 0, factorization_s_ = 0, solve_s_ = 0, analysis_s_ = 0;
  double min_distance_ = std::numeric_limits<double>::infinity();
};

template <int Dim>
std::unique_ptr<Solver<Dim>> make_ip_solver(World<Dim>& world, const Scene& scene, double dt) {
  return std::make_unique<IpSolver<Dim>>(world, scene, dt);
}

template std::unique_ptr<Solver<2>> make_ip_solver(World<2>&, const Scene&, double);
template std::unique_ptr<Solver<3>> make_ip_solver(World<3>&, const Scene&, double);

}  // namespace ipsph
