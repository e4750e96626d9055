#include "app/compare_plan.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>

#include "app/compare_solvers.hpp"
#include "app/text_format.hpp"
#include "scenes/build_world.hpp"
#include "scenes/refine.hpp"
#include "scenes/scene_parser.hpp"

namespace ipsph {

namespace {

using text::exact;
using text::g3;

double round_to_3_digits(double x) { return std::stod(g3(x)); }

template <int Dim>
SweepInputs sweep_inputs_dim(const Scene& scene) {
  const World<Dim> world = build_world<Dim>(scene);
  SweepInputs in;
  in.dimension = Dim;
  in.particles = world.fluid.size();
  in.spacing = world.spacing;
  in.support_radius = world.support_radius();
  in.rest_density = world.rest_density;
  in.bulk_modulus = world.bulk_modulus;
  in.sound_speed = std::sqrt(world.bulk_modulus / world.rest_density);
  const Points<Dim>& x = world.fluid.position;
  const Points<Dim>& v = world.fluid.velocity;
  double speed = v.cols() > 0 ? v.colwise().norm().maxCoeff() : 0.0;
  const double g = world.gravity.norm();
  if (g > 0 && x.cols() > 0) {
    // Free fall over the fluid's extent along gravity: sqrt(2 g H) (a dam break's surge).
    const Eigen::RowVectorXd height = (world.gravity / g).transpose() * x;
    const double extent = height.maxCoeff() - height.minCoeff() + world.spacing;
    speed = std::max(speed, std::sqrt(2 * g * extent));
  }
  in.max_speed = speed;
  in.wcsph_cfl = scene.wcsph.cfl;
  in.wcsph_cfl_dt = scene.wcsph.cfl * in.support_radius / (in.sound_speed + in.max_speed);
  in.output_interval = scene.output_interval;
  in.end_time = scene.end_time;
  in.density_tolerance = scene.ip.density_tolerance;
  return in;
}

bool same_step(double a, double b) { return std::fabs(a - b) <= 1e-9 * std::max(a, b); }

/// Sorted, without duplicates (relative 1e-9), every value checked positive and finite.
std::vector<double> clean_list(std::vector<double> values, const std::string& what) {
  for (double v : values)
    if (!(v > 0) || !std::isfinite(v))
      throw std::invalid_argument(what + ": expected positive numbers, got " + exact(v));
  std::sort(values.begin(), values.end());
  std::vector<double> out;
  for (double v : values)
    if (out.empty() || !same_step(out.back(), v)) out.push_back(v);
  return out;
}

}  // namespace

SweepInputs sweep_inputs(const Scene& scene) {
  return scene.dimension == 2 ? sweep_inputs_dim<2>(scene) : sweep_inputs_dim<3>(scene);
}

std::vector<double> default_ip_steps(double wcsph_cfl_dt, double output_interval) {
  if (!(output_interval > 0))
    throw std::invalid_argument("default_ip_steps: output interval must be positive");
  if (!(wcsph_cfl_dt > 0) || wcsph_cfl_dt >= output_interval)
    return {round_to_3_digits(output_interval)};
  const double span = output_interval / wcsph_cfl_dt;
  std::vector<double> steps;
  if (span > 81) {
    for (int k = 4; k >= 0; --k) steps.push_back(output_interval / std::pow(3.0, k));
  } else {
    const int n = span >= 16 ? 5 : std::max(2, static_cast<int>(std::floor(std::log2(span))) + 1);
    const double ratio = std::pow(span, 1.0 / (n - 1));
    for (int k = 0; k < n; ++k) steps.push_back(wcsph_cfl_dt * std::pow(ratio, k));
    steps.back() = output_interval;
  }
  for (double& h : steps) h = std::min(round_to_3_digits(h), output_interval);
  return clean_list(steps, "default_ip_steps");
}

namespace {

/// The variants of --solvers, in order, each once.
std::vector<SolverVariant> swept_variants(const std::vector<std::string>& solvers) {
  if (solvers.empty())
    throw std::invalid_argument("--solvers: expected one or more of " + known_compare_solvers());
  std::vector<SolverVariant> variants;
  std::set<std::string> seen;
  for (const std::string& s : solvers)
    if (seen.insert(s).second) variants.push_back(solver_variant(s));
  return variants;
}

void check_budget_and_reference_dt(const CompareOptions& options) {
  if (options.budget < 0 || !std::isfinite(options.budget))
    throw std::invalid_argument("--budget: expected a number of seconds >= 0, got " +
                                exact(options.budget));
  if (options.reference_dt < 0 || !std::isfinite(options.reference_dt))
    throw std::invalid_argument("--reference-dt: expected a positive step, got " +
                                exact(options.reference_dt));
  if (options.error_target < 0 || !std::isfinite(options.error_target))
    throw std::invalid_argument("--error-target: expected a positive error, got " +
                                exact(options.error_target));
}

/// Every value positive and finite, in the given order.
std::vector<double> checked_in_order(const std::vector<double>& values, const std::string& what) {
  for (double t : values)
    if (!(t > 0) || !std::isfinite(t))
      throw std::invalid_argument(what + ": expected positive numbers, got " + exact(t));
  return values;
}

/// The values each solver's accuracy knob is swept over, checked and with the defaults filled
/// in: IP steps (ascending) and density tolerances (in the given order), the CFL factors of
/// WCSPH and DFSPH, DFSPH's tolerances (empty: the scene's).
struct SweepKnobs {
  std::vector<double> dts, tolerances, cfls, dfsph_tolerances;
};

SweepKnobs sweep_knobs(const SweepInputs& in, const CompareOptions& options) {
  SweepKnobs knobs;
  knobs.dts = options.dts.empty() ? default_ip_steps(in.wcsph_cfl_dt, in.output_interval)
                                  : clean_list(options.dts, "--dts");
  // The run loop never steps past an output time: a larger step would run as the interval.
  for (double& h : knobs.dts) h = std::min(h, in.output_interval);
  knobs.dts = clean_list(knobs.dts, "--dts");
  knobs.tolerances = checked_in_order(options.tolerances, "--tolerances");
  if (knobs.tolerances.empty())
    knobs.tolerances = {in.density_tolerance, 10 * in.density_tolerance};
  knobs.cfls = clean_list(options.cfls.empty() ? std::vector<double>{0.1, 0.2, 0.4} : options.cfls,
                          "--cfls");
  knobs.dfsph_tolerances = checked_in_order(options.dfsph_tolerances, "--dfsph-tolerances");
  return knobs;
}

/// The part of a plan every solver's runs share.
PlannedRun planned(const SweepInputs& in, const SolverVariant& v, const std::string& name,
                   const std::string& series, double steps) {
  PlannedRun r;
  r.name = name;
  r.solver = v.name;
  r.registry_solver = v.registry_name;
  r.series = series;
  r.stiffness = "scene";
  r.sound_speed = in.sound_speed;
  r.bulk_modulus = in.bulk_modulus;
  r.spacing = in.spacing;
  r.particles = in.particles;
  // An IP step (a few Newton iterations, each a sparse factorization) costs some ten times
  // an explicit step: the ETA's prior until runs of the solver have been timed.
  r.work = in.particles * std::max(1.0, steps) * (v.registry_name == "ip" ? 10.0 : 1.0);
  r.overrides = v.overrides;
  return r;
}

const SolverVariant& plain_ip() { return solver_variants().front(); }

PlannedRun ip_run(const SweepInputs& in, const SolverVariant& v, double dt, double tolerance,
                  const std::string& name, const std::string& series) {
  PlannedRun r = planned(in, v, name, series, in.end_time / dt);
  r.dt = dt;
  r.density_tolerance = tolerance;
  r.setting = "h = " + g3(dt) + " s, tol " + g3(tolerance);
  r.overrides.push_back("solvers.ip.density_tolerance=" + exact(tolerance));
  return r;
}

std::string ip_run_name(const std::string& solver, double dt, double tolerance) {
  return solver + "_h" + g3(dt) + "_tol" + g3(tolerance);
}

/// Keeps the first run of each name (duplicate knob values would give duplicate folders).
std::vector<PlannedRun> unique_names(std::vector<PlannedRun> plan) {
  std::set<std::string> names;
  std::vector<PlannedRun> unique;
  for (PlannedRun& r : plan)
    if (names.insert(r.name).second) unique.push_back(std::move(r));
  return unique;
}

/// The indices a further (looser) tolerance runs at: the middle value of n and the next larger.
std::vector<int> loose_indices(int n) {
  std::vector<int> loose = {n / 2};
  if (std::min(n / 2 + 1, n - 1) != n / 2) loose.push_back(n / 2 + 1);
  return loose;
}

/// The first tolerance at every step; the further ones where the iterations pile up, at the
/// middle step and the next larger one (docs/design.md §2a: the tolerance trades compression
/// for iterations).
std::vector<PlannedRun> ip_runs(const SweepInputs& in, const SolverVariant& v,
                                const SweepKnobs& knobs) {
  const std::vector<double>& dts = knobs.dts;
  std::vector<PlannedRun> plan;
  for (std::size_t k = 0; k < knobs.tolerances.size(); ++k) {
    const double tolerance = knobs.tolerances[k];
    const std::string series = v.name + ", tol " + g3(tolerance);
    std::vector<int> steps = loose_indices(static_cast<int>(dts.size()));
    if (k == 0) {
      steps.clear();
      for (int i = 0; i < static_cast<int>(dts.size()); ++i) steps.push_back(i);
    }
    for (int i : steps)
      plan.push_back(
          ip_run(in, v, dts[i], tolerance, ip_run_name(v.name, dts[i], tolerance), series));
  }
  return unique_names(std::move(plan));
}

/// Marks the plain IP run at the reference step and the first tolerance as the reference, or,
/// if the plan has none, puts an extra IP run at that step first.
void add_reference(std::vector<PlannedRun>& plan, const SweepInputs& in, const SweepKnobs& knobs,
                   double reference_dt) {
  const double tolerance = knobs.tolerances.front();
  for (PlannedRun& r : plan) {
    if (r.solver == "ip" && same_step(r.dt, reference_dt) && r.density_tolerance == tolerance) {
      r.reference = true;
      return;
    }
  }
  PlannedRun r =
      ip_run(in, plain_ip(), reference_dt, tolerance,
             "ip_reference_h" + g3(reference_dt) + "_tol" + g3(tolerance), "ip reference");
  r.reference = true;
  plan.insert(plan.begin(), r);
}

/// WCSPH at the scene's stiffness and at the artificial sound speed c = 10 v_max (unless that
/// is within 1 % of the scene's c, or v_max = 0), each over the CFL factors.
std::vector<PlannedRun> wcsph_runs(const SweepInputs& in, const SolverVariant& v,
                                   const std::vector<double>& cfls) {
  struct Stiffness {
    std::string label, key;
    double sound_speed, override_speed;
  };
  std::vector<Stiffness> stiffnesses = {{"scene", "scene", in.sound_speed, 0.0}};
  const double artificial = 10 * in.max_speed;
  if (in.max_speed > 0 && std::fabs(artificial - in.sound_speed) > 0.01 * in.sound_speed)
    stiffnesses.push_back({"10 v_max", "10vmax", artificial, artificial});
  std::vector<PlannedRun> plan;
  for (const Stiffness& s : stiffnesses) {
    const std::string series =
        s.key == "scene" ? v.name + ", scene stiffness (c = " + g3(s.sound_speed) + " m/s)"
                         : v.name + ", c = 10 v_max = " + g3(s.sound_speed) + " m/s";
    const double cfl_step_unit = in.support_radius / (s.sound_speed + in.max_speed);
    for (double cfl : cfls) {
      PlannedRun r = planned(in, v, v.name + "_" + s.key + "_cfl" + g3(cfl), series,
                             in.end_time / (cfl * cfl_step_unit));
      r.stiffness = s.label;
      r.cfl = cfl;
      r.sound_speed = s.sound_speed;
      r.bulk_modulus = in.rest_density * s.sound_speed * s.sound_speed;
      r.setting = "λ = " + g3(cfl) +
                  (s.key == "scene" ? " at the scene's c = " : " at c = 10 v_max = ") +
                  g3(s.sound_speed) + " m/s";
      r.overrides.push_back("solvers.wcsph.cfl=" + exact(cfl));
      r.overrides.push_back("solvers.wcsph.sound_speed=" + exact(s.override_speed));
      plan.push_back(r);
    }
  }
  return plan;
}

/// DFSPH over the CFL factors at the first tolerance (the scene's when none is given), each
/// further tolerance at the middle factor and the next larger one. Its step bound has no
/// sound speed: h <= lambda r_s / v_max.
std::vector<PlannedRun> dfsph_runs(const SweepInputs& in, const SolverVariant& v,
                                   const SweepKnobs& knobs) {
  const std::vector<double>& cfls = knobs.cfls;
  std::vector<double> tolerances = knobs.dfsph_tolerances;
  if (tolerances.empty()) tolerances.push_back(std::numeric_limits<double>::quiet_NaN());
  std::vector<PlannedRun> plan;
  for (std::size_t k = 0; k < tolerances.size(); ++k) {
    const double tolerance = tolerances[k];
    const bool scene_tolerance = std::isnan(tolerance);
    const std::string tol = scene_tolerance ? std::string() : "_tol" + g3(tolerance);
    std::vector<int> indices = loose_indices(static_cast<int>(cfls.size()));
    if (k == 0) {
      indices.clear();
      for (int i = 0; i < static_cast<int>(cfls.size()); ++i) indices.push_back(i);
    }
    for (int i : indices) {
      const double step =
          in.max_speed > 0 ? cfls[i] * in.support_radius / in.max_speed : in.output_interval;
      PlannedRun r = planned(in, v, v.name + "_cfl" + g3(cfls[i]) + tol,
                             scene_tolerance ? v.name : v.name + ", tol " + g3(tolerance),
                             in.end_time / std::min(step, in.output_interval));
      r.cfl = cfls[i];
      r.density_tolerance = tolerance;
      r.setting = "λ = " + g3(cfls[i]) + (scene_tolerance ? "" : ", tol " + g3(tolerance));
      r.overrides.push_back("solvers.dfsph.cfl=" + exact(cfls[i]));
      if (!scene_tolerance)
        r.overrides.push_back("solvers.dfsph.density_tolerance=" + exact(tolerance));
      plan.push_back(r);
    }
  }
  return unique_names(std::move(plan));
}

/// A registry solver without a sweep of its own: one run at the scene's settings.
PlannedRun single_run(const SweepInputs& in, const SolverVariant& v) {
  PlannedRun r = planned(in, v, v.name, v.name, in.end_time / in.output_interval);
  r.setting = "the scene's settings";
  return r;
}

std::vector<PlannedRun> variant_runs(const SweepInputs& in, const SolverVariant& v,
                                     const SweepKnobs& knobs) {
  switch (v.sweep) {
    case SweepKind::ip:
      return ip_runs(in, v, knobs);
    case SweepKind::wcsph:
      return wcsph_runs(in, v, knobs.cfls);
    case SweepKind::dfsph:
      return dfsph_runs(in, v, knobs);
    case SweepKind::single:
      break;
  }
  return {single_run(in, v)};
}

}  // namespace

std::vector<PlannedRun> plan_compare(const SweepInputs& in, const CompareOptions& options) {
  const std::vector<SolverVariant> variants = swept_variants(options.solvers);
  check_budget_and_reference_dt(options);
  const SweepKnobs knobs = sweep_knobs(in, options);
  std::vector<PlannedRun> plan;
  for (const SolverVariant& v : variants) {
    const std::vector<PlannedRun> runs = variant_runs(in, v, knobs);
    plan.insert(plan.end(), runs.begin(), runs.end());
  }
  // The reference: the finest plain IP run, or an extra one at --reference-dt.
  add_reference(plan, in, knobs,
                options.reference_dt > 0 ? options.reference_dt : knobs.dts.front());
  return unique_names(std::move(plan));
}

std::vector<PlannedRun> plan_compare(const std::vector<ResolutionLevel>& levels,
                                     const CompareOptions& options) {
  std::vector<PlannedRun> plan;
  for (const ResolutionLevel& level : levels) {
    for (PlannedRun& r : plan_compare(level.inputs, options)) {
      if (!level.tag.empty()) {
        r.name = level.tag + "_" + r.name;
        r.series += ", " + level.label;
      }
      r.resolution = level.tag;
      r.particles_across = level.particles_across;
      r.overrides.insert(r.overrides.begin(), level.overrides.begin(), level.overrides.end());
      plan.push_back(std::move(r));
    }
  }
  return plan;
}

std::vector<ResolutionLevel> resolution_levels(const CompareOptions& options) {
  if (!options.resolutions.empty() && !options.spacings.empty())
    throw std::invalid_argument("--resolutions and --spacings: give one of them, not both");
  const Scene scene = load_scene(options.scene_path, options.overrides);
  const bool by_count = !options.resolutions.empty();
  std::vector<double> values = clean_list(by_count ? options.resolutions : options.spacings,
                                          by_count ? "--resolutions" : "--spacings");
  if (!by_count) std::reverse(values.begin(), values.end());  // coarse (large s) first
  std::vector<ResolutionLevel> levels;
  for (double value : values) {
    const double spacing = by_count ? spacing_for_resolution(scene, value) : value;
    ResolutionLevel level;
    level.tag = by_count ? "n" + g3(value) : "s" + g3(value);
    level.label = by_count ? "n = " + g3(value) : "s = " + g3(value) + " m";
    level.overrides = {spacing_override(spacing)};
    std::vector<std::string> overrides = options.overrides;
    overrides.push_back(level.overrides.front());
    const Scene refined = load_scene(options.scene_path, overrides);
    level.particles_across = particles_across(refined);
    level.inputs = sweep_inputs(refined);
    levels.push_back(std::move(level));
  }
  if (levels.empty()) {
    ResolutionLevel level;
    level.particles_across = particles_across(scene);
    level.inputs = sweep_inputs(scene);
    levels.push_back(std::move(level));
  }
  return levels;
}

}  // namespace ipsph
