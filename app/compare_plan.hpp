#pragma once
// Planning an `ipsph compare` sweep: what the default sweep is derived from, the default IP
// steps and the list of runs (docs/results.md, "How the comparison is made").

#include <limits>
#include <string>
#include <vector>

#include "scenes/scene.hpp"

namespace ipsph {

struct CompareOptions {
  std::string scene_path;
  std::string out_dir = "compare";
  std::vector<std::string> solvers = {"ip", "wcsph"};
  std::vector<double> dts;             // IP steps in s; empty: default_ip_steps
  std::vector<double> cfls;            // WCSPH CFL factors; empty: 0.1, 0.2, 0.4
  std::vector<double> tolerances;      // IP density tolerances; empty: scene's, 10 x scene's
  std::vector<std::string> overrides;  // --set a.b=value, applied to every run
  int threads = 0;                     // 0: OpenMP default (the same for every run)
  bool quiet = false;                  // no progress, no final table
  double budget = 600;                 // wall-time budget of each run, s (0: none)
  double reference_dt = 0;             // > 0: an extra IP reference run at this step
  bool plot = true;                    // call app/plot_compare.py for compare.png
};

/// What the default sweep is derived from (all SI).
struct SweepInputs {
  int dimension = 2;
  int particles = 0;
  double spacing = 0;          // s
  double support_radius = 0;   // r_s
  double rest_density = 1000;  // rho0
  double bulk_modulus = 0;     // the scene's kappa
  double sound_speed = 0;      // c = sqrt(kappa / rho0)
  double max_speed = 0;        // v_max: max(fastest initial particle, sqrt(2 |g| H))
  double wcsph_cfl = 0.4;      // the scene's solvers.wcsph.cfl
  double wcsph_cfl_dt = 0;     // wcsph_cfl * r_s / (c + v_max)
  double output_interval = 0.01;
  double end_time = 0;
  double density_tolerance = 1e-3;  // the scene's solvers.ip.density_tolerance
};

/// Reads the sweep inputs of a parsed scene. v_max is the largest initial particle speed or
/// the free-fall speed sqrt(2 |g| H) over the fluid's extent H along gravity (plus one
/// spacing), whichever is larger: sqrt(2 g H_column) for a dam break, the initial speed for
/// a drop. Builds the particles to measure them.
SweepInputs sweep_inputs(const Scene& scene);

/// One run of the sweep.
struct PlannedRun {
  std::string name;       // folder under DIR/runs/, unique in the sweep
  std::string solver;     // "ip" or "wcsph"
  std::string series;     // curve of the work-precision diagram, e.g. "ip, tol 0.001"
  std::string stiffness;  // "scene" (the scene's kappa) or "10 v_max" (artificial c)
  double dt = 0;          // IP: the fixed step; WCSPH: 0 (CFL step)
  double cfl = std::numeric_limits<double>::quiet_NaN();                // WCSPH's lambda
  double density_tolerance = std::numeric_limits<double>::quiet_NaN();  // IP's eps_rho
  double sound_speed = 0;   // m/s, the c the run's stiffness corresponds to
  double bulk_modulus = 0;  // Pa, rho0 c^2 (the scene's kappa, or WCSPH's effective one)
  bool reference = false;   // the run the reference_position_rms columns are measured against
  std::vector<std::string> overrides;  // the run's own --set (after the user's)
};

/// The default IP steps: a geometric sweep of at most 5 steps, at least a factor 2 apart,
/// from the WCSPH CFL step up to the output interval (the largest step the run loop takes).
/// If that span exceeds 3^4 = 81 (real stiffness), the 5 steps are the output interval
/// divided by 1, 3, 9, 27, 81. Each step is rounded to 3 significant digits; ascending.
std::vector<double> default_ip_steps(double wcsph_cfl_dt, double output_interval);

/// The runs of a compare, in the order they are run: the IP runs of the first tolerance at
/// every step (ascending), then of each further tolerance at the middle step and the next
/// larger one, then WCSPH by stiffness and ascending CFL factor. The reference is the IP
/// run at the smallest step and the first tolerance, or, with options.reference_dt > 0 (or
/// when "ip" is not among the solvers), an extra IP run at that step (default: the smallest
/// sweep step), placed first. WCSPH runs at the scene's kappa (sound_speed 0) and at
/// c = 10 v_max, unless that is within 1 % of the scene's c or v_max = 0. Throws
/// std::invalid_argument on an unknown solver or a non-positive knob.
std::vector<PlannedRun> plan_compare(const SweepInputs& inputs, const CompareOptions& options);

}  // namespace ipsph
