#include "app/run.hpp"

#include <omp.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>

#include "app/output.hpp"
#include "app/vtu.hpp"
#include "app/scene_metrics.hpp"
#include "app/solver.hpp"
#include "scenes/build_world.hpp"
#include "scenes/scene_parser.hpp"

namespace ipsph {

std::string loaded_blas() {
  // The BLAS is chosen at load time (Debian's libblas.so.3 alternative): report the file.
  std::ifstream maps("/proc/self/maps");
  std::string line;
  while (std::getline(maps, line)) {
    const auto slash = line.find('/');
    if (slash == std::string::npos) continue;
    const std::filesystem::path path = line.substr(slash);
    const std::string file = path.filename().string();
    if (file.find("blas") != std::string::npos || file.find("mkl") != std::string::npos) {
      std::error_code ec;
      const auto real = std::filesystem::canonical(path, ec);
      return ec ? path.string() : real.string();
    }
  }
  return "unknown";
}

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

class Progress {
 public:
  explicit Progress(bool enabled) : enabled_(enabled && isatty(STDERR_FILENO)) {}
  void update(double t, double end, long steps, double wall) {
    if (!enabled_) return;
    const double now = wall;
    if (now - last_ < 0.2) return;
    last_ = now;
    const double eta = t > 0 ? wall * (end - t) / t : 0.0;
    std::fprintf(stderr, "\r  t = %.4f / %.4f s   steps %ld   wall %.1f s   ETA %.1f s   ", t, end,
                 steps, wall, eta);
    std::fflush(stderr);
  }
  void done() {
    if (enabled_) std::fprintf(stderr, "\n");
  }

