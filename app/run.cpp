#include "app/run.hpp"

#include <dlfcn.h>

#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "app/checkpoint.hpp"
#include "app/output.hpp"
#include "app/run_support.hpp"
#include "app/run_tally.hpp"
#include "app/thread_policy.hpp"
#include "app/scene_metrics.hpp"
#include "app/vtu.hpp"
#include "scenes/build_world.hpp"
#include "scenes/scene_parser.hpp"
#include "solvers/solver.hpp"

namespace ipsph {

namespace {
/// The file behind `path`, symbolic links resolved where that works.
std::string real_file(const std::filesystem::path& path) {
  std::error_code ec;
  const auto real = std::filesystem::canonical(path, ec);
  return ec ? path.string() : real.string();
}
}  // namespace

std::string loaded_blas() {
  // The BLAS is chosen at load time (Debian's libblas.so.3 alternative, or a preloaded one):
  // report the file that CHOLMOD's dgemm_ binds to, the first definition in the global scope.
  // Several BLAS files can be mapped at once (OpenBLAS is also linked for its thread control),
  // so the first mapped one is not necessarily it.
  if (void* symbol = dlsym(RTLD_DEFAULT, "dgemm_")) {
    Dl_info info{};
    if (dladdr(symbol, &info) != 0 && info.dli_fname != nullptr && info.dli_fname[0] != '\0')
      return real_file(info.dli_fname);
  }
  std::ifstream maps("/proc/self/maps");
  std::string line;
  while (std::getline(maps, line)) {
    const auto slash = line.find('/');
    if (slash == std::string::npos) continue;
    const std::filesystem::path path = line.substr(slash);
    const std::string file = path.filename().string();
    if (file.find("blas") != std::string::npos || file.find("mkl") != std::string::npos)
      return real_file(path);
  }
  return "unknown";
}

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

const char* signal_name(int signal_number) {
  return signal_number == SIGINT ? "SIGINT" : signal_number == SIGTERM ? "SIGTERM" : "a signal";
}

template <int Dim>
std::vector<std::string> steps_columns(const Solver<Dim>& solver, bool track_energy) {
  std::vector<std::string> columns = {
      "step",      "time",         "dt",         "max_density_error", "mean_density_error",
      "max_speed", "penetrations", "wall_time_s"};
  for (const std::string& c : solver.extra_columns()) columns.push_back(c);
  if (track_energy) {
    columns.push_back("kinetic_energy");
    columns.push_back("total_energy");
  }
  return columns;
}

/// Kinetic and total energy (kinetic + gravity + bulk, see RunOptions::track_energy).
template <int Dim>
std::pair<double, double> fluid_energy(const World<Dim>& world,
                                       const std::vector<double>& density) {
  const FluidParticles<Dim>& f = world.fluid;
  const double kinetic = 0.5 * f.mass * f.velocity.squaredNorm();
  double gravity = 0, bulk = 0;
  for (int i = 0; i < f.size(); ++i) {
    gravity -= f.mass * world.gravity.dot(f.position.col(i));
    const double e = i < static_cast<int>(density.size())
                         ? std::min(world.rest_density / density[i] - 1.0, 0.0)
                         : 0.0;
    bulk += 0.5 * f.rest_volume * world.bulk_modulus * e * e;
  }
  return {kinetic, kinetic + gravity + bulk};
}

/// Removes an earlier run's files from `folder` (not when resuming) and creates it; says on
/// stderr what it removed. Returns how many files.
long prepare_folder(const std::filesystem::path& folder, const RunOptions& options) {
  long removed = 0;
  if (!options.resume) {
    removed = static_cast<long>(clear_run_outputs(folder).size());
    if (removed > 0 && !options.quiet)
      std::fprintf(stderr, "note: removed %ld files of an earlier run from %s\n", removed,
                   folder.c_str());
  }
  std::filesystem::create_directories(folder);
  return removed;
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
        cleared_(prepare_folder(out_, options)),
        frames_(out_),
        csv_(out_, steps_columns(*solver_, options.track_energy)),
        end_time_(options.end_time > 0 ? options.end_time : scene.end_time),
        newton_column_(column_index("newton_iterations")) {}
  SceneRun(const SceneRun&) = delete;
  SceneRun& operator=(const SceneRun&) = delete;

  /// Continues from a checkpoint (read_checkpoint) instead of t = 0.
  void restore(const nlohmann::json& state) {
    const nlohmann::json& w = state.at("world");
    const int n = world_.fluid.size();
    world_.fluid.position = points_from_json<Dim>(w.at("position"), n);
    world_.fluid.velocity = points_from_json<Dim>(w.at("velocity"), n);
    world_.fluid.id = w.at("id").get<std::vector<int>>();
    solver_->load_state(state.at("solver"));
    metrics_.load_state(state.at("metrics"));
    csv_.restore(state.at("steps_csv").get<std::string>(), state.at("steps_csv_rows").get<int>());
    std::vector<FrameSeries::Frame> frames;
    for (const nlohmann::json& f : state.at("frames")) frames.push_back({f.at(0), f.at(1)});
    frames_.restore(frames);
    tally_.from_json(state.at("tally"));
    wall_before_ = state.at("wall_time_s").get<double>();
    next_checkpoint_ = state.at("next_checkpoint").get<double>();
    resumed_from_ = tally_.t;
  }

  RunOutcome run() {
    // The signal flag is not reset: after Ctrl-C, the further runs of a sweep (ipsph compare)
    // end as interrupted at once instead of starting over.
    InterruptGuard guard;
    nlohmann::json summary = summary_header();
    if (!resumed_from_) guarded("writing the first frame", [&] { write_frame(0.0); });
    if (tally_.status == "ok") step_loop();
    guarded("writing steps.csv", [&] { csv_.flush(); });
    add_results(summary);
    solver_->write_files(out_.string());
    write_json_atomic(out_ / "summary.json", summary);
    RunOutcome outcome;
    outcome.summary = summary;
    if (tally_.status == "failed") outcome.exit_code = exit_failed;
    if (tally_.status == "interrupted") outcome.exit_code = exit_interrupted + interrupt_;
    return outcome;
  }

 private:
  int column_index(const std::string& name) const {
    const auto& c = csv_.columns();
    const auto it = std::find(c.begin(), c.end(), name);
    return it == c.end() ? -1 : static_cast<int>(it - c.begin());
  }

  double wall() const { return wall_before_ + seconds_since(start_); }

  /// Runs `write`; a failure stops the run as failed with the reason (unless it has already
  /// failed: the first reason stands).
  template <class Write>
  void guarded(const char* what, Write write) {
    try {
      write();
    } catch (const std::exception& e) {
      if (tally_.status != "failed") tally_.stop("failed", std::string(what) + ": " + e.what());
    }
  }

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
    summary["omp_wait"] = omp_wait_settings();
    summary["runtime_environment"] = runtime_environment();
    if (!thread_choice().empty()) summary["thread_choice"] = thread_choice();
    summary["blas"] = loaded_blas();
    summary["cleared_earlier_outputs"] = cleared_;
    if (resumed_from_) summary["resumed_from_time"] = *resumed_from_;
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

  /// Steps to the end time unless a step fails, the budget runs out or a signal comes; an
  /// exception stops the run as failed (its state is reported, not thrown).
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
  /// the solver proposes no usable step. A step longer than the output interval is counted
  /// (summary "dt_cut") and said once on stderr.
  std::optional<double> step_towards(double next_output) {
    const double interval = scene_.output_interval;
    const double t = tally_.t;
    double dt = solver_->preferred_dt(t);
    if (!(dt > 0) || !std::isfinite(dt)) return std::nullopt;
    tally_.dt_requested_max = std::max(tally_.dt_requested_max, dt);
    if (dt > interval * (1 + 1e-12)) {
      if (tally_.steps_cut++ == 0 && !options_.quiet)
        std::fprintf(stderr,
                     "note: the step %g s is longer than the output interval %g s; steps are cut "
                     "to land on output times (raise output_interval to keep it)\n",
                     dt, interval);
    }
    // Land exactly on output times; avoid a sliver step just before one.
    if (t + dt >= next_output - 1e-9 * interval)
      dt = next_output - t;
    else if (t + 1.5 * dt > next_output)
      dt = 0.5 * (next_output - t);
    return dt;
  }

  /// The step's row of steps.csv (NaN for extra values a failed step could not give).
  std::vector<double> step_row(double t, double dt, const StepResult& r) {
    std::vector<double> row = {static_cast<double>(tally_.steps),
                               t,
                               dt,
                               r.max_density_error,
                               r.mean_density_error,
                               r.max_speed,
                               static_cast<double>(r.penetrations),
                               wall()};
    row.insert(row.end(), r.extra.begin(), r.extra.end());
    const std::size_t energy_columns = options_.track_energy ? 2 : 0;
    row.resize(csv_.columns().size() - energy_columns, std::nan(""));
    if (options_.track_energy) {
      std::pair<double, double> e(std::nan(""), std::nan(""));
      if (world_.fluid.position.allFinite() && world_.fluid.velocity.allFinite()) {
        solver_->fields(density_, pressure_);
        e = fluid_energy(world_, density_);
      }
      row.push_back(e.first);
      row.push_back(e.second);
    }
    return row;
  }

  /// One step, its row of steps.csv, the frame when it reaches an output time and the
  /// checkpoint when one is due. Returns false when the run stops (failed step, over
  /// budget, interrupted).
  bool advance(Progress& progress) {
    if (interrupted()) return false;
    // Keep neighbour loops and matrices local as particles mix (ids follow the particles;
    // every solver recomputes its per-particle fields in the step that follows).
    const long steps = tally_.steps;
    if (scene_.reorder_interval > 0 && steps > 0 && steps % scene_.reorder_interval == 0)
      world_.fluid.permute(morton_order<Dim>(world_.fluid.position, world_.support_radius()));
    const double interval = scene_.output_interval;
    const double next_output = std::min(end_time_, (tally_.frame + 1) * interval);
    const std::optional<double> step = step_towards(next_output);
    if (!step) {
      tally_.stop("failed", "the solver proposed a non-positive or non-finite step at t = " +
                                std::to_string(tally_.t) + " s");
      return false;
    }
    const double dt = *step;
    const StepResult r = guarded_step(dt);
    double& t = tally_.t;
    const double t_next = (t + dt >= next_output - 1e-12 * interval) ? next_output : t + dt;
    tally_.add_step(dt, r);
    csv_.add_row(step_row(t_next, dt, r));  // a failed step too: its row says how far it got
    if (!r.finite) tally_.finite = false;
    if (r.failed || !r.finite) {
      // The time stays that of the last completed step.
      tally_.stop("failed",
                  r.message.empty()
                      ? "non-finite particle state at t = " + std::to_string(t_next) + " s"
                      : r.message);
      return false;
    }
    t = t_next;
    if (t >= next_output) {
      ++tally_.frame;
      write_frame(t);
      csv_.flush();
    }
    maybe_checkpoint();
    const double wall_now = wall();
    if (options_.wall_time_budget > 0 && wall_now > options_.wall_time_budget) {
      tally_.stop("over_budget", "stopped at t = " + std::to_string(t) +
                                     " s: wall-time budget of " +
                                     std::to_string(options_.wall_time_budget) + " s exceeded");
      return false;
    }
    const double newton = newton_column_ >= 0 ? csv_last(newton_column_, r) : -1.0;
    progress.update(t, end_time_, tally_.steps, wall_now, newton);
    if (options_.on_step) options_.on_step(t, end_time_);
    return true;
  }

  /// The solver's step; an exception it throws is a failed step with the reason (its row
  /// gets NaN for what the solver could not say).
  StepResult guarded_step(double dt) {
    try {
      return solver_->step(tally_.t, dt);
    } catch (const std::exception& e) {
      StepResult r;
      r.failed = true;
      r.message = "the step from t = " + std::to_string(tally_.t) + " s failed: " + e.what();
      r.max_density_error = r.mean_density_error = r.max_speed = std::nan("");
      r.finite = world_.fluid.position.allFinite() && world_.fluid.velocity.allFinite();
      return r;
    }
  }

  /// The extra value of column `column` in the step's result.
  double csv_last(int column, const StepResult& r) const {
    const std::size_t k = static_cast<std::size_t>(column) - 8;
    return k < r.extra.size() ? r.extra[k] : -1.0;
  }

  /// True (and the run stopped as interrupted) once SIGINT or SIGTERM has come.
  bool interrupted() {
    interrupt_ = InterruptGuard::signal_received();
    if (interrupt_ == 0) return false;
    tally_.stop("interrupted", std::string("interrupted by ") + signal_name(interrupt_) +
                                   " at t = " + std::to_string(tally_.t) + " s after " +
                                   std::to_string(tally_.steps) + " steps");
    return true;
  }

  /// Writes the checkpoint once t has passed the next checkpoint time.
  void maybe_checkpoint() {
    const double every = options_.checkpoint_every;
    if (!(every > 0)) return;
    if (next_checkpoint_ == 0) next_checkpoint_ = every;
    if (tally_.t < next_checkpoint_ * (1 - 1e-12)) return;
    while (next_checkpoint_ <= tally_.t * (1 + 1e-12)) next_checkpoint_ += every;
    csv_.flush();  // the folder agrees with the checkpoint
    nlohmann::json state;
    state["options"] = options_to_json(options_);
    state["world"] = {{"position", points_to_json<Dim>(world_.fluid.position)},
                      {"velocity", points_to_json<Dim>(world_.fluid.velocity)},
                      {"id", world_.fluid.id}};
    solver_->save_state(state["solver"]);
    state["metrics"] = metrics_.save_state();
    state["steps_csv"] = csv_.text();
    state["steps_csv_rows"] = csv_.row_count();
    state["frames"] = nlohmann::json::array();
    for (const FrameSeries::Frame& f : frames_.frames())
      state["frames"].push_back({f.time, f.file});
    state["tally"] = tally_.to_json();
    state["wall_time_s"] = wall();
    state["next_checkpoint"] = next_checkpoint_;
    write_checkpoint(out_, state);
  }

  /// "degraded" for a run whose steps hit the iteration cap but that otherwise finished.
  void settle_status() {
    RunTally& y = tally_;
    if (y.status != "ok" || y.cap_hits == 0) return;
    y.stop("degraded", std::to_string(y.cap_hits) + " of " + std::to_string(y.steps) +
                           " steps ended at the solver's iteration cap; worst compression of "
                           "those steps " +
                           std::to_string(100 * y.worst_cap_compression) + " %");
  }

  /// The run's outcome, the tallies, the scene metrics and the solver's own figures.
  void add_results(nlohmann::json& summary) {
    settle_status();
    const RunTally& y = tally_;
    summary["status"] = y.status;
    summary["message"] = y.message;
    summary["finite"] = y.finite;
    summary["steps"] = y.steps;
    summary["simulated_time"] = y.t;
    summary["end_time"] = end_time_;
    summary["wall_time_s"] = wall();
    summary["peak_memory_mib"] = peak_memory_mib();
    summary["dt_min"] = finite_or_null(y.steps > 0 ? y.dt_min : 0.0);
    summary["dt_max"] = y.dt_max;
    summary["penetrations"] = y.penetrations;
    summary["max_density_error"] = finite_or_null(y.max_error);
    summary["mean_density_error"] = finite_or_null(y.steps > 0 ? y.mean_error_sum / y.steps : 0.0);
    summary["iteration_cap_hits"] = y.cap_hits;
    if (y.cap_hits > 0) summary["worst_cap_compression"] = finite_or_null(y.worst_cap_compression);
    if (y.steps_cut > 0)
      summary["dt_cut"] = {{"requested", y.dt_requested_max},
                           {"output_interval", scene_.output_interval},
                           {"steps_cut", y.steps_cut}};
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
  const long cleared_;
  FrameSeries frames_;
  StepsCsv csv_;
  const double end_time_;
  const int newton_column_;
  std::vector<double> density_, pressure_;
  RunTally tally_;
  double wall_before_ = 0, next_checkpoint_ = 0;
  std::optional<double> resumed_from_;
  int interrupt_ = 0;
};

template <int Dim>
RunOutcome run_dim(const Scene& scene, const RunOptions& options, const nlohmann::json* state) {
  SceneRun<Dim> run(scene, options);
  if (state) run.restore(*state);
  return run.run();
}

}  // namespace

PreparedRun prepare_run(const RunOptions& given) {
  PreparedRun run{given, Scene{}, nlohmann::json()};
  if (run.options.resume) {
    run.state = read_checkpoint(run.options.out_dir);
    run.options = options_from_json(run.state.at("options"), run.options);
  }
  run.scene = load_scene(run.options.scene_path, run.options.overrides);
  return run;
}

RunOutcome run_prepared(const PreparedRun& run) {
  if (run.options.threads > 0) omp_set_num_threads(run.options.threads);
  const nlohmann::json* restart = run.options.resume ? &run.state : nullptr;
  if (run.scene.dimension == 2) return run_dim<2>(run.scene, run.options, restart);
  return run_dim<3>(run.scene, run.options, restart);
}

RunOutcome run_scene(const RunOptions& options) { return run_prepared(prepare_run(options)); }

}  // namespace ipsph
