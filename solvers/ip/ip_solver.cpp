// The IP solver: glue between energy/ (the potential) and optim/ (the minimizer), which know
// nothing of each other, plus the split viscosity solve and the step's statistics.
#include "solvers/ip/ip_solver.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <stdexcept>

#include "energy/viscosity_energy.hpp"
#include "optim/lbfgs_nlopt.hpp"
#include "optim/pcg_step.hpp"
#include "optim/projected_newton.hpp"
#include "optim/stopwatch.hpp"
#include "solvers/ip/energy_check.hpp"
#include "solvers/ip/ip_stats.hpp"
#include "solvers/ip/potential_problem.hpp"
#include "solvers/ip/step_halves.hpp"
#include "sph/density.hpp"

namespace ipsph {

namespace {


HessianMode hessian_mode(IpHessianModel model) {
  switch (model) {
    case IpHessianModel::gauss_newton: return HessianMode::gauss_newton;
    case IpHessianModel::projected: return HessianMode::projected;
    case IpHessianModel::lumped: return HessianMode::lumped;
  }
  throw std::invalid_argument("unknown hessian model");
}

/// Fluid particles from which `linear = "auto"` takes the iterative path: the measured crossover
/// of schur and pcg on the dam-break scaling states, one thread (docs/performance.md, "Iterative
/// path"). In 2D, since CG starts at the pressure, pcg is level with schur over 10-step runs at
/// 9 870 and 11 858 particles, and takes 0.67-0.89 of its time at 14 878 and 0.6 at 20 000. In
/// 3D, with the sparser preconditioner below (2 steps, one thread): schur wins at 5 488
/// particles (0.79-0.86 s against 0.97 s), the two are level at 9 826 (2.67-2.69 s against
/// 2.75-2.92 s), and pcg takes 0.68 of schur's time at 13 718 and 0.53 at 18 522.
constexpr long pcg_crossover_particles_2d = 12000;
constexpr long pcg_crossover_particles_3d = 12000;

/// The Schur paths need the Gauss-Newton structure; the projected model has pair blocks.
std::string linear_name(const Scene& scene, long particles) {
  if (scene.ip.hessian == IpHessianModel::projected) return to_string(IpLinearSolve::full);
  if (scene.ip.linear != IpLinearSolve::automatic) return to_string(scene.ip.linear);
  const long crossover = scene.dimension == 2 ? pcg_crossover_particles_2d : pcg_crossover_particles_3d;
  return to_string(particles >= crossover ? IpLinearSolve::pcg : IpLinearSolve::schur);
}

/// The potential's settings; `linearized` selects the linearized bulk term, `linear` names the
/// linear path (the pcg path gets the row pattern's rows only, below).
PotentialSettings potential_settings(const Scene& scene, bool linearized, const std::string& linear) {
  PotentialSettings p;
  p.bulk.bulk_modulus = scene.fluid.bulk_modulus;
  p.bulk.compression_only = scene.ip.compression_only;
  p.bulk.active_margin = scene.ip.active_margin;
  p.bulk.model_row_weight = scene.ip.model_row_weight;
  p.bulk.monotone_row_weight = scene.ip.monotone_row_weight;
  p.bulk.boundary_energy = scene.ip.boundary_energy;
  // The pcg path keeps the pattern's rows without its pair skin: the rows are those
  // predict_activations switches on (weight 0 until then); the extra pairs serve CHOLMOD's
  // symbolic analysis, which the pcg path has not, and cost it 13 % of a 10-step run at 10^4
  // particles (docs/performance.md, "Rows switched on, on the pcg path").
  const bool pcg = linear == to_string(IpLinearSolve::pcg);
  p.bulk.pattern_skin = pcg ? 0.0 : scene.ip.pattern_skin;
  p.bulk.pattern_rows = pcg && scene.ip.predict_activations && scene.ip.pattern_skin > 0;
  p.bulk.pattern_margin = scene.ip.pattern_margin;
  p.hessian_mode = hessian_mode(scene.ip.hessian);
  p.barrier_distance = scene.ip.barrier_distance;
  p.barrier_stiffness = scene.ip.barrier_stiffness;
  p.monotone_active_set = scene.ip.monotone_active_set;
  p.neighbor_skin = scene.ip.neighbor_skin;
  p.search_skin = scene.ip.search_skin;
  p.linearized_bulk = linearized;
  return p;
}

/// Adds a pre-solve's work (the hybrid model's linearized Newton) into the step's report.
void add_presolve(NewtonReport& report, const NewtonReport& pre) {
  report.iterations += pre.iterations;
  report.backtracks += pre.backtracks;
  report.curvature_jumps += pre.curvature_jumps;
  report.reversal_steps += pre.reversal_steps;
  report.extrapolation_steps += pre.extrapolation_steps;
  report.line_search_failures += pre.line_search_failures;
  report.activated_directions += pre.activated_directions;
  report.activated_rows += pre.activated_rows;
  report.activation_fallbacks += pre.activation_fallbacks;
  report.hessian_s += pre.hessian_s;
  report.line_search_s += pre.line_search_s;
  report.linear.add(pre.linear);
}

/// The PCG step's tolerance (a residual in the volume ratio per row, a fraction of eps_rho) and
/// kept AMG hierarchy, and the Schur path's solves on an earlier factorization.
LinearSolveSettings linear_settings(const Scene& scene) {
  LinearSolveSettings settings;
  settings.pcg_row_tolerance = scene.ip.pcg_tolerance * scene.ip.density_tolerance;
  settings.pcg_preconditioner_drop = pcg_preconditioner_drop(scene.dimension);
  settings.reuse_factorization = scene.ip.reuse_factorization;
  settings.reuse_accuracy = scene.ip.reuse_accuracy;
  settings.reuse_preconditioner = scene.ip.reuse_preconditioner;
  return settings;
}

/// Characteristic speed of a scene: the fastest initial particle or the free-fall speed over
/// the fluid's height, whichever is larger (docs/design.md §2a: the velocity bound of the
/// stop rule scales with it).
template <int Dim>
double characteristic_speed(const World<Dim>& world, double dt) {
  const Points<Dim>& x = world.fluid.position;
  const int up = world.has_gravity() ? 1 : 0;
  const double height = x.row(up).maxCoeff() - x.row(up).minCoeff() + world.spacing;
  const double v0 = world.fluid.velocity.cols() ? world.fluid.velocity.colwise().norm().maxCoeff() : 0.0;
  const double speed = std::max(v0, std::sqrt(2.0 * world.gravity.norm() * height));
  return speed > 0 ? speed : world.spacing / dt;
}

template <int Dim>
class IpSolver : public Solver<Dim> {
 public:
  IpSolver(World<Dim>& world, const Scene& scene, double dt)
      : world_(world),
        settings_(scene.ip),
        dt_(dt > 0 ? dt : scene.ip.dt),
        potential_(world, potential_settings(scene, scene.ip.bulk_model == IpBulkModel::linearized,
                                             linear_name(scene, world.fluid.size()))),
        newton_(NewtonSettings{},
                make_newton_step_solver(linear_name(scene, world.fluid.size()), linear_settings(scene))),
        problem_(potential_, scene.ip.density_tolerance) {
    newton_.settings().max_iterations = settings_.max_iterations;
    newton_.settings().reversal_step = settings_.reversal_step;
    // Halving by default, but not the linearized model's steps: its cap hits come from the
    // model's own error at large steps, which halves do not remove (the real-water dam break at
    // 5 ms, lumped: 16 steps still at the cap at h/16, 131 its/step against 27; docs/solver.md).
    if (settings_.step_cuts < 0) settings_.step_cuts = settings_.bulk_model == IpBulkModel::linearized ? 0 : 4;
    // Only on the Gauss-Newton model: with the lumped one's pair blocks the directions do not
    // repeat at a steady ratio, and on the still tank (scenes/hydrostatic_2d.json) the rule
    // took 6.72 Newton iterations per step against 4.52 (docs/solver.md, "The extrapolation step").
    newton_.settings().extrapolation_step =
        settings_.extrapolation_step && settings_.hessian == IpHessianModel::gauss_newton;
    newton_.settings().predict_activations = settings_.predict_activations;
    problem_.set_activation_fraction(settings_.activation_threshold);
    if (settings_.trace_newton) {
      problem_.set_tracing(true);
      newton_.settings().on_iteration = [this](const NewtonIteration& it) {
        trace_.push_back({stats_.steps, step_time_, potential_.dt(), it, problem_.last_change()});
      };
    }
    if (settings_.bulk_model == IpBulkModel::hybrid) {
      linearized_ = std::make_unique<IncrementalPotential<Dim>>(
          world, potential_settings(scene, true, linear_name(scene, world.fluid.size())));
      linearized_problem_ = std::make_unique<PotentialProblem<Dim>>(*linearized_, 0.0);
    }
    characteristic_speed_ = characteristic_speed(world, dt_);
    pressure_.assign(world.fluid.size(), 0.0);
    const double viscosity = scene.fluid.viscosity + scene.ip.numerical_viscosity;
    if (viscosity > 0) viscosity_ = std::make_unique<ViscosityEnergy<Dim>>(viscosity);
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
    ++stats_.steps;
    StepResult r = step_or_halves(t, dt, 0);
    if (r.extra.size() == ip_column_count && std::isfinite(r.extra[ip_newton_iterations]))
      stats_.iterations_max = std::max(stats_.iterations_max, static_cast<int>(r.extra[ip_newton_iterations]));
    return r;
  }