 private:
  bool enabled_;
  double last_ = -1;
};

template <int Dim>
RunOutcome run_dim(const Scene& scene, const RunOptions& options) {
  const auto start = Clock::now();
  World<Dim> world = build_world<Dim>(scene);
  std::unique_ptr<Solver<Dim>> solver = make_solver<Dim>(options.solver, world, scene, options.dt);
  SceneMetrics<Dim> metrics(scene, world);

  const std::filesystem::path out(options.out_dir);
  std::filesystem::create_directories(out);
  FrameSeries frames(out);
  std::vector<std::string> columns = {"step", "time", "dt", "max_density_error",
                                      "mean_density_error", "max_speed", "penetrations",
                                      "wall_time_s"};
  for (const std::string& c : solver->extra_columns()) columns.push_back(c);
  StepsCsv csv(out, columns);

  nlohmann::json summary;
  summary["ipsph_version"] = IPSPH_VERSION;
  summary["scene"] = scene.file;
  summary["scene_name"] = scene.name;
  summary["solver"] = solver->name();
  summary["dimension"] = Dim;
  summary["particles"] = world.fluid.size();
  summary["boundary_samples"] = world.boundary.size();
  summary["particle_spacing"] = scene.particle_spacing;
  summary["support_radius"] = world.support_radius();
  summary["kernel"] = scene.kernel;
  summary["bulk_modulus"] = world.bulk_modulus;
  summary["threads"] = omp_get_max_threads();
  summary["blas"] = loaded_blas();

  std::vector<double> density, pressure;
  auto write_frame = [&](double t) {
    solver->fields(density, pressure);
    metrics.record(t, world, density, pressure);
    if (options.write_frames)
      frames.write_frame<Dim>(t, world.fluid.position, world.fluid.velocity, world.fluid.id,
                              density, pressure);
  };

  const double end_time = options.end_time > 0 ? options.end_time : scene.end_time;
  const double interval = scene.output_interval;
  Progress progress(!options.quiet);
  double t = 0, dt_min = std::numeric_limits<double>::infinity(), dt_max = 0;
  double max_error = 0, mean_error_sum = 0;
  long steps = 0, penetrations = 0;
  std::string status = "ok", message;
  bool finite = true;
  int frame = 0;
  write_frame(0.0);
  try {
    while (t < end_time * (1 - 1e-12)) {
      // Keep neighbour loops and matrices local as particles mix (ids follow the particles;
      // every solver recomputes its per-particle fields in the step that follows).
      if (scene.reorder_interval > 0 && steps > 0 && steps % scene.reorder_interval == 0)
        world.fluid.permute(morton_order<Dim>(world.fluid.position, world.support_radius()));
      const double next_output = std::min(end_time, (frame + 1) * interval);
      double dt = solver->preferred_dt(t);
      if (!(dt > 0) || !std::isfinite(dt)) {
        status = "failed";
        message = "the solver proposed a non-positive or non-finite step";
        break;
      }
      // Land exactly on output times; avoid a sliver step just before one.
      if (t + dt >= next_output - 1e-9 * interval) dt = next_output - t;
      else if (t + 1.5 * dt > next_output) dt = 0.5 * (next_output - t);
      const StepResult r = solver->step(t, dt);
      t = (t + dt >= next_output - 1e-12 * interval) ? next_output : t + dt;
      ++steps;
      dt_min = std::min(dt_min, dt);
      dt_max = std::max(dt_max, dt);
      max_error = std::max(max_error, r.max_density_error);
      mean_error_sum += r.mean_density_error;
      penetrations += r.penetrations;
      const double wall = seconds_since(start);
      std::vector<double> row = {static_cast<double>(steps), t, dt, r.max_density_error,
                                 r.mean_density_error, r.max_speed,
                                 static_cast<double>(r.penetrations), wall};
      row.insert(row.end(), r.extra.begin(), r.extra.end());
      csv.add_row(row);
      if (!r.finite) finite = false;
      if (r.failed || !r.finite) {
        status = "failed";
        message = r.message.empty() ? "non-finite particle state" : r.message;
        break;
      }
      if (t >= next_output) {
        ++frame;
        write_frame(t);
        csv.flush();
      }
      if (options.wall_time_budget > 0 && wall > options.wall_time_budget) {
        status = "over_budget";
        message = "stopped at t = " + std::to_string(t) + " s: wall-time budget of " +
                  std::to_string(options.wall_time_budget) + " s exceeded";
        break;
      }
      progress.update(t, end_time, steps, wall);
      if (options.on_step) options.on_step(t, end_time);
    }
  } catch (const std::exception& e) {
    status = "failed";
    message = e.what();
    finite = world.fluid.position.allFinite() && world.fluid.velocity.allFinite();
  }
  progress.done();
  csv.flush();

  summary["status"] = status;
  summary["message"] = message;
  summary["finite"] = finite;
  summary["steps"] = steps;
  summary["simulated_time"] = t;
  summary["end_time"] = end_time;
  summary["wall_time_s"] = seconds_since(start);
  summary["dt_min"] = finite_or_null(steps > 0 ? dt_min : 0.0);
  summary["dt_max"] = dt_max;
  summary["penetrations"] = penetrations;
  summary["max_density_error"] = finite_or_null(max_error);
  summary["mean_density_error"] = finite_or_null(steps > 0 ? mean_error_sum / steps : 0.0);
  summary["metrics"] = status == "failed" && !finite ? nlohmann::json::object()
                                                      : metrics.finish(t, world);
  solver->add_summary(summary);
  write_json_atomic(out / "summary.json", summary);

  RunOutcome outcome;
  outcome.summary = summary;
  outcome.exit_code = status == "failed" ? exit_failed : exit_ok;
  return outcome;
}

}  // namespace

RunOutcome run_scene(const RunOptions& options) {
  Scene scene = load_scene(options.scene_path, options.overrides);
  if (options.threads > 0) omp_set_num_threads(options.threads);
  if (scene.dimension == 2) return run_dim<2>(scene, options);
  return run_dim<3>(scene, options);
}

}  // namespace ipsph
