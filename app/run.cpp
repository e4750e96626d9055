#include "app/run.hpp"

#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "app/output.hpp"
#include "app/vtu.hpp"
#include "app/scene_metrics.hpp"
#include "solvers/solver.hpp"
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

/// What the step loop keeps count of: the time, the step statistics of summary.json, how the
/// run ended and the output times reached.
struct RunTally {
  double t = 0;
  double dt_min = std::numeric_limits<double>::infinity(), dt_max = 0;
  double max_error = 0, mean_error_sum = 0;
  long steps = 0, penetrations = 0;
  std::string status = "ok", message;
  bool finite = true;
  int frame = 0;  // output times reached after t = 0

  void add_step(double dt, const StepResult& r) {
    ++steps;
    dt_min = std::min(dt_min, dt);
    dt_max = std::max(dt_max, dt);
    max_error = std::max(max_error, r.max_density_error);
    mean_error_sum += r.mean_density_error;
    penetrations += r.penetrations;
  }
  void stop(std::string why_status, std::string why) {
    status = std::move(why_status);
    message = std::move(why);
  }
};

/// Creates the output folder (an error names it) and returns it.
const std::filesystem::path& created_folder(const std::filesystem::path& folder) {
  std::filesystem::create_directories(folder);
  return folder;
}

template <int Dim>
std::vector<std::string> steps_columns(const Solver<Dim>& solver) {
  std::vector<std::string> columns = {
      "step",      "time",         "dt",         "max_density_error", "mean_density_error",
      "max_speed", "penetrations", "wall_time_s"};
  for (const std::string& c : solver.extra_columns()) columns.push_back(c);
  return columns;
}

/// One run of a scene: set up from the scene (world, solver, metrics, output folder), then
/// the step loop, then summary.json. Holds the world the solver refers to: not movable.
template <int Dim>
class SceneRun {
 public:
  SceneRun(const Scene& scene, const RunOptions& options)
      : scene_(scene),
        options_(options),
        start_(Clock::now()),
        world_(build_world<Dim>(scene)),
        solver_(make_solver<Dim>(options.solver, world_, scene, options.dt)),
        metrics_(scene, world_),
        out_(options.out_dir),
        frames_(created_folder(out_)),
        csv_(out_, steps_columns(*solver_)),
        end_time_(options.end_time > 0 ? options.end_time : scene.end_time) {}
  SceneRun(const SceneRun&) = delete;
  SceneRun& operator=(const SceneRun&) = delete;

  RunOutcome run() {
    nlohmann::json summary = summary_header();
    write_frame(0.0);
    step_loop();
    csv_.flush();
    add_results(summary);
    solver_->write_files(out_.string());
    write_json_atomic(out_ / "summary.json", summary);
    RunOutcome outcome;
    outcome.summary = summary;
    outcome.exit_code = tally_.status == "failed" ? exit_failed : exit_ok;
    return outcome;
  }

 private:
  nlohmann::json summary_header() const {
    nlohmann::json summary;
    summary["ipsph_version"] = IPSPH_VERSION;
    summary["scene"] = scene_.file;
    summary["scene_name"] = scene_.name;
    summary["solver"] = solver_->name();
    summary["dimension"] = Dim;
    summary["particles"] = world_.fluid.size();
    summary["boundary_samples"] = world_.boundary.size();
    summary["particle_spacing"] = scene_.particle_spacing;
    summary["support_radius"] = world_.support_radius();
    summary["kernel"] = scene_.kernel;
    summary["bulk_modulus"] = world_.bulk_modulus;
    summary["threads"] = omp_get_max_threads();
    summary["blas"] = loaded_blas();
    return summary;
  }

  /// The fields of the current state into the metrics and (unless --no-frames) a frame.
  void write_frame(double t) {
    solver_->fields(density_, pressure_);
    metrics_.record(t, world_, density_, pressure_);
    if (options_.write_frames)
      frames_.write_frame<Dim>(t, world_.fluid.position, world_.fluid.velocity, world_.fluid.id,
                               density_, pressure_);
  }

  /// Steps to the end time unless a step fails or the budget runs out; an exception stops
  /// the run as failed (its state is reported, not thrown).
  void step_loop() {
    Progress progress(!options_.quiet);
    try {
      while (tally_.t < end_time_ * (1 - 1e-12))
        if (!advance(progress)) break;
    } catch (const std::exception& e) {
      tally_.stop("failed", e.what());
      tally_.finite = world_.fluid.position.allFinite() && world_.fluid.velocity.allFinite();
    }
    progress.done();
  }

