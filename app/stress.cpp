#include "app/stress.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "app/output.hpp"
#include "app/stress_report.hpp"
#include "scenes/scene_parser.hpp"
#include "solvers/solver.hpp"

namespace ipsph {

namespace fs = std::filesystem;

namespace {

const double nan_value = std::nan("");

/// The matrix: bulk moduli and steps with the labels of case names and tables.
const std::vector<std::pair<double, const char*>> matrix_moduli = {
    {1e5, "1e5"}, {1e7, "1e7"}, {2.2e9, "2.2e9"}, {1e12, "1e12"}};
const std::vector<std::pair<double, const char*>> matrix_steps = {
    {1e-4, "1e-4"}, {1e-3, "1e-3"}, {1e-2, "1e-2"}, {4e-2, "4e-2"}};

std::string exact(double x) {
  char buffer[40];
  std::snprintf(buffer, sizeof buffer, "%.17g", x);
  return buffer;
}

bool has_moving_collider(const Scene& scene) {
  for (const ColliderSpec& c : scene.colliders)
    for (double v : c.velocity)
      if (v != 0) return true;
  return false;
}

/// The κ × h cells of one solver on the dam break: the IP step is --dt, the others' a cap.
void plan_matrix(const StressOptions& options, const std::string& solver,
                 std::vector<StressCase>& cases) {
  const std::string scene = std::string(IPSPH_SOURCE_DIR) + "/scenes/dam_break_2d.json";
  const Scene base = load_scene(scene, {});
  for (const auto& [kappa, kappa_label] : matrix_moduli) {
    for (const auto& [h, h_label] : matrix_steps) {
      StressCase c;
      c.solver = solver;
      c.group = "matrix";
      c.name = std::string("matrix_k") + kappa_label + "_h" + h_label;
      c.scene = scene;
      c.bulk_modulus = kappa;
      c.step = h;
      c.budget = options.quick ? 2.0 : 30.0;
      c.arguments = {
          "--set",      "fluid.bulk_modulus=" + exact(kappa),
          "--set",      std::string("particle_spacing=") + (options.quick ? "0.01143" : "0.005715"),
          "--set",      "output_interval=" + exact(std::max(base.output_interval, h)),
          "--end-time", options.quick ? "0.1" : "0.3"};
      if (solver == "ip") {
        c.arguments.insert(c.arguments.end(), {"--dt", exact(h)});
      } else {
        // The CFL-stepping solvers sub-step within the budget; the matrix step caps theirs.
        c.arguments.insert(c.arguments.end(),
                           {"--set", "solvers." + solver + ".max_dt=" + exact(h)});
      }
      cases.push_back(c);
    }
  }
}

void plan_extreme(const StressOptions& options, const std::string& solver,
                  std::vector<StressCase>& cases) {
  const fs::path folder = fs::path(IPSPH_SOURCE_DIR) / "scenes" / "extreme";
  std::vector<fs::path> files;
  for (const fs::directory_entry& e : fs::directory_iterator(folder))
    if (e.path().extension() == ".json") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  for (const fs::path& file : files) {
    const Scene scene = load_scene(file.string(), {});
    StressCase c;
    c.solver = solver;
    c.group = "extreme";
    c.name = file.stem().string();
    c.scene = file.string();
    c.moving_collider = has_moving_collider(scene);
    c.budget = options.quick ? 4.0 : 120.0;
    if (options.quick) c.arguments = {"--end-time", exact(0.5 * scene.end_time)};
    cases.push_back(c);
  }
}

/// A number of summary.json, NaN when absent or null.
double number(const nlohmann::json& s, const char* key) {
  return s.contains(key) && s[key].is_number() ? s[key].get<double>() : nan_value;
}

/// The figures of steps.csv: the largest step-to-step energy increase and the worst margin.
void measure_steps(const fs::path& csv, StressResult& r) {
  const SteppedColumns table = read_steps_csv(csv);
  const std::vector<double>* total = table.column("total_energy");
  const std::vector<double>* kinetic = table.column("kinetic_energy");
  r.energy_increase = r.energy_increase_rel = nan_value;
  if (total && kinetic && !r.c.moving_collider && !total->empty()) {
    double increase = 0, lo = (*total)[0], hi = (*total)[0], k_max = 0;
    for (std::size_t k = 0; k < total->size(); ++k) {
      if (!std::isfinite((*total)[k])) continue;
      if (k > 0 && std::isfinite((*total)[k - 1]))
        increase = std::max(increase, (*total)[k] - (*total)[k - 1]);
      lo = std::min(lo, (*total)[k]), hi = std::max(hi, (*total)[k]);
      if (std::isfinite((*kinetic)[k])) k_max = std::max(k_max, (*kinetic)[k]);
    }
    r.energy_increase = increase;
    const double scale = std::max(k_max, hi - lo);
    r.energy_increase_rel = scale > 0 ? increase / scale : 0.0;
  }
  if (std::isnan(r.energy_margin))
    if (const std::vector<double>* margin = table.column("energy_margin"))
      for (double m : *margin)
        if (std::isfinite(m))
          r.energy_margin = std::isnan(r.energy_margin) ? m : std::min(r.energy_margin, m);
}

/// The result of a case from its child's end and its folder.
StressResult measure(const StressCase& c, const ChildEnd& end, const fs::path& folder) {
  StressResult r;
  r.c = c;
  r.exit_code = end.exit_code;
  r.energy_margin = nan_value;
  if (end.timed_out || end.signal != 0) {
    r.status = end.timed_out ? "hung" : "crashed";
    r.message = end.timed_out ? "killed after the timeout"
                              : "ended by signal " + std::to_string(end.signal);
    return r;
  }
  std::ifstream in(folder / "summary.json");
  const nlohmann::json s = nlohmann::json::parse(in, nullptr, false);
  if (s.is_discarded() || !s.is_object()) {
    r.status = "no_summary";
    r.message =
        "exit status " + std::to_string(end.exit_code) + " and no summary.json (see log.txt)";
    return r;
  }
  r.status = s.value("status", "");
  r.message = s.value("message", "");
  r.finite = s.value("finite", false);
  r.penetrations = s.value("penetrations", 0L);
  r.max_compression = number(s, "max_density_error");
  r.mean_compression = number(s, "mean_density_error");
  r.energy_margin = number(s, "energy_inequality_worst_margin");
  if (s.contains("energy_check") && s["energy_check"].is_object()) {
    const nlohmann::json& check = s["energy_check"];
    r.energy_margin = number(check, "worst_margin");
    if (check.contains("violations")) r.energy_violations = check["violations"].get<long>();
  }
  r.newton_mean = number(s, "newton_iterations_mean");
  r.newton_max = number(s, "newton_iterations_max");
  r.cap_hits = s.value("iteration_cap_hits", 0L);
  r.steps = s.value("steps", 0L);
  r.simulated_time = number(s, "simulated_time");
  r.end_time = number(s, "end_time");
  r.wall_time = number(s, "wall_time_s");
  measure_steps(folder / "steps.csv", r);
  return r;
}

StressResult run_case(const StressCase& c, const StressOptions& options, const fs::path& runs) {
  const fs::path folder = runs / (c.solver + "_" + c.name);
  fs::create_directories(folder);
  std::vector<std::string> argv = {
      options.executable, "run",     c.scene,       "--solver",       c.solver,   "--out",
      folder.string(),    "--quiet", "--no-frames", "--track-energy", "--budget", exact(c.budget)};
  if (options.threads > 0) argv.insert(argv.end(), {"--threads", std::to_string(options.threads)});
  argv.insert(argv.end(), c.arguments.begin(), c.arguments.end());
  // The budget is checked between steps: allow one long step past it before calling it a hang.
  const ChildEnd end = run_child(argv, folder / "log.txt", 2 * c.budget + 30);
  StressResult r = measure(c, end, folder);
  r.violation = contract_violation(r);
  return r;
}

}  // namespace

std::vector<StressCase> plan_stress(const StressOptions& options) {
  std::vector<std::string> solvers = options.solvers.empty() ? solver_names() : options.solvers;
  std::vector<StressCase> cases;
  for (const std::string& solver : solvers) {
    plan_matrix(options, solver, cases);
    plan_extreme(options, solver, cases);
  }
  if (!options.only.empty())
    cases.erase(std::remove_if(cases.begin(), cases.end(),
                               [&](const StressCase& c) {
                                 return c.name.find(options.only) == std::string::npos;
                               }),
                cases.end());
  return cases;
}

std::string contract_violation(const StressResult& r) {
  if (r.status == "crashed" || r.status == "hung" || r.status == "no_summary")
    return r.status + ": " + r.message;
  if (r.c.solver != "ip") return "";
  if (!r.finite) return "a non-finite state";
  if (r.penetrations != 0) return std::to_string(r.penetrations) + " penetrations";
  if (r.status != "ok" && r.status != "degraded" && r.status != "over_budget")
    return "status " + r.status + ": " + r.message;
  if (r.cap_hits > 0 && r.status == "ok") return "cap hits reported as ok";
  if (r.energy_violations > 0)
    return "the energy inequality broken at " + std::to_string(r.energy_violations) +
           " steps (worst margin " + exact(r.energy_margin) + ")";
  return "";
}

int run_stress(const StressOptions& options, std::vector<StressResult>* results_out) {
  if (options.out_dir.empty()) throw std::invalid_argument("stress: --out is required");
  const std::vector<StressCase> cases = plan_stress(options);
  const fs::path out = options.out_dir;
  fs::create_directories(out / "runs");
  std::vector<StressResult> results;
  const auto start = std::chrono::steady_clock::now();
  for (std::size_t k = 0; k < cases.size(); ++k) {
    results.push_back(run_case(cases[k], options, out / "runs"));
    const StressResult& r = results.back();
    if (!options.quiet)
      std::fprintf(stderr, "[%zu/%zu] %-6s %-28s %-12s %6.1f s%s%s\n", k + 1, cases.size(),
                   r.c.solver.c_str(), r.c.name.c_str(), r.status.c_str(),
                   std::isfinite(r.wall_time) ? r.wall_time : 0.0,
                   r.violation.empty() ? "" : "  VIOLATION: ", r.violation.c_str());
  }
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  write_stress_report(out, results, options.quick, wall, options.plot);
  if (results_out) *results_out = results;
  for (const StressResult& r : results)
    if (!r.violation.empty()) return 3;
  return 0;
}

}  // namespace ipsph