  void fields(std::vector<double>& density, std::vector<double>& pressure) override {
    const ParticleState<Dim>& state = potential_.state_at(world_.fluid.position);
    density = state.density;
    if (stats_.steps == 0) {
      pressure.resize(density.size());
      for (size_t i = 0; i < density.size(); ++i)
        pressure[i] = potential_.bulk().pressure(density[i], world_.rest_density);
    } else {
      pressure = pressure_;
    }
  }

  std::vector<std::string> extra_columns() const override { return ip_column_names(); }

  void add_summary(nlohmann::json& summary) const override;

  void write_files(const std::string& folder) const override {
    if (!settings_.trace_newton) return;
    // Temporary file + rename: a reader never sees a half-written trace.
    const std::filesystem::path path = std::filesystem::path(folder) / "newton_trace.csv";
    const std::filesystem::path temporary = path.string() + ".tmp";
    {
      std::ofstream out(temporary, std::ios::binary);
      out << newton_trace_csv(trace_);
      if (!out) throw std::runtime_error("cannot write " + temporary.string());
    }
    std::filesystem::rename(temporary, path);
  }

  void save_state(nlohmann::json& state) const override {
    state["characteristic_speed"] = characteristic_speed_;
    state["pressure"] = pressure_;
    state["multiplier_pressure"] = multiplier_pressure_;
    state["stats"] = stats_.to_json();
    const CholeskyOrdering o = newton_.linear_solver().ordering();
    state["ordering"] = {{"inverse", o.inverse}, {"tags", o.tags}, {"ordered_lnz", o.ordered_lnz},
                         {"ordered_n", o.ordered_n}, {"pattern", o.pattern}, {"particle_ids", ordered_ids_}};
  }
  void load_state(const nlohmann::json& state) override {
    characteristic_speed_ = state.at("characteristic_speed").get<double>();
    pressure_ = state.at("pressure").get<std::vector<double>>();
    multiplier_pressure_ = state.at("multiplier_pressure").get<bool>();
    stats_.from_json(state.at("stats"));
    if (state.contains("ordering")) {
      const nlohmann::json& o = state.at("ordering");
      CholeskyOrdering ordering{o.at("inverse").get<std::vector<int>>(), o.at("tags").get<std::vector<int>>(),
                                o.at("ordered_lnz").get<double>(), o.at("ordered_n").get<int>(),
                                o.value("pattern", std::uint64_t{0})};
      if (!ordering.consistent())
        throw std::runtime_error("checkpoint: the linear solver's ordering is not a permutation of its rows");
      newton_.linear_solver().restore_ordering(ordering);
      ordered_ids_ = o.at("particle_ids").get<std::vector<int>>();
    }
  }