  /// The solver's step from t, shortened to land exactly on the next output time; nothing if
  /// the solver proposes no usable step.
  std::optional<double> step_towards(double next_output) {
    const double interval = scene_.output_interval;
    const double t = tally_.t;
    double dt = solver_->preferred_dt(t);
    if (!(dt > 0) || !std::isfinite(dt)) return std::nullopt;
    // Land exactly on output times; avoid a sliver step just before one.
    if (t + dt >= next_output - 1e-9 * interval)
      dt = next_output - t;
    else if (t + 1.5 * dt > next_output)
      dt = 0.5 * (next_output - t);
    return dt;
  }

  /// One step, its row of steps.csv, and the frame when it reaches an output time. Returns
  /// false when the run stops (failed step or over budget).
  bool advance(Progress& progress) {
    // Keep neighbour loops and matrices local as particles mix (ids follow the particles;
    // every solver recomputes its per-particle fields in the step that follows).
    const long steps = tally_.steps;
    if (scene_.reorder_interval > 0 && steps > 0 && steps % scene_.reorder_interval == 0)
      world_.fluid.permute(morton_order<Dim>(world_.fluid.position, world_.support_radius()));
    const double interval = scene_.output_interval;
    const double next_output = std::min(end_time_, (tally_.frame + 1) * interval);
    const std::optional<double> step = step_towards(next_output);
    if (!step) {
      tally_.stop("failed", "the solver proposed a non-positive or non-finite step");
      return false;
    }
    const double dt = *step;
    const StepResult r = solver_->step(tally_.t, dt);
    double& t = tally_.t;
    t = (t + dt >= next_output - 1e-12 * interval) ? next_output : t + dt;
    tally_.add_step(dt, r);
    const double wall = seconds_since(start_);
    std::vector<double> row = {static_cast<double>(tally_.steps),
                               t,
                               dt,
                               r.max_density_error,
                               r.mean_density_error,
                               r.max_speed,
                               static_cast<double>(r.penetrations),
                               wall};
    row.insert(row.end(), r.extra.begin(), r.extra.end());
    csv_.add_row(row);
    if (!r.finite) tally_.finite = false;
    if (r.failed || !r.finite) {
      tally_.stop("failed", r.message.empty() ? "non-finite particle state" : r.message);
      return false;
    }
    if (t >= next_output) {
      ++tally_.frame;
      write_frame(t);
      csv_.flush();
    }
    if (options_.wall_time_budget > 0 && wall > options_.wall_time_budget) {
      tally_.stop("over_budget", "stopped at t = " + std::to_string(t) +
                                     " s: wall-time budget of " +
                                     std::to_string(options_.wall_time_budget) + " s exceeded");
      return false;
    }
    progress.update(t, end_time_, tally_.steps, wall);
    if (options_.on_step) options_.on_step(t, end_time_);
    return true;
  }

  /// The run's outcome, the tallies, the scene metrics and the solver's own figures.
  void add_results(nlohmann::json& summary) {
    const RunTally& y = tally_;
    summary["status"] = y.status;
    summary["message"] = y.message;
    summary["finite"] = y.finite;
    summary["steps"] = y.steps;
    summary["simulated_time"] = y.t;
    summary["end_time"] = end_time_;
    summary["wall_time_s"] = seconds_since(start_);
    summary["dt_min"] = finite_or_null(y.steps > 0 ? y.dt_min : 0.0);
    summary["dt_max"] = y.dt_max;
    summary["penetrations"] = y.penetrations;
    summary["max_density_error"] = finite_or_null(y.max_error);
    summary["mean_density_error"] = finite_or_null(y.steps > 0 ? y.mean_error_sum / y.steps : 0.0);
    summary["metrics"] =
        y.status == "failed" && !y.finite ? nlohmann::json::object() : metrics_.finish(y.t, world_);
    solver_->add_summary(summary);
  }

  const Scene& scene_;
  const RunOptions& options_;
  const Clock::time_point start_;
  World<Dim> world_;
  std::unique_ptr<Solver<Dim>> solver_;
  SceneMetrics<Dim> metrics_;
  const std::filesystem::path out_;
  FrameSeries frames_;
  StepsCsv csv_;
  const double end_time_;
  std::vector<double> density_, pressure_;
  RunTally tally_;
};

template <int Dim>
RunOutcome run_dim(const Scene& scene, const RunOptions& options) {
  SceneRun<Dim> run(scene, options);
  return run.run();
}

}  // namespace

RunOutcome run_scene(const RunOptions& options) {
  Scene scene = load_scene(options.scene_path, options.overrides);
  if (options.threads > 0) omp_set_num_threads(options.threads);
  if (scene.dimension == 2) return run_dim<2>(scene, options);
  return run_dim<3>(scene, options);
}

}  // namespace ipsph
