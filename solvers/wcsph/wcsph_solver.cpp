// Adapter of the WCSPH time step (solvers/wcsph/time_step_wcsph.hpp) to the run loop.
#include "solvers/wcsph/wcsph_solver.hpp"

#include "solvers/sph_step/step_result.hpp"
#include "solvers/wcsph/time_step_wcsph.hpp"

namespace ipsph {

template <int Dim>
class WcsphSolver : public Solver<Dim> {
 public:
  WcsphSolver(World<Dim>& world, const WcsphSettings& settings, double fixed_dt)
      : world_(world), stepper_(world, settings), settings_(settings), fixed_dt_(fixed_dt) {}

  std::string name() const override { return "wcsph"; }
  double preferred_dt(double) override { return fixed_dt_ > 0 ? fixed_dt_ : stepper_.stable_dt(); }

  StepResult step(double t, double dt) override {
    const WcsphStepStats s = stepper_.step(t, dt);
    StepResult r = step_result(s, t + dt);
    r.extra = {dt > 0 ? s.max_speed * dt / world_.support_radius() : 0.0};
    if (s.finite && s.max_density_error > settings_.max_density_error) {
      r.failed = true;
      r.message = "density error " + std::to_string(s.max_density_error) +
                  " exceeds solvers.wcsph.max_density_error = " +
                  std::to_string(settings_.max_density_error) + " at t = " + std::to_string(t) + " s";
    }
    return r;
  }

  void fields(std::vector<double>& density, std::vector<double>& pressure) override {
    stepper_.evaluate(density, pressure);
  }
  std::vector<std::string> extra_columns() const override { return {"cfl"}; }
  void save_state(nlohmann::json& state) const override {
    state["time"] = stepper_.state_time();
    state["max_acceleration"] = stepper_.last_max_acceleration();
  }
  void load_state(const nlohmann::json& state) override {
    stepper_.restore(state.at("time").get<double>(), state.at("max_acceleration").get<double>());
  }
  void add_summary(nlohmann::json& summary) const override {
    summary["wcsph"] = {{"sound_speed", stepper_.sound_speed()},
                        {"tait_stiffness", stepper_.tait_stiffness()},
                        {"cfl_factor", settings_.cfl},
                        {"fixed_dt", fixed_dt_},
                        {"artificial_viscosity", settings_.artificial_viscosity},
                        {"xsph", settings_.xsph}};
  }

 private:
  World<Dim>& world_;
  TimeStepWcsph<Dim> stepper_;
  WcsphSettings settings_;
  double fixed_dt_;
};

template <int Dim>
std::unique_ptr<Solver<Dim>> make_wcsph_solver(World<Dim>& world, const Scene& scene,
                                               double fixed_dt) {
  return std::make_unique<WcsphSolver<Dim>>(world, scene.wcsph, fixed_dt);
}

template std::unique_ptr<Solver<2>> make_wcsph_solver(World<2>&, const Scene&, double);
template std::unique_ptr<Solver<3>> make_wcsph_solver(World<3>&, const Scene&, double);

}  // namespace ipsph
