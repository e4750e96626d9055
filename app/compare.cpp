#include "app/compare.hpp"

#include <omp.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <map>
#include <stdexcept>

#include "app/compare_progress.hpp"
#include "app/compare_report.hpp"
#include "app/output.hpp"
#include "app/run.hpp"
#include "app/text_format.hpp"
#include "scenes/scene_parser.hpp"

extern char** environ;

namespace ipsph {

namespace fs = std::filesystem;

double position_rms(const ParticleFrame& a, const ParticleFrame& b) {
  if (a.size() != b.size())
    throw std::invalid_argument("position_rms: the frames hold " + std::to_string(a.size()) +
                                " and " + std::to_string(b.size()) + " particles");
  if (a.size() == 0) return std::numeric_limits<double>::quiet_NaN();
  std::map<int, int> index_of;
  for (int i = 0; i < b.size(); ++i) index_of[b.id[i]] = i;
  double sum = 0;
  for (int i = 0; i < a.size(); ++i) {
    const auto it = index_of.find(a.id[i]);
    if (it == index_of.end())
      throw std::invalid_argument("position_rms: particle id " + std::to_string(a.id[i]) +
                                  " is missing from the other frame");
    const int j = it->second;
    for (int d = 0; d < 3; ++d) {
      const double diff = a.position[3 * i + d] - b.position[3 * j + d];
      sum += diff * diff;
    }
  }
  return std::sqrt(sum / a.size());
}

ReferenceError reference_error(const std::vector<ParticleFrame>& run,
                               const std::vector<ParticleFrame>& reference, double end_time,
                               double time_tolerance) {
  auto find = [&](const std::vector<ParticleFrame>& frames, double t) -> const ParticleFrame* {
    for (const ParticleFrame& f : frames)
      if (std::fabs(f.time - t) <= time_tolerance) return &f;
    return nullptr;
  };
  ReferenceError e;
  double sum = 0;
  for (const ParticleFrame& f : run) {
    if (f.time <= time_tolerance) continue;  // the initial state is the same in every run
    const ParticleFrame* r = find(reference, f.time);
    if (!r) continue;
    const double rms = position_rms(f, *r);
    sum += rms * rms;
    ++e.frames_used;
  }
  if (e.frames_used > 0) e.frames = std::sqrt(sum / e.frames_used);
  const ParticleFrame* a = find(run, end_time);
  const ParticleFrame* b = find(reference, end_time);
  if (a && b) e.end = position_rms(*a, *b);
  return e;
}

std::string plot_compare(const fs::path& csv, const fs::path& png) {
  const std::string python = "/usr/bin/python3";
  const std::string script = std::string(IPSPH_SOURCE_DIR) + "/app/plot_compare.py";
  if (::access(python.c_str(), X_OK) != 0) return python + " is not available";
  if (!fs::exists(script)) return "the plotting script " + script + " is missing";
  std::error_code ignored;
  fs::remove(png, ignored);
  const std::string csv_arg = csv.string(), png_arg = png.string();
  std::vector<char*> argv = {const_cast<char*>(python.c_str()), const_cast<char*>(script.c_str()),
                             const_cast<char*>(csv_arg.c_str()), const_cast<char*>(png_arg.c_str()),
                             nullptr};
  pid_t pid;
  const int spawned = posix_spawn(&pid, python.c_str(), nullptr, nullptr, argv.data(), environ);
  if (spawned != 0) return "cannot start " + python + ": " + std::strerror(spawned);
  int wait_status = 0;
  if (waitpid(pid, &wait_status, 0) < 0) return "waiting for the plotting script failed";
  if (!WIFEXITED(wait_status) || WEXITSTATUS(wait_status) != 0)
    return python + " " + script + " failed (exit status " +
           std::to_string(WIFEXITED(wait_status) ? WEXITSTATUS(wait_status) : -1) +
           "; its message is above)";
  if (!fs::exists(png)) return "the plotting script wrote no " + png.string();
  return {};
}

// --- the command -------------------------------------------------------------------------

namespace {

/// The options of one run of the sweep: into DIR/runs/<name>/, with the user's --set and then
/// the run's own, frames written (the reference errors are measured on them), quiet.
RunOptions run_options(const PlannedRun& planned, const CompareOptions& options,
                       const fs::path& out) {
  RunOptions run;
  run.scene_path = options.scene_path;
  run.solver = planned.registry_solver;
  run.out_dir = (out / "runs" / planned.name).string();
  run.dt = planned.dt;
  run.overrides = options.overrides;
  run.overrides.insert(run.overrides.end(), planned.overrides.begin(), planned.overrides.end());
  run.threads = options.threads;
  run.quiet = true;
  run.write_frames = true;
  run.wall_time_budget = options.budget;
  return run;
}

/// Loads the scene of every planned run, so that a variant's setting this build's scene
/// format does not know (or a knob out of range) is bad input before any run.
void check_planned_scenes(const std::vector<PlannedRun>& plan, const CompareOptions& options) {
  for (const PlannedRun& planned : plan) {
    const RunOptions run = run_options(planned, options, options.out_dir);
    try {
      load_scene(run.scene_path, run.overrides);
    } catch (const SceneError& e) {
      throw std::invalid_argument("--solvers " + planned.solver + ": the run " + planned.name +
                                  " cannot be set up: " + e.what());
    }
  }
}

/// Runs the plan in order; a run that throws is a result with status "failed".
std::vector<CompareResult> run_sweep(const std::vector<PlannedRun>& plan,
                                     const CompareOptions& options, const fs::path& out) {
  SweepProgress progress(plan, options.budget, !options.quiet, isatty(STDERR_FILENO) != 0);
  std::vector<CompareResult> results;
  for (std::size_t k = 0; k < plan.size(); ++k) {
    const PlannedRun& planned = plan[k];
    CompareResult result;
    result.run = planned;
    RunOptions run = run_options(planned, options, out);
    run.on_step = [&](double t, double end_time) { progress.step(t, end_time); };
    std::error_code ignored;
    fs::remove_all(run.out_dir, ignored);  // frames of an earlier compare must not mix in
    progress.start_run(static_cast<int>(k));
    try {
      result.summary = run_scene(run).summary;
    } catch (const std::exception& e) {
      result.summary = {{"status", "failed"}, {"message", e.what()}};
    }
    progress.finish_run(planned.name + ": " + status_for_people(run_status(result.summary)) +
                        text::format(", %.2f s wall, %ld steps",
                                     result.summary.value("wall_time_s", 0.0),
                                     result.summary.value("steps", 0L)));
    results.push_back(std::move(result));
  }
  progress.done();
  return results;
}

/// Sets the error against the reference run of one resolution, frame by frame (particles
/// matched by id), of its finished runs; adds the warnings (no reference, unreadable frames).
void measure_resolution(std::vector<CompareResult>& results, const std::string& resolution,
                        const fs::path& out, const Scene& scene,
                        std::vector<std::string>& warnings) {
  const CompareResult* reference = reference_result(results, resolution);
  const std::string reference_status =
      reference ? run_status(reference->summary) : std::string("missing");
  const std::string name = reference ? reference->run.name : std::string();
  if (!reference || (!is_finished(reference_status) && reference_status != "over_budget")) {
    warnings.push_back("the reference run " + name + " " + reference_status +
                       ": no reference errors");
    return;
  }
  if (!is_finished(reference_status))
    warnings.push_back("the reference run " + name +
                       " went over budget: the reference errors use the frames it reached, and "
                       "the end-time error is not available");
  try {
    const std::vector<ParticleFrame> reference_frames = read_frame_series(out / "runs" / name);
    for (CompareResult& r : results) {
      if (r.run.resolution != resolution || !is_finished(run_status(r.summary))) continue;
      try {
        r.reference = reference_error(
            read_frame_series(out / "runs" / r.run.name), reference_frames,
            r.summary.value("simulated_time", scene.end_time), 1e-6 * scene.output_interval);
      } catch (const std::exception& e) {
        warnings.push_back("no reference error for " + r.run.name + ": " + e.what());
      }
    }
  } catch (const std::exception& e) {
    warnings.push_back("cannot read the reference frames of " + name + ": " + e.what());
  }
}

/// Writes compare.csv, compare.md and (with options.plot) compare.png into `out`; a plot that
/// fails adds a warning.
void write_compare_files(const CompareTable& table, const std::vector<ResolutionLevel>& levels,
                         const CompareOptions& options, const Scene& scene,
                         const std::vector<CompareResult>& results, const fs::path& out,
                         std::vector<std::string>& warnings) {
  write_file_atomic(out / "compare.csv", compare_csv(table));
  write_file_atomic(out / "compare.md", compare_markdown(table, levels, options, scene, results));
  if (options.plot) {
    const std::string problem = plot_compare(out / "compare.csv", out / "compare.png");
    if (!problem.empty())
      warnings.push_back("compare.png not written: " + problem +
                         " (compare.csv and compare.md are)");
  }
}

}  // namespace

int run_compare(const CompareOptions& options, std::vector<CompareResult>* results_out) {
  const Scene scene = load_scene(options.scene_path, options.overrides);  // bad input throws here
  if (options.threads > 0) omp_set_num_threads(options.threads);
  const std::vector<ResolutionLevel> levels = resolution_levels(options);
  const std::vector<PlannedRun> plan = plan_compare(levels, options);
  check_planned_scenes(plan, options);

  const fs::path out(options.out_dir);
  fs::create_directories(out / "runs");
  std::vector<CompareResult> results = run_sweep(plan, options, out);
  std::vector<std::string> warnings;
  for (const ResolutionLevel& level : levels)
    measure_resolution(results, level.tag, out, scene, warnings);
  const CompareTable table = make_compare_table(results, levels.front().inputs.spacing);
  write_compare_files(table, levels, options, scene, results, out, warnings);
  if (!options.quiet) {
    std::printf("%s", text_table(table).c_str());
    std::printf("%s\n", headline(table, error_target(scene, options)).c_str());
    std::printf(
        "results: %s, %s%s\n", (out / "compare.csv").c_str(), (out / "compare.md").c_str(),
        fs::exists(out / "compare.png") ? (", " + (out / "compare.png").string()).c_str() : "");
  }
  for (const std::string& w : warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
  if (results_out) *results_out = std::move(results);
  return exit_ok;
}

}  // namespace ipsph
