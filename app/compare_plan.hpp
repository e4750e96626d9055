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
  /// Solver names (app/compare_solvers.hpp): variants of the table or registry solvers.
  std::vector<std::string> solvers = {"ip", "wcsph"};
  std::vector<double> dts;               // IP steps in s; empty: default_ip_steps
  std::vector<double> cfls;              // WCSPH and DFSPH CFL factors; empty: 0.1, 0.2, 0.4
  std::vector<double> tolerances;        // IP density tolerances; empty: scene's, 10 x scene's
  std::vector<double> dfsph_tolerances;  // DFSPH density tolerances; empty: the scene's
  /// Particles across the scene's validation length (scenes/refine.hpp), one sweep each;
  /// empty (and no spacings): the scene's own spacing.
  std::vector<double> resolutions;
  std::vector<double> spacings;        // the same, as particle spacings in m
  double error_target = 0;             // > 0: the headline's target (default: the scene's)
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

/// One resolution of the sweep: the scene at one particle spacing.
struct ResolutionLevel {
  std::string tag;    // run-name prefix, "n20" or "s0.0025"; empty: the scene's own spacing
  std::string label;  // in curve labels, "n = 20" or "s = 0.0025 m"; empty with the tag
  double particles_across = 0;         // the validation length / s (scenes/refine.hpp)
  std::vector<std::string> overrides;  // {spacing_override(s)}, or none at the scene's own s
  SweepInputs inputs;                  // of the scene at this spacing
};

/// One run of the sweep.
struct PlannedRun {
  std::string name;             // folder under DIR/runs/, unique in the sweep
  std::string solver;           // the --solvers name, e.g. "ip", "ip-lbfgs", "wcsph"
  std::string registry_solver;  // the solver it runs (solvers/solver.hpp), e.g. "ip"
  std::string series;           // curve of the work-precision diagram, e.g. "ip, tol 0.001"
  std::string setting;          // its knobs for people, e.g. "h = 0.002 s, tol 0.001"
  std::string stiffness;        // "scene" (the scene's kappa) or "10 v_max" (artificial c)
  double dt = 0;                // a fixed step (IP), or 0 (CFL step)
  double cfl = std::numeric_limits<double>::quiet_NaN();                // WCSPH's, DFSPH's lambda
  double density_tolerance = std::numeric_limits<double>::quiet_NaN();  // IP's, DFSPH's eps_rho
  double sound_speed = 0;   // m/s, the c the run's stiffness corresponds to
  double bulk_modulus = 0;  // Pa, rho0 c^2 (the scene's kappa, or WCSPH's effective one)
  bool reference = false;   // the run its resolution's reference_position_rms is measured against
  double particles_across = 0;  // of its resolution
  double spacing = 0;           // m
  int particles = 0;
  std::string resolution;  // the level's tag ("" at the scene's own spacing)
  double work = 0;         // particles x the steps it is expected to take (the ETA's weight)
  std::vector<std::string> overrides;  // the run's own --set (after the user's)
};

/// The default IP steps: a geometric sweep of at most 5 steps, at least a factor 2 apart,
/// from the WCSPH CFL step up to the output interval (the largest step the run loop takes).
/// If that span exceeds 3^4 = 81 (real stiffness), the 5 steps are the output interval
/// divided by 1, 3, 9, 27, 81. Each step is rounded to 3 significant digits; ascending.
std::vector<double> default_ip_steps(double wcsph_cfl_dt, double output_interval);

/// The runs of a compare at one resolution, in the order they are run: each solver of
/// options.solvers in turn — an IP variant over the first tolerance at every step (ascending),
/// then each further tolerance at the middle step and the next larger one; WCSPH by stiffness
/// and ascending CFL factor; DFSPH by ascending CFL factor at the first tolerance, further
/// tolerances at the middle one; a registry solver without a sweep once. The reference is the
/// plain "ip" run at the smallest step and the first tolerance, or, with options.reference_dt
/// > 0 (or when "ip" is not among the solvers), an extra IP run at that step (default: the
/// smallest sweep step), placed first. WCSPH runs at the scene's kappa (sound_speed 0) and at
/// c = 10 v_max, unless that is within 1 % of the scene's c or v_max = 0. Throws
/// std::invalid_argument on an unknown solver or a non-positive knob.
std::vector<PlannedRun> plan_compare(const SweepInputs& inputs, const CompareOptions& options);

/// The runs of every resolution, one level after the other (each as above, with its own
/// reference); names are prefixed with the level's tag and curve labels end in its label.
std::vector<PlannedRun> plan_compare(const std::vector<ResolutionLevel>& levels,
                                     const CompareOptions& options);

/// The resolutions of options (--resolutions or --spacings; neither: the scene's own spacing),
/// each scene loaded with the user's overrides and the level's spacing (so a spacing that
/// empties a block is a SceneError before any run) and measured by sweep_inputs. Throws
/// std::invalid_argument when both lists are given or a value is not positive.
std::vector<ResolutionLevel> resolution_levels(const CompareOptions& options);

}  // namespace ipsph
