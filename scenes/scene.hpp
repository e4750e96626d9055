#pragma once
// The scene: everything a run needs, parsed from JSON (see docs/scenes.md). Vectors have the
// scene's dimension (2 or 3); the simulation converts them to fixed-size vectors.

#include <string>
#include <vector>

namespace ipsph {

struct FluidMaterial {
  double rest_density = 1000.0;  // kg/m^3
  double bulk_modulus = 2.2e9;   // Pa (kappa)
  double viscosity = 0.0;        // kinematic, m^2/s (0: no viscosity term)
};

struct FluidBlock {
  std::string shape = "box";     // "box" or "sphere" (a disk in 2D)
  std::vector<double> min, max;  // box
  std::vector<double> center;    // sphere
  double radius = 0;             // sphere
  std::vector<double> velocity;  // initial velocity (default 0)
  double spacing = 0;            // lattice spacing of this block (0: the scene's); mass is the scene's
  // Optional Dim*Dim row-major L: v = velocity + L (x - center).
  std::vector<double> velocity_gradient;
};

struct ColliderSpec {
  std::string type;              // "box", "sphere", "half_space"
  std::vector<double> min, max;  // box container
  std::vector<double> center;    // sphere obstacle
  double radius = 0;
  std::vector<double> normal, point;  // half-space
  std::vector<double> velocity;       // prescribed velocity (default 0)
  bool boundary_samples = true;       // sample ghost particles for the density
};

/// The section `solvers.wcsph`: the weakly compressible baseline's parameters.
struct WcsphSettings {
  double cfl = 0.4;                    // h <= cfl * r_s / (c + |v|max)
  double sound_speed = 0;              // m/s; 0: c = sqrt(bulk_modulus / rest_density)
  double artificial_viscosity = 0.05;  // Monaghan alpha
  double xsph = 0.0;                   // XSPH epsilon
  double max_density_error = 0.5;      // a run above this compression stops as failed
  double max_dt = 0;                   // optional cap on the step (0: the output interval)
  bool clamp_pressure = true;          // p >= 0 (no tension); off for closed drops
};

/// The section `solvers.dfsph`: the divergence-free solver's parameters (docs/scenes.md).
struct DfsphSettings {
  double cfl = 0.4;                     // h <= cfl * s / |v + h a|max (s: particle spacing)
  double max_dt = 0;                    // optional cap on the step (0: the output interval)
  double max_density_error = 1e-3;      // mean predicted compression the pressure solve stops at
  double max_divergence_error = 1e-3;   // mean predicted compression rate times h
  int min_iterations = 2;               // of the constant-density solve
  int max_iterations = 100;             // of the constant-density solve
  int max_divergence_iterations = 100;  // of the divergence solve
  bool divergence_solver = true;
  bool warm_start = true;
  double xsph = 0.0;                    // XSPH epsilon
  double artificial_viscosity = 0.0;    // Monaghan alpha
  double sound_speed = 0;               // c of the AV term, m/s; 0: sqrt(bulk_modulus / rho0)
};

/// Hessian model of the bulk term (solvers.ip.hessian); the IP solver maps it onto energy's.
enum class IpHessianModel { gauss_newton, lumped, projected };
/// How the Newton system is solved (solvers.ip.linear); auto: schur below a size, pcg above.
enum class IpLinearSolve { automatic, schur, full, pcg };
/// Where Newton starts (solvers.ip.start_point): x^n + h v^n, or x^n + h v^n + h^2 g.
enum class IpStartPoint { inertial, prediction };
/// The minimizer of the incremental potential (solvers.ip.minimizer).
enum class IpMinimizer { newton, lbfgs };
/// The bulk energy (solvers.ip.bulk_model): the SPH J, J linearized about x^n, or hybrid: the
/// linearized model solved first and the nonlinear Newton started from its solution.
enum class IpBulkModel { nonlinear, linearized, hybrid };
/// When the line search starts at the probed parabola's minimizer (solvers.ip.curvature_step).
enum class IpCurvatureStep { off, on, automatic };
/// What a step that hits the iteration cap does (solvers.ip.on_max_iterations).
enum class OnIterationCap { continue_run, fail };

/// A value of a setting and the word the scene format spells it with.
template <typename Enum>
struct Spelling {
  Enum value;
  const char* word;
};

// Each setting's words, in the order the parser's error messages list them.
inline const std::vector<Spelling<IpHessianModel>> ip_hessian_words = {
    {IpHessianModel::gauss_newton, "gauss_newton"},
    {IpHessianModel::lumped, "lumped"},
    {IpHessianModel::projected, "projected"}};
inline const std::vector<Spelling<IpLinearSolve>> ip_linear_words = {
    {IpLinearSolve::automatic, "auto"}, {IpLinearSolve::schur, "schur"},
    {IpLinearSolve::full, "full"}, {IpLinearSolve::pcg, "pcg"}};
inline const std::vector<Spelling<IpStartPoint>> ip_start_point_words = {
    {IpStartPoint::prediction, "prediction"}, {IpStartPoint::inertial, "inertial"}};
inline const std::vector<Spelling<IpMinimizer>> ip_minimizer_words = {
    {IpMinimizer::newton, "newton"}, {IpMinimizer::lbfgs, "lbfgs"}};
inline const std::vector<Spelling<IpBulkModel>> ip_bulk_model_words = {
    {IpBulkModel::nonlinear, "nonlinear"}, {IpBulkModel::linearized, "linearized"}, {IpBulkModel::hybrid, "hybrid"}};
inline const std::vector<Spelling<OnIterationCap>> on_iteration_cap_words = {
    {OnIterationCap::continue_run, "continue"}, {OnIterationCap::fail, "fail"}};

// The word of each value, as the scene file and summary.json spell it.
std::string to_string(IpHessianModel model);
std::string to_string(IpLinearSolve solve);
std::string to_string(IpStartPoint start);
std::string to_string(IpMinimizer minimizer);
std::string to_string(IpBulkModel model);
/// As the scene spells it: "auto", "true" or "false".
std::string to_string(IpCurvatureStep mode);
std::string to_string(OnIterationCap policy);

/// The section `solvers.ip`: the incremental-potential solver's parameters.
struct IpSettings {
  double dt = 0.002;  // fixed step, s
  IpHessianModel hessian = IpHessianModel::gauss_newton;
  IpLinearSolve linear = IpLinearSolve::automatic;  // the projected model always solves in full
  double pcg_tolerance = 0.001;  // pcg: RMS residual per row of the reduced system / density_tolerance
  bool reuse_factorization = true;  // schur: solve on the step's last factorization where CG can
  double reuse_accuracy = 0.001;    // ... to this fraction of the step's size
  bool reuse_preconditioner = true;  // pcg: keep the AMG hierarchy while S's rows stay the same
  IpStartPoint start_point = IpStartPoint::inertial;
  IpMinimizer minimizer = IpMinimizer::newton;  // lbfgs: NLopt, for comparison
  IpBulkModel bulk_model = IpBulkModel::nonlinear;  // linearized: J about x^n (Xie et al. 2023)
  bool compression_only = true;                 // clamp (J - 1) at 0 from above
  double active_margin = 0.01;                  // keep the Gauss-Newton term for J < 1 + margin
  double model_row_weight = 0.05;               // weight of the margin rows (1 <= J < 1 + margin)
  double monotone_row_weight = 0.01;            // ... of rows only the monotone set keeps
  bool boundary_energy = true;                  // boundary samples carry the bulk energy too
  bool monotone_active_set = true;   // a bulk row, once in a step's Hessian, stays for the step
  double neighbor_skin = 0;          // Verlet-list skin as a fraction of r_s (0: exact lists)
  double search_skin = 0.1;          // skin of the shared neighbour candidates (0: search each time)
  double pattern_skin = 0.02;        // the rows' structure kept within a step: its pair skin (0: off)
  double pattern_margin = 0.01;      // ... and its rows: J < 1 + active_margin + pattern_margin
  // After each Newton solve, the bulk rows the step compresses past activation_threshold
  // density tolerances (to first order) are switched on and the model solved again on the same
  // factorization (optim/projected_newton.hpp): direct paths only.
  bool predict_activations = true;
  double activation_threshold = 0.3;
  bool trace_newton = false;         // write newton_trace.csv: one row per Newton iteration
  // The line search starts at the probed parabola's minimizer: always, never, or (auto) in
  // the steps whose hydrostatic pressure curvature h^2 |g| H / s^2 (H: the fluid's extent along
  // g) exceeds curvature_step_above (never for the linearized bulk model).
  IpCurvatureStep curvature_step = IpCurvatureStep::automatic;
  double curvature_step_above = 0.25;
  // A direction that points back along the last accepted step starts its line search at the
  // secant estimate of the minimizer along it (NewtonSettings::reversal_step).
  bool reversal_step = true;
  // A direction that repeats the last accepted step, shorter by a steady ratio, starts its line
  // search at the same secant estimate, beyond the full step (NewtonSettings::extrapolation_step;
  // with the Gauss-Newton Hessian model only).
  bool extrapolation_step = true;
  double velocity_tolerance = 0.01;  // fraction of max(h|g|, characteristic speed)
  double density_tolerance = 1e-3;   // eps_rho: the step changes no density by more than this
  int max_iterations = 100;
  OnIterationCap on_max_iterations = OnIterationCap::continue_run;
  // A step whose Newton solve ends at the cap is taken again as two halves, nested up to this
  // many times, at most 8 (0: never; the step then ends at the cap as on_max_iterations
  // says). Unset (-1): 4, and 0 with the linearized bulk model.
  int step_cuts = -1;
  // A stop also needs Newton's model decrease -g.p/2 at most this many times the energy
  // check's tolerance 1/2 sum m u^2 in E's units, 1/2 sum m (u h)^2 (u the stop rule's velocity
  // bound); 0: not tested.
  double decrement_tolerance = 100;
  double barrier_distance = 0;   // d_hat, m (0: spacing / 2)
  double barrier_stiffness = 0;  // kappa_b (0: mass / h^2)
  double max_displacement = 0;   // cap on |v| h / r_s (0: none) -> reduces the step
  // m^2/s added to fluid.viscosity for the IP solver's viscosity solve.
  double numerical_viscosity = 0;
};

struct ValidationSpec {
  std::string type;          // "", "martin_moyce", "elliptical_drop", "hydrostatic"
  double column_width = 0;   // martin_moyce: a
  double column_height = 0;  // martin_moyce: n^2 a
  std::string data_file;     // reference CSV; default from type, searched in ../shared/data etc.
  double error_target = 0;   // the error `ipsph compare` calls acceptable, in the metric's units
                             // (0: none)
};

struct Scene {
  std::string file;  // where it was read from (for messages)
  std::string name;
  int dimension = 2;
  double particle_spacing = 0;  // s, m
  std::string kernel = "cubic_spline";
  double support_radius_factor = 2.0;  // r_s = factor * s
  FluidMaterial fluid;
  std::vector<double> gravity;  // default zero
  double end_time = 1.0;
  double output_interval = 0.01;
  std::vector<FluidBlock> blocks;
  std::vector<ColliderSpec> colliders;
  WcsphSettings wcsph;
  IpSettings ip;
  DfsphSettings dfsph;
  ValidationSpec validation;
  int reorder_interval = 0;  // steps between space-filling-curve reorders (0: at start only)
};

}  // namespace ipsph
