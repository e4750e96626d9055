// ipsph: the command-line tool. Subcommands: run (one scene, one solver), compare (sweep),
// stress (the stability suite), render (a run's frames to PNGs and an MP4).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>

#include "app/cli_checks.hpp"
#include "app/compare.hpp"
#include "app/compare_solvers.hpp"
#include "app/render.hpp"
#include "app/run.hpp"
#include "app/stress.hpp"
#include "app/thread_policy.hpp"
#include "optim/parallel_runtime.hpp"
#include "scenes/scene_parser.hpp"
#include "solvers/solver.hpp"

namespace {

// Option values that would be silently ignored or never end a run are refused (exit 2).
const CLI::Validator positive{ipsph::cli::positive_finite, "> 0"};
const CLI::Validator non_negative{ipsph::cli::non_negative_finite, ">= 0"};
const CLI::Range thread_count{0, ipsph::cli::max_threads};

/// The bad-input checks that need the scene or the file system, before anything is written.
/// The checks of a command's input; returns the scene's size estimate.
ipsph::SizeEstimate check_input(const std::string& scene, const std::vector<std::string>& overrides,
                                const std::string& out_dir, const ipsph::SizeLimits& limits) {
  ipsph::cli::check_output_folder("--out", out_dir);
  return ipsph::cli::check_scene_input(scene, overrides, limits);
}

void add_limit_options(CLI::App* command, ipsph::SizeLimits& limits) {
  command->add_option("--max-particles", limits.max_particles,
                      "Refuse a scene estimated above this many particles and boundary samples "
                      "(default 5e6 in 2D, 2e6 in 3D; docs/scenes.md)")
      ->check(positive);
  command->add_option("--max-memory", limits.max_memory_gib,
                      "Refuse a scene whose memory estimate is above this many GiB")
      ->check(positive)
      ->capture_default_str();
}


/// The thread count of a command: --threads if given, else OMP_NUM_THREADS's (0: left to
/// libgomp), else one for a scene below ipsph::one_thread_below_pairs neighbour pairs (`size`:
/// the scene's estimate, null if not known), else the cores other processes leave free
/// (app/thread_policy.hpp).
int choose_threads(int requested, const ipsph::SizeEstimate* size = nullptr) {
  if (requested > 0) {
    ipsph::note_thread_choice("--threads");
    return requested;
  }
  if (std::getenv("OMP_NUM_THREADS")) {
    ipsph::note_thread_choice("OMP_NUM_THREADS");
    return 0;
  }
  std::string why;
  const int by_size = size ? ipsph::threads_for_size(*size, why) : -1;
  if (by_size > 0) {
    ipsph::note_thread_choice(why);
    return by_size;
  }
  const int threads = ipsph::default_thread_count(why);
  ipsph::note_thread_choice(why);
  return threads;
}

/// The IP solver's steps taken again as halves after their Newton solve hit the cap
/// (solvers.ip.step_cuts), said on the terminal as in summary.json.
void print_halved_steps(const nlohmann::json& s) {
  if (!s.contains("halved_steps") || s["halved_steps"].value("discarded_solves", 0L) == 0) return;
  const nlohmann::json& h = s["halved_steps"];
  std::printf("note: %ld Newton solves hit the iteration cap and were taken again as two halves "
              "(%ld iterations discarded, shortest step %g s)\n",
              h.value("discarded_solves", 0L), h.value("discarded_iterations", 0L), h.value("shortest_dt", 0.0));
}

int run_command(ipsph::RunOptions options, const ipsph::SizeLimits& limits) {
  // A resumed run's scene and options are the checkpoint's, checked when it was started.
  if (!options.resume) check_input(options.scene_path, options.overrides, options.out_dir, limits);
  ipsph::PreparedRun prepared = ipsph::prepare_run(options);  // a resume reads its checkpoint here
  const ipsph::SizeEstimate size = ipsph::estimate_size(prepared.scene);
  prepared.options.threads = choose_threads(options.threads, &size);  // after the checks: bad
  // input exits at once
  const ipsph::RunOutcome outcome = ipsph::run_prepared(prepared);
  const nlohmann::json& s = outcome.summary;
  if (!options.quiet) {
    std::printf("%s  solver %s  %dD  %d particles  %ld steps  %.3f s simulated  %.2f s wall\n",
                s.value("status", "").c_str(), s.value("solver", "").c_str(), s.value("dimension", 0),
                s.value("particles", 0), s.value("steps", 0L), s.value("simulated_time", 0.0),
                s.value("wall_time_s", 0.0));
    if (s.contains("metrics")) std::printf("metrics: %s\n", s["metrics"].dump().c_str());
    if (!s.value("message", std::string()).empty())
      std::printf("message: %s\n", s["message"].get<std::string>().c_str());
    print_halved_steps(s);
    std::printf("results: %s\n", (std::filesystem::path(options.out_dir) / "summary.json").c_str());
  } else if (outcome.exit_code != ipsph::exit_ok) {
    // Quiet or not, a run that did not finish says why on the terminal.
    std::fprintf(stderr, "%s: %s\n", s.value("status", "").c_str(),
                 s.value("message", std::string()).c_str());
  }
  return outcome.exit_code;
}

/// `ipsph compare` and its options (docs/results.md, "How the comparison is made").
CLI::App* add_compare_command(CLI::App& app, ipsph::CompareOptions& compare,
                              ipsph::SizeLimits& limits) {
  CLI::App* compare_cmd = app.add_subcommand(
      "compare",
      "Work-precision sweep: each solver over its accuracy knob (IP: step and Newton tolerance; "
      "WCSPH: CFL factor at the scene's stiffness and at c = 10 v_max), optionally at several "
      "resolutions; writes compare.csv, compare.md, compare.png and runs/<name>/ "
      "(docs/results.md)");
  compare_cmd->add_option("scene", compare.scene_path, "Scene file (JSON, see docs/scenes.md)")
      ->required();
  compare_cmd->add_option("--out", compare.out_dir, "Output folder")->required();
  compare_cmd
      ->add_option("--solvers", compare.solvers,
                   "Solvers to sweep, comma-separated: " + ipsph::known_compare_solvers() +
                       " (docs/results.md)")
      ->delimiter(',')
      ->capture_default_str();
  compare_cmd->add_option("--dts", compare.dts,
                          "IP time steps in s, comma-separated (default: up to 5 steps from the "
                          "WCSPH CFL step to the output interval)")
      ->delimiter(',')
      ->check(positive);
  compare_cmd->add_option("--cfls", compare.cfls, "WCSPH and DFSPH CFL factors, comma-separated (default: 0.1,0.2,0.4)")
      ->delimiter(',')
      ->check(positive);
  compare_cmd->add_option("--tolerances", compare.tolerances,
                          "IP density tolerances: the first at every step, the others at two "
                          "middle steps (default: the scene's and 10 times it)")
      ->delimiter(',')
      ->check(positive);
  compare_cmd
      ->add_option("--dfsph-tolerances", compare.dfsph_tolerances,
                   "DFSPH density tolerances: the first at every CFL factor, the others at "
                   "two middle ones (default: the scene's)")
      ->delimiter(',')
      ->check(positive);
  compare_cmd
      ->add_option("--resolutions", compare.resolutions,
                   "Run the whole sweep at each resolution: particles across the scene's "
                   "validation length (column width, drop radius, tank width; "
                   "docs/results.md), comma-separated")
      ->delimiter(',')
      ->check(positive);
  compare_cmd
      ->add_option("--spacings", compare.spacings,
                   "The same as particle spacings in m (instead of --resolutions)")
      ->delimiter(',')
      ->check(positive);
  compare_cmd->add_option("--error-target", compare.error_target,
                          "The error the headline asks for, in the scene metric's units "
                          "(default: the scene's validation.error_target)")
      ->check(positive);
  compare_cmd->add_option("--set", compare.overrides, "Override a scene field of every run: path=value (repeatable)");
  compare_cmd->add_option("--threads", compare.threads, "OpenMP threads, the same for every run, at most 1024 (default 0: OMP_NUM_THREADS, else the cores not busy)")
      ->check(thread_count);
  compare_cmd->add_option("--budget", compare.budget, "Wall-time budget of each run in s; a run past it stops as over_budget (0: none)")
      ->check(non_negative)
      ->capture_default_str();
  compare_cmd->add_option("--reference-dt", compare.reference_dt,
                          "Step of an extra IP reference run (default: the reference is the IP run at the smallest step)")
      ->check(positive);
  compare_cmd->add_flag("--no-plot", [&](int64_t) { compare.plot = false; }, "Do not write compare.png");
  compare_cmd->add_flag("--quiet", compare.quiet, "No progress on stderr, no final table on stdout");
  add_limit_options(compare_cmd, limits);
  return compare_cmd;
}

int compare_command(ipsph::CompareOptions options, const ipsph::SizeLimits& limits) {
  const ipsph::SizeEstimate size = check_input(options.scene_path, options.overrides, options.out_dir, limits);
  // Refined runs are larger than the scene: there the size does not decide.
  const bool refined = !options.resolutions.empty() || !options.spacings.empty();
  options.threads = choose_threads(options.threads, refined ? nullptr : &size);
  return ipsph::run_compare(options);
}

/// `ipsph run`'s restart options: --checkpoint-every, --resume (the scene is then optional),
/// and --track-energy (the stress suite's energy columns).
void add_restart_options(CLI::App& run_cmd, ipsph::RunOptions& run, std::string& resume_dir) {
  run_cmd.add_option("--checkpoint-every", run.checkpoint_every,
                     "Write OUT/checkpoint.cbor every this many simulated seconds (0: never)")
      ->check(non_negative);
  run_cmd.add_option("--resume", resume_dir,
                     "Continue the run in this folder from its checkpoint (the scene argument is "
                     "then ignored: scene, solver and options are the checkpoint's)");
  run_cmd.add_flag("--track-energy", run.track_energy,
                   "Add kinetic_energy and total_energy columns to steps.csv");
  run_cmd.get_option("scene")->required(false);
}

/// The run options with --resume applied; a run needs a scene or a folder to resume.
ipsph::RunOptions with_resume(ipsph::RunOptions run, const std::string& resume_dir) {
  if (!resume_dir.empty()) {
    run.resume = true;
    run.out_dir = resume_dir;
  } else if (run.scene_path.empty()) {
    throw std::invalid_argument("run: a scene file is required (or --resume OUT)");
  }
  return run;
}

CLI::App* add_stress_command(CLI::App& app, ipsph::StressOptions& stress) {
  CLI::App* stress_cmd = app.add_subcommand(
      "stress",
      "Stability suite: every solver over bulk modulus x step and on the extreme scenes of "
      "scenes/extreme/; writes stability.csv, stability.md, stability.png (docs/stability.md)");
  stress_cmd->add_option("--out", stress.out_dir, "Output folder")->required();
  stress_cmd->add_flag("--quick", stress.quick, "The small version (under 2 minutes)");
  stress_cmd->add_option("--threads", stress.threads, "OpenMP threads of each run, at most 1024 (default 0: OMP_NUM_THREADS, else the cores not busy)")
      ->check(thread_count);
  stress_cmd->add_flag("--quiet", stress.quiet, "No progress on stderr");
  return stress_cmd;
}

/// `ipsph render OUT [--mp4 FILE] [--png-every N] [--field pressure|compression]`.
CLI::App* add_render_command(CLI::App& app, ipsph::RenderOptions& render) {
  CLI::App* render_cmd = app.add_subcommand(
      "render", "Draw a finished run's frames (particles coloured by pressure or compression, "
                "walls drawn; 3D as an x-y projection) to OUT/render/*.png and optionally an MP4");
  render_cmd->add_option("out", render.run_dir, "Output folder of a run (with frames)")->required();
  render_cmd->add_option("--mp4", render.mp4, "Also write this MP4 (needs ffmpeg)");
  render_cmd->add_option("--png-every", render.png_every, "Draw every N-th frame")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  render_cmd->add_option("--field", render.field, "Colour by: pressure or compression")
      ->check(CLI::IsMember({"pressure", "compression"}))
      ->capture_default_str();
  return render_cmd;
}

int render_command(const ipsph::RenderOptions& render) {
  const int pngs = ipsph::run_render(render);
  std::printf("render: %d PNGs in %s/render%s%s\n", pngs, render.run_dir.c_str(),
              render.mp4.empty() ? "" : ", MP4 ", render.mp4.c_str());
  return ipsph::exit_ok;
}

}  // namespace