 private:
  /// One Newton solve of a step and what it found, before anything is counted.
  struct Attempt {
    StepResult r;
    NewtonReport report;
    StepEnergy energy;
    bool curvature = false;  // the line search started at the probed parabola's minimizer
    bool threw = false;      // the solve raised: r says why, nothing else is known
  };

  /// The step from t, or, where its Newton solve ends at the iteration cap and
  /// solvers.ip.step_cuts allows another level, the same step taken again from its start as
  /// two halves (each of which may be halved in turn). The discarded solve's iterations stay in
  /// the counts and in the step's row: they were spent (docs/solver.md, "Steps taken again as
  /// halves").
  StepResult step_or_halves(double t, double dt, int depth) {
    FluidParticles<Dim>& fluid = world_.fluid;
    const Points<Dim> x_old = fluid.position, v_old = fluid.velocity;
    Attempt a = attempt(t, dt, x_old, v_old);
    if (a.threw || a.r.failed || !a.report.hit_cap || depth >= settings_.step_cuts) return accept(a, t, dt);
    fluid.position = x_old;
    fluid.velocity = v_old;
    potential_.rewind_to(t);
    stats_.discard(a.report, 0.5 * dt);
    const double its = a.report.iterations, backtracks = static_cast<double>(a.report.backtracks);
    const StepResult first = step_or_halves(t, 0.5 * dt, depth + 1);
    if (first.failed) return with_discarded_work(first, its, backtracks);
    return with_discarded_work(joined_halves(first, step_or_halves(t + 0.5 * dt, 0.5 * dt, depth + 1)), its,
                               backtracks);
  }

