#include "app/compare_plan.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>

#include "app/text_format.hpp"
#include "scenes/build_world.hpp"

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

/// The solvers a sweep runs.
struct SweptSolvers {
  bool ip = false, wcsph = false;
};

SweptSolvers swept_solvers(const std::vector<std::string>& solvers) {
  if (solvers.empty()) throw std::invalid_argument("--solvers: expected ip, wcsph or both");
  SweptSolvers swept;
  for (const std::string& s : solvers) {
    if (s == "ip")
      swept.ip = true;
    else if (s == "wcsph")
      swept.wcsph = true;
    else
      throw std::invalid_argument("--solvers: unknown solver '" + s + "' (expected ip or wcsph)");
  }
  return swept;
}

void check_budget_and_reference_dt(const CompareOptions& options) {
  if (options.budget < 0 || !std::isfinite(options.budget))
    throw std::invalid_argument("--budget: expected a number of seconds >= 0, got " +
                                exact(options.budget));
  if (options.reference_dt < 0 || !std::isfinite(options.reference_dt))
    throw std::invalid_argument("--reference-dt: expected a positive step, got " +
                                exact(options.reference_dt));
}

/// The values each solver's accuracy knob is swept over, checked and with the defaults filled
/// in: IP steps (ascending) and density tolerances (in the given order), WCSPH CFL factors.
struct SweepKnobs {
  std::vector<double> dts, tolerances, cfls;
};

SweepKnobs sweep_knobs(const SweepInputs& in, const CompareOptions& options) {
  SweepKnobs knobs;
  knobs.dts = options.dts.empty() ? default_ip_steps(in.wcsph_cfl_dt, in.output_interval)
                                  : clean_list(options.dts, "--dts");
  // The run loop never steps past an output time: a larger step would run as the interval.
  for (double& h : knobs.dts) h = std::min(h, in.output_interval);
  knobs.dts = clean_list(knobs.dts, "--dts");
  knobs.tolerances = options.tolerances;
  if (knobs.tolerances.empty())
    knobs.tolerances = {in.density_tolerance, 10 * in.density_tolerance};
  for (double t : knobs.tolerances)
    if (!(t > 0) || !std::isfinite(t))
      throw std::invalid_argument("--tolerances: expected positive numbers, got " + exact(t));
  knobs.cfls = clean_list(options.cfls.empty() ? std::vector<double>{0.1, 0.2, 0.4} : options.cfls,
                          "--cfls");
  return knobs;
}

PlannedRun ip_run(const SweepInputs& in, double dt, double tolerance, const std::string& name,
                  const std::string& series) {
  PlannedRun r;
  r.name = name;
  r.solver = "ip";
  r.series = series;
  r.stiffness = "scene";
  r.dt = dt;
  r.density_tolerance = tolerance;
  r.sound_speed = in.sound_speed;
  r.bulk_modulus = in.bulk_modulus;
  r.overrides = {"solvers.ip.density_tolerance=" + exact(tolerance)};
  return r;
}

std::string ip_run_name(double dt, double tolerance) {
  return "ip_h" + g3(dt) + "_tol" + g3(tolerance);
}

/// The first tolerance at every step; the further ones where the iterations pile up, at the
/// middle step and the next larger one (docs/design.md §2a: the tolerance trades compression
/// for iterations).
std::vector<PlannedRun> ip_runs(const SweepInputs& in, const SweepKnobs& knobs) {
  const std::vector<double>& dts = knobs.dts;
  const int n = static_cast<int>(dts.size());
  std::vector<int> loose_steps = {n / 2};
  if (std::min(n / 2 + 1, n - 1) != n / 2) loose_steps.push_back(n / 2 + 1);
  std::vector<PlannedRun> plan;
  for (std::size_t k = 0; k < knobs.tolerances.size(); ++k) {
    const double tolerance = knobs.tolerances[k];
    const std::string series = "ip, tol " + g3(tolerance);
    if (k == 0) {
      for (double h : dts)
        plan.push_back(ip_run(in, h, tolerance, ip_run_name(h, tolerance), series));
    } else {
      for (int i : loose_steps)
        plan.push_back(ip_run(in, dts[i], tolerance, ip_run_name(dts[i], tolerance), series));
    }
  }
  // Duplicate tolerances would give duplicate folders: keep the first of each name.
  std::set<std::string> names;
  std::vector<PlannedRun> unique;
  for (PlannedRun& r : plan)
    if (names.insert(r.name).second) unique.push_back(std::move(r));
  return unique;
}

/// Marks the IP run at the reference step and the first tolerance as the reference, or, if
/// the plan has none, puts an extra IP run at that step first.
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
      ip_run(in, reference_dt, tolerance,
             "ip_reference_h" + g3(reference_dt) + "_tol" + g3(tolerance), "ip reference");
  r.reference = true;
  plan.insert(plan.begin(), r);
}

/// WCSPH at the scene's stiffness and at the artificial sound speed c = 10 v_max (unless that
/// is within 1 % of the scene's c, or v_max = 0), each over the CFL factors.
std::vector<PlannedRun> wcsph_runs(const SweepInputs& in, const std::vector<double>& cfls) {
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
    const std::string series = s.key == "scene"
                                   ? "wcsph, scene stiffness (c = " + g3(s.sound_speed) + " m/s)"
                                   : "wcsph, c = 10 v_max = " + g3(s.sound_speed) + " m/s";
    for (double cfl : cfls) {
      PlannedRun r;
      r.name = "wcsph_" + s.key + "_cfl" + g3(cfl);
      r.solver = "wcsph";
      r.series = series;
      r.stiffness = s.label;
      r.cfl = cfl;
      r.sound_speed = s.sound_speed;
      r.bulk_modulus = in.rest_density * s.sound_speed * s.sound_speed;
      r.overrides = {"solvers.wcsph.cfl=" + exact(cfl),
                     "solvers.wcsph.sound_speed=" + exact(s.override_speed)};
      plan.push_back(r);
    }
  }
  return plan;
}

}  // namespace

std::vector<PlannedRun> plan_compare(const SweepInputs& in, const CompareOptions& options) {
  const SweptSolvers solvers = swept_solvers(options.solvers);
  check_budget_and_reference_dt(options);
  const SweepKnobs knobs = sweep_knobs(in, options);
  std::vector<PlannedRun> plan;
  if (solvers.ip) plan = ip_runs(in, knobs);
  // The reference: the finest IP run, or an extra one at --reference-dt.
  add_reference(plan, in, knobs,
                options.reference_dt > 0 ? options.reference_dt : knobs.dts.front());
  if (solvers.wcsph) {
    const std::vector<PlannedRun> wcsph = wcsph_runs(in, knobs.cfls);
    plan.insert(plan.end(), wcsph.begin(), wcsph.end());
  }
  return plan;
}

}  // namespace ipsph
