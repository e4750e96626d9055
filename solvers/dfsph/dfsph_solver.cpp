// Adapter of the DFSPH time step (solvers/dfsph/time_step_dfsph.hpp) to the run loop: the
// columns of steps.csv and the "dfsph" section of summary.json.
#include "solvers/dfsph/dfsph_solver.hpp"

#include <algorithm>

#include "solvers/dfsph/time_step_dfsph.hpp"
#include "solvers/sph_step/step_result.hpp"

namespace ipsph {

namespace {

/// Iteration counts over the run, for the summary.
struct IterationTally {
  long steps = 0, pressure = 0, divergence = 0, pressure_cap_hits = 0, divergence_cap_hits = 0;
  long corrections = 0, rejected = 0, substeps = 0, wall_contacts = 0;
  int max_pressure = 0, max_divergence = 0;

  void add(const DfsphStepStats& s) {
    ++steps;
    pressure += s.pressure_iterations;
    divergence += s.divergence_iterations;
    pressure_cap_hits += s.pressure_cap_hit;
    divergence_cap_hits += s.divergence_cap_hit;
    corrections += s.density_corrections;
    rejected += s.rejected;
    substeps += s.substeps;
    wall_contacts += s.wall_contacts;
    max_pressure = std::max(max_pressure, s.pressure_iterations);
    max_divergence = std::max(max_divergence, s.divergence_iterations);
  }
  double mean(long total) const { return steps > 0 ? static_cast<double>(total) / steps : 0.0; }

  nlohmann::json to_json() const {
    return {steps,    pressure, divergence,    pressure_cap_hits, divergence_cap_hits, corrections,
            rejected, substeps, wall_contacts, max_pressure,      max_divergence};
  }
  void from_json(const nlohmann::json& j) {
    std::vector<long> v = j.get<std::vector<long>>();
    steps = v.at(0), pressure = v.at(1), divergence = v.at(2), pressure_cap_hits = v.at(3);
    divergence_cap_hits = v.at(4), corrections = v.at(5), rejected = v.at(6);
    substeps = v.at(7), wall_contacts = v.at(8);
    max_pressure = static_cast<int>(v.at(9)), max_divergence = static_cast<int>(v.at(10));
  }
};

}  // namespace

template <int Dim>
class DfsphSolver : public Solver<Dim> {
 public:
  DfsphSolver(World<Dim>& world, const Scene& scene, double fixed_dt)
      : world_(world),
        settings_(scene.dfsph),
        stepper_(world, scene.dfsph, scene.output_interval),
        fixed_dt_(fixed_dt) {}

  std::string name() const override { return "dfsph"; }
  double preferred_dt(double) override { return fixed_dt_ > 0 ? fixed_dt_ : stepper_.stable_dt(); }

  StepResult step(double t, double dt) override {
    const DfsphStepStats s = stepper_.step(t, dt);
    tally_.add(s);
    StepResult r = step_result(s, t + dt);
    r.extra = {static_cast<double>(s.pressure_iterations),
               static_cast<double>(s.divergence_iterations),
               dt > 0 ? s.max_speed * dt / world_.support_radius() : 0.0,
               s.pressure_cap_hit || s.divergence_cap_hit ? 1.0 : 0.0,
               s.predicted_density_error,
               static_cast<double>(s.substeps),
               static_cast<double>(s.wall_contacts)};
    r.cap_hit = s.pressure_cap_hit || s.divergence_cap_hit;
    return r;
  }

  void fields(std::vector<double>& density, std::vector<double>& pressure) override {
    stepper_.evaluate(density, pressure);
  }
  void save_state(nlohmann::json& state) const override {
    state["stepper"] = stepper_.save_state();
    state["tally"] = tally_.to_json();
  }
  void load_state(const nlohmann::json& state) override {
    stepper_.load_state(state.at("stepper"));
    tally_.from_json(state.at("tally"));
  }
  std::vector<std::string> extra_columns() const override {
    return {"pressure_iterations", "divergence_iterations",   "cfl",
            "iteration_cap_hit",   "predicted_density_error", "substeps",
            "wall_contacts"};
  }
  void add_summary(nlohmann::json& summary) const override {
    const IterationTally& y = tally_;
    summary["dfsph"] = {
        {"max_density_error", settings_.max_density_error},
        {"max_divergence_error", settings_.max_divergence_error},
        {"min_iterations", settings_.min_iterations},
        {"max_iterations", settings_.max_iterations},
        {"max_divergence_iterations", settings_.max_divergence_iterations},
        {"divergence_solver", settings_.divergence_solver},
        {"warm_start", settings_.warm_start},
        {"cfl_factor", settings_.cfl},
        {"fixed_dt", fixed_dt_},
        {"xsph", settings_.xsph},
        {"artificial_viscosity", settings_.artificial_viscosity},
        {"mean_pressure_iterations", y.mean(y.pressure)},
        {"mean_divergence_iterations", y.mean(y.divergence)},
        {"max_pressure_iterations", y.max_pressure},
        {"max_divergence_iterations_taken", y.max_divergence},
        {"pressure_cap_hits", y.pressure_cap_hits},
        {"divergence_cap_hits", y.divergence_cap_hits},
        {"density_corrections", y.corrections},
        {"rejected_steps", y.rejected},
        {"substeps", y.substeps},
        {"wall_contacts", y.wall_contacts},
        {"pressure_field",
         "the kernel (Shepard) average over the fluid neighbours of rho^2 kappa / rho0, kappa "
         "the mean over the steps since the previous frame of the stiffness of both solves"}};
  }

 private:
  World<Dim>& world_;
  DfsphSettings settings_;
  TimeStepDfsph<Dim> stepper_;
  double fixed_dt_;
  IterationTally tally_;
};

template <int Dim>
std::unique_ptr<Solver<Dim>> make_dfsph_solver(World<Dim>& world, const Scene& scene,
                                               double fixed_dt) {
  return std::make_unique<DfsphSolver<Dim>>(world, scene, fixed_dt);
}

template std::unique_ptr<Solver<2>> make_dfsph_solver(World<2>&, const Scene&, double);
template std::unique_ptr<Solver<3>> make_dfsph_solver(World<3>&, const Scene&, double);

}  // namespace ipsph