  /// The viscosity solve and the Newton solve of one step from (x_old, v_old), the world's
  /// state; the world holds the solve's result afterwards.
  Attempt attempt(double t, double dt, const Points<Dim>& x_old, const Points<Dim>& v_old) {
    FluidParticles<Dim>& fluid = world_.fluid;
    Attempt a;
    try {
      if (fluid.id != ordered_ids_) {
        // The rows' owners are particle indices: renumbered particles make the ordering stale.
        newton_.linear_solver().forget_ordering();
        ordered_ids_ = fluid.id;
      }
      const Points<Dim> velocity = viscous_velocity(x_old, dt);
      potential_.begin_step(x_old, velocity, dt, t + dt);
      problem_.begin_step();
      step_time_ = t;
      const double psi_start = potential_.potential_energy(x_old);
      Eigen::VectorXd x = start_point(x_old, velocity, dt);
      NewtonReport presolve;
      if (linearized_) {
        // The hybrid's linearized presolve follows the linearized model's rule: halving
        // unless the scene asks for the curvature step in every step.
        newton_.settings().curvature_step = settings_.curvature_step == IpCurvatureStep::on;
        presolve = hybrid_start(x_old, velocity, t, dt, x);
      }
      a.curvature = curvature_step_for(x_old, dt);
      newton_.settings().curvature_step = a.curvature;
      a.report = minimize(x, t, a.r);
      add_presolve(a.report, presolve);
      fluid.position = as_points<Dim>(x);
      fluid.velocity = (fluid.position - x_old) / dt;
      a.energy = step_energy<Dim>(fluid.mass, psi_start, potential_.potential_energy(fluid.position), v_old,
                                  velocity, fluid.velocity, velocity_bound(dt));
    } catch (const std::exception& e) {
      a.threw = true;
      a.r.failed = true;
      a.r.finite = fluid.position.allFinite();
      a.r.message = std::string("Newton solve failed at t = ") + std::to_string(t) + ": " + e.what();
      // The step's row still gets written: unknown figures as NaN.
      const double unknown = std::numeric_limits<double>::quiet_NaN();
      a.r.max_density_error = a.r.mean_density_error = a.r.max_speed = unknown;
      a.r.extra.assign(extra_columns().size(), unknown);
    }
    return a;
  }