int main(int argc, char** argv) {
  ipsph::restart_with_runtime_defaults(argv);  // before anything else: it may restart the program
  // MPI and hypre for the pcg linear solve: started on first use (or at once under mpirun),
  // finalized when main returns (optim/parallel_runtime.hpp).
  const ipsph::ParallelRuntime parallel_runtime;
  CLI::App app{"ipsph: SPH fluids by incremental-potential minimization, beside a WCSPH baseline"};
  app.set_version_flag("--version", std::string("ipsph ") + IPSPH_VERSION);
  app.require_subcommand(1);

  ipsph::RunOptions run;
  ipsph::SizeLimits limits;
  CLI::App* run_cmd = app.add_subcommand("run", "Run one scene with one solver");
  run_cmd->add_option("scene", run.scene_path, "Scene file (JSON, see docs/scenes.md)")->required();
  std::string solver_list;
  for (const std::string& name : ipsph::solver_names())
    solver_list += (solver_list.empty() ? "" : ", ") + name;
  run_cmd->add_option("--solver", run.solver, "Solver: " + solver_list)
      ->check(CLI::IsMember(ipsph::solver_names()))
      ->capture_default_str();
  run_cmd->add_option("--out", run.out_dir, "Output folder")->capture_default_str();
  run_cmd->add_option("--end-time", run.end_time, "Simulated end time in s (default: the scene's)")->check(positive);
  run_cmd->add_option("--dt", run.dt, "Fixed time step in s (IP default: solvers.ip.dt; WCSPH, DFSPH default: CFL)")->check(positive);
  run_cmd->add_option("--set", run.overrides, "Override a scene field: path=value (repeatable)");
  run_cmd->add_option("--threads", run.threads, "OpenMP threads, at most 1024 (default 0: OMP_NUM_THREADS, else the cores not busy; docs/performance.md)")->check(thread_count);
  run_cmd->add_option("--budget", run.wall_time_budget, "Stop as over_budget after this many wall seconds (0: none)")->check(non_negative);
  run_cmd->add_flag("--no-frames", [&](int64_t) { run.write_frames = false; }, "Do not write ParaView frames");
  run_cmd->add_flag("--quiet", run.quiet, "No progress line or report");
  add_limit_options(run_cmd, limits);
  std::string resume_dir;
  add_restart_options(*run_cmd, run, resume_dir);

  ipsph::CompareOptions compare;
  CLI::App* compare_cmd = add_compare_command(app, compare, limits);

  ipsph::StressOptions stress;
  CLI::App* stress_cmd = add_stress_command(app, stress);

  ipsph::RenderOptions render;
  CLI::App* render_cmd = add_render_command(app, render);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : ipsph::exit_bad_input;
  }
  try {
    if (*run_cmd) return run_command(with_resume(run, resume_dir), limits);
    if (*stress_cmd) {
      stress.threads = choose_threads(stress.threads);
      return ipsph::run_stress(stress);
    }
    if (*compare_cmd) return compare_command(compare, limits);
    if (*render_cmd) return render_command(render);
  } catch (const ipsph::SceneError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return ipsph::exit_bad_input;
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return ipsph::exit_bad_input;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return ipsph::exit_failed;
  }
  return 0;
}
