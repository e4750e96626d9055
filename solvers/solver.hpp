#pragma once
// What the run loop needs of a time stepper: the step it wants, one step, the fields to write
// and its own columns and summary figures. Every solver of solvers/ implements it and is
// created by name from the registry below.

#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "scenes/scene.hpp"
#include "sph/world.hpp"

namespace ipsph {

struct StepResult {
  bool finite = true;
  bool failed = false;            // the solver gave up (the message says why)
  bool cap_hit = false;           // the step ended at the iteration cap (a degraded step)
  std::string message;
  double max_density_error = 0;   // compression rho/rho0 - 1 clamped at 0
  double mean_density_error = 0;
  double max_speed = 0;
  int penetrations = 0;
  std::vector<double> extra;      // one value per extra_columns() entry
};

template <int Dim>
class Solver {
 public:
  virtual ~Solver() = default;
  virtual std::string name() const = 0;
  /// The step this solver takes from time t (before clamping to output times).
  virtual double preferred_dt(double t) = 0;
  virtual StepResult step(double t, double dt) = 0;
  /// Density and pressure of the current state, for frames and metrics.
  virtual void fields(std::vector<double>& density, std::vector<double>& pressure) = 0;
  virtual std::vector<std::string> extra_columns() const { return {}; }
  /// What the solver carries from one step to the next beyond the world's particles (for a
  /// checkpoint): load_state on a solver built for the same scene, then the world restored,
  /// must continue bit for bit as the saved solver would.
  virtual void save_state(nlohmann::json& /*state*/) const {}
  virtual void load_state(const nlohmann::json& /*state*/) {}
  /// Solver-specific figures added to summary.json.
  virtual void add_summary(nlohmann::json& /*summary*/) const {}
  /// Solver-specific files (diagnostics) written into the run's output folder at the end.
  virtual void write_files(const std::string& /*folder*/) const {}
};

/// Names the registry knows, in the order `--help` lists them.
std::vector<std::string> solver_names();

/// Creates a solver by name (see solver_names()); dt_override > 0 fixes the step.
/// Throws std::invalid_argument for an unknown name.
template <int Dim>
std::unique_ptr<Solver<Dim>> make_solver(const std::string& name, World<Dim>& world,
                                         const Scene& scene, double dt_override);

}  // namespace ipsph