  /// Counts an accepted solve and writes the step's row.
  StepResult accept(Attempt& a, double t, double dt) {
    if (a.threw) return a.r;
    FluidParticles<Dim>& fluid = world_.fluid;
    stats_.add(a.report);
    if (a.curvature) ++stats_.curvature_step_steps;
    stats_.add(a.energy);
    stats_.min_boundary_distance =
        std::min(stats_.min_boundary_distance, potential_.min_boundary_distance(fluid.position));
    const ParticleState<Dim>& state = potential_.state_at(fluid.position);
    density_error(state.density, world_.rest_density, a.r.max_density_error, a.r.mean_density_error);
    update_pressure(state, a.report, dt);
    finish(a.r, a.report, t, dt);
    a.r.extra.push_back(a.energy.margin);
    a.r.extra.push_back(a.energy.total_change);
    a.r.extra.push_back(1.0);  // substeps
    return a.r;
  }
  /// v^n after the split implicit viscosity solve (v^n itself without viscosity).
  Points<Dim> viscous_velocity(const Points<Dim>& x_old, double dt) {
    Points<Dim> velocity = world_.fluid.velocity;
    if (!viscosity_) return velocity;
    const auto start = StopwatchClock::now();
    stats_.viscosity_iterations += viscosity_->implicit_update(potential_.state_at(x_old), dt, velocity);
    stats_.viscosity_s += seconds_since(start);
    return velocity;
  }

  /// Newton's start: the feasible point nearest the inertial target x^n + h v^n (or the
  /// prediction with gravity) along the segment from x^n.
  Eigen::VectorXd start_point(const Points<Dim>& x_old, const Points<Dim>& velocity, double dt) {
    const Points<Dim> toward =
        (settings_.start_point == IpStartPoint::inertial ? Points<Dim>(x_old + dt * velocity) : potential_.prediction()) - x_old;
    const double alpha = std::min(1.0, 0.9 * potential_.max_step(x_old, toward));
    Eigen::VectorXd x = Eigen::Map<const Eigen::VectorXd>(x_old.data(), x_old.size());
    x += alpha * Eigen::Map<const Eigen::VectorXd>(toward.data(), toward.size());
    return x;
  }

  /// The hybrid model's start: the linearized potential minimized from x, taken as the start
  /// of the nonlinear solve where the nonlinear E is finite there (else x stays, counted).
  NewtonReport hybrid_start(const Points<Dim>& x_old, const Points<Dim>& velocity, double t, double dt,
                            Eigen::VectorXd& x) {
    linearized_->begin_step(x_old, velocity, dt, t + dt);
    set_stop_tolerances(dt);
    Eigen::VectorXd y = x;
    const NewtonReport report = newton_.minimize(*linearized_problem_, y);
    stats_.presolve_iterations += report.iterations;
    if (std::isfinite(potential_.value(as_points<Dim>(y)))) x.swap(y);
    else ++stats_.presolve_fallbacks;
    return report;
  }

  /// The line search's curvature step for this step (NewtonSettings::curvature_step). auto:
  /// where the hydrostatic pressure's curvature across a pair, h^2 |g| H / s^2 against the
  /// mass term (H the fluid's extent along g), exceeds curvature_step_above: there the
  /// Gauss-Newton model misses most of E's curvature along its direction (docs/solver.md).
  /// Not for the linearized bulk model, whose bulk energy the model has exactly, nor for the
  /// L-BFGS minimizer, which has no such line search.
  bool curvature_step_for(const Points<Dim>& x, double dt) const {
    if (settings_.minimizer == IpMinimizer::lbfgs) return false;
    bool on = settings_.curvature_step == IpCurvatureStep::on;
    if (settings_.curvature_step == IpCurvatureStep::automatic && world_.has_gravity() && x.cols() > 0 &&
        settings_.bulk_model != IpBulkModel::linearized) {
      const Vec<Dim> down = world_.gravity.normalized();
      const Eigen::RowVectorXd depth = down.transpose() * x;
      const double extent = depth.maxCoeff() - depth.minCoeff() + world_.spacing;
      const double ratio = dt * dt * world_.gravity.norm() * extent / (world_.spacing * world_.spacing);
      on = ratio > settings_.curvature_step_above;
    }
    return on;
  }

  /// The stop rule's velocity bound: a fraction of max(h |g|, the characteristic speed).
  double velocity_bound(double dt) const {
    return settings_.velocity_tolerance * std::max(dt * world_.gravity.norm(), characteristic_speed_);
  }

  /// Newton's stop for a step of dt: |p|inf below u h (u the velocity bound), and the model's
  /// decrease -g.p/2 below decrement_tolerance times the energy check's tolerance in E's units,
  /// the mass norm of a displacement u h per particle (docs/solver.md, "The stop's decrement").
  void set_stop_tolerances(double dt) {
    const double displacement = velocity_bound(dt) * dt;
    newton_.settings().step_tolerance = displacement;
    newton_.settings().decrement_tolerance = settings_.decrement_tolerance * 0.5 * world_.fluid.mass *
                                             world_.fluid.size() * displacement * displacement;
  }

  /// Minimizes E from x (overwritten). An L-BFGS failure is recorded in r.
  NewtonReport minimize(Eigen::VectorXd& x, double t, StepResult& r) {
    set_stop_tolerances(potential_.dt());
    if (settings_.minimizer != IpMinimizer::lbfgs) return newton_.minimize(problem_, x);
    return minimize_lbfgs_step(x, t, r);
  }

  /// The comparison minimizer: same E and grad E, no Hessian in its iterations (docs/design.md
  /// §2), judged by Newton's own stop test at its result: a step that fails it counts as a cap
  /// hit, as a Newton step at its iteration cap does.
  NewtonReport minimize_lbfgs_step(Eigen::VectorXd& x, double t, StepResult& r) {
    NewtonReport report, test_work;
    LbfgsSettings lbfgs;
    lbfgs.step_tolerance = newton_.settings().step_tolerance;
    StopTest last;
    lbfgs.accept = [&](const Eigen::VectorXd& y) {
      last = newton_.stop_test(problem_, y, test_work);
      return last.accepted;
    };
    const LbfgsReport l = minimize_lbfgs(problem_, x, lbfgs);
    report.iterations = l.evaluations;
    report.converged = l.converged;
    report.hit_cap = !l.converged;
    report.final_step_norm = last.step_norm;
    report.final_energy = l.final_energy;
    report.hessian_s = test_work.hessian_s;
    report.linear = test_work.linear;
    report.activated_directions = test_work.activated_directions;  // in its stop tests
    report.activated_rows = test_work.activated_rows;
    report.activation_fallbacks = test_work.activation_fallbacks;
    if (!l.error.empty()) {
      r.failed = true;
      r.message = "L-BFGS (NLopt) stopped with '" + l.result + "' at t = " + std::to_string(t) +
                  ": " + l.error;
    }
    return report;
  }

  /// Pressure: from the last Newton multipliers where they exist (docs/design.md §2b),
  ///   p_i = kappa max(1 - J_i, 0) - lambda_i / (h^2 V0)  at the last linearization point,
  /// else kappa (1 - J_i) from the density. With the compression-only energy the value is
  /// clamped at 0 as the energy is: a row the model holds for an uncompressed particle (the
  /// margin and monotone rows) has a multiplier of either sign, and a negative one is the
  /// model's anti-chatter stiffness, not a tension the energy can exert (it wrote -100 to
  /// -330 Pa on 1-9 % of the real-water dam break's particles, on the floor row and the
  /// free surface).
  void update_pressure(const ParticleState<Dim>& state, const NewtonReport& report, double dt) {
    const double h2v = dt * dt * world_.fluid.rest_volume;
    for (int i = 0; i < state.size(); ++i)
      pressure_[i] = potential_.bulk().pressure(state.density[i], world_.rest_density);
    multiplier_pressure_ = report.multipliers.size() > 0;
    if (!multiplier_pressure_) return;
    const std::vector<int>& rows = problem_.row_owner();
    const std::vector<char>& active = problem_.row_active();
    const std::vector<double>& rho = problem_.linearization_density();
    for (size_t k = 0; k < rows.size() && k < static_cast<size_t>(report.multipliers.size()); ++k) {
      const int i = rows[k];
      if (i < 0) continue;  // a boundary sample's row
      // A pattern row of weight 0 is no constraint (the density's pressure), unless the step
      // switched it on (NewtonSettings::predict_activations): then its multiplier is not 0.
      if (!active[k] && report.multipliers[static_cast<long>(k)] == 0) continue;
      pressure_[i] = potential_.bulk().pressure(rho[i], world_.rest_density) - report.multipliers[k] / h2v;
      if (potential_.bulk().settings().compression_only) pressure_[i] = std::max(pressure_[i], 0.0);
    }
  }

  /// The step's columns and its verdict.
  void finish(StepResult& r, const NewtonReport& report, double t, double dt) const {
    const FluidParticles<Dim>& fluid = world_.fluid;
    r.finite = r.finite && fluid.position.allFinite() && fluid.velocity.allFinite();
    r.max_speed = r.finite ? fluid.velocity.colwise().norm().maxCoeff() : 0.0;
    r.penetrations = count_penetrations(world_, fluid.position, t + dt);
    r.cap_hit = report.hit_cap;
    r.extra = {static_cast<double>(report.iterations), report.final_step_norm / dt,
               static_cast<double>(report.backtracks), report.hit_cap ? 1.0 : 0.0,
               r.max_speed * dt / world_.support_radius()};
    if (r.failed) return;  // the minimizer's message stands
    if (!r.finite) {
      r.failed = true;
      r.message = "non-finite particle state";
    } else if (report.hit_cap && settings_.on_max_iterations == OnIterationCap::fail) {
      r.failed = true;
      r.message = (settings_.minimizer == IpMinimizer::lbfgs
                       ? std::string("L-BFGS did not meet Newton's stop test")
                       : "Newton hit the iteration cap (" + std::to_string(settings_.max_iterations) + ")") +
                  " at t = " + std::to_string(t);
    }
  }

  World<Dim>& world_;
  IpSettings settings_;
  double dt_;
  IncrementalPotential<Dim> potential_;
  ProjectedNewton newton_;
  PotentialProblem<Dim> problem_;
  std::unique_ptr<IncrementalPotential<Dim>> linearized_;  // the hybrid model's pre-solve
  std::unique_ptr<PotentialProblem<Dim>> linearized_problem_;
  std::unique_ptr<ViscosityEnergy<Dim>> viscosity_;
  double characteristic_speed_ = 1;
  std::vector<double> pressure_;
  std::vector<int> ordered_ids_;  // the particle ids the linear solver's ordering was made for
  bool multiplier_pressure_ = false;
  IpStats stats_;
  double step_time_ = 0;
  std::vector<NewtonTraceRow> trace_;
};

template <int Dim>
void IpSolver<Dim>::add_summary(nlohmann::json& summary) const {
  std::vector<std::string> terms = potential_.term_names();
  if (viscosity_) terms.push_back(viscosity_->name());
  summary["energy_terms"] = terms;
  if (viscosity_) {
    summary["viscosity"] = {{"kinematic_viscosity", viscosity_->viscosity()},
                            {"cg_iterations_total", stats_.viscosity_iterations},
                            {"seconds", stats_.viscosity_s}};
  }
  stats_.write(summary);
  summary["neighbor_rebuilds"] = potential_.neighbor_rebuilds();
  summary["pressure_source"] = multiplier_pressure_ ? "newton_multipliers" : "density";
  summary["timing"] = {{"neighbors_s", potential_.neighbor_seconds()},
                       {"assembly_s", potential_.assembly_seconds()},
                       {"hessian_and_gradient_s", stats_.hessian_s},
                       {"factorization_s", stats_.factorization_s},
                       {"symbolic_analysis_s", stats_.analysis_s},
                       {"solve_s", stats_.solve_s},
                       {"cg_iterations", stats_.cg_iterations},
                       {"cg_iterations_per_newton_iteration",
                        stats_.iterations_total ? static_cast<double>(stats_.cg_iterations) / stats_.iterations_total : 0.0},
                       {"cg_unconverged_solves", stats_.cg_unconverged},
                       {"numeric_factorizations", stats_.factorizations},
                       {"reused_factorization_solves", stats_.reused_solves},
                       {"reuse_cg_iterations", stats_.reuse_cg_iterations},
                       {"reuse_fallbacks", stats_.reuse_fallbacks},
                       {"amg_setups", stats_.amg_setups},
                       {"amg_reused_solves", stats_.amg_reused_solves},
                       {"switched_solves", stats_.switched_solves},
                       {"switched_cg_iterations", stats_.switched_cg_iterations},
                       {"line_search_s", stats_.line_search_s}};
  summary["ip"] = {{"dt", dt_},
                   {"hessian", to_string(settings_.hessian)},
                   {"linear", newton_.linear_solver().name()},
                   {"minimizer", to_string(settings_.minimizer)},
                   {"bulk_model", to_string(settings_.bulk_model)},
                   {"compression_only", settings_.compression_only},
                   {"velocity_tolerance", settings_.velocity_tolerance},
                   {"characteristic_speed", characteristic_speed_},
                   {"density_tolerance", settings_.density_tolerance},
                   {"max_iterations", settings_.max_iterations},
                   {"step_cuts", settings_.step_cuts},
                   {"decrement_tolerance", settings_.decrement_tolerance},
                   {"curvature_step", settings_.curvature_step == IpCurvatureStep::automatic
                                          ? nlohmann::json("auto")
                                          : nlohmann::json(settings_.curvature_step == IpCurvatureStep::on)},
                   {"curvature_step_above", settings_.curvature_step_above},
                   {"reversal_step", settings_.reversal_step},
                   {"extrapolation_step", newton_.settings().extrapolation_step},  // as used
                   {"active_margin", settings_.active_margin},
                   {"monotone_active_set", settings_.monotone_active_set},
                   {"predict_activations", newton_.settings().predict_activations},
                   {"activation_threshold", settings_.activation_threshold},
                   {"model_row_weight", settings_.model_row_weight},
                   {"monotone_row_weight", settings_.monotone_row_weight},
                   {"barrier_distance", potential_.barrier_distance()}};
  if (newton_.linear_solver().name() == to_string(IpLinearSolve::pcg))
    summary["ip"]["pcg_preconditioner_drop"] = pcg_preconditioner_drop(Dim);
}

}  // namespace

template <int Dim>
std::unique_ptr<Solver<Dim>> make_ip_solver(World<Dim>& world, const Scene& scene, double dt) {
  return std::make_unique<IpSolver<Dim>>(world, scene, dt);
}

template std::unique_ptr<Solver<2>> make_ip_solver(World<2>&, const Scene&, double);
template std::unique_ptr<Solver<3>> make_ip_solver(World<3>&, const Scene&, double);

}  // namespace ipsph
