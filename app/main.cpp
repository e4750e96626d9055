// ipsph: the command-line tool. Subcommands: run (one scene, one solver), compare (sweep),
// render (a run's frames to PNGs and an MP4).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "app/compare.hpp"
#include "app/render.hpp"
#include "app/run.hpp"
#include "scenes/scene_parser.hpp"
#include "solvers/solver.hpp"

namespace {

int run_command(const ipsph::RunOptions& options) {
  const ipsph::RunOutcome outcome = ipsph::run_scene(options);
  const nlohmann::json& s = outcome.summary;
  if (!options.quiet) {
    std::printf("%s  solver %s  %dD  %d particles  %ld steps  %.3f s simulated  %.2f s wall\n",
                s.value("status", "").c_str(), s.value("solver", "").c_str(), s.value("dimension", 0),
                s.value("particles", 0), s.value("steps", 0L), s.value("simulated_time", 0.0),
                s.value("wall_time_s", 0.0));
    if (s.contains("metrics")) std::printf("metrics: %s\n", s["metrics"].dump().c_str());
    if (!s.value("message", std::string()).empty())
      std::printf("message: %s\n", s["message"].get<std::string>().c_str());
    std::printf("results: %s\n", (std::filesystem::path(options.out_dir) / "summary.json").c_str());
  }
  return outcome.exit_code;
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
  CLI::App app{"ipsph: SPH fluids by incremental-potential minimization, beside a WCSPH baseline"};
  app.set_version_flag("--version", std::string("ipsph ") + IPSPH_VERSION);
  app.require_subcommand(1);

  ipsph::RunOptions run;
  CLI::App* run_cmd = app.add_subcommand("run", "Run one scene with one solver");
  run_cmd->add_option("scene", run.scene_path, "Scene file (JSON, see docs/scenes.md)")->required();
  std::string solver_list;
  for (const std::string& name : ipsph::solver_names())
    solver_list += (solver_list.empty() ? "" : ", ") + name;
  run_cmd->add_option("--solver", run.solver, "Solver: " + solver_list)
      ->check(CLI::IsMember(ipsph::solver_names()))
      ->capture_default_str();
  run_cmd->add_option("--out", run.out_dir, "Output folder")->capture_default_str();
  run_cmd->add_option("--end-time", run.end_time, "Simulated end time in s (default: the scene's)");
  run_cmd->add_option("--dt", run.dt, "Fixed time step in s (IP default: solvers.ip.dt; WCSPH, DFSPH default: CFL)");
  run_cmd->add_option("--set", run.overrides, "Override a scene field: path=value (repeatable)");
  run_cmd->add_option("--threads", run.threads, "OpenMP threads (default: all cores)");
  run_cmd->add_option("--budget", run.wall_time_budget, "Stop as over_budget after this many wall seconds");
  run_cmd->add_flag("--no-frames", [&](int64_t) { run.write_frames = false; }, "Do not write ParaView frames");
  run_cmd->add_flag("--quiet", run.quiet, "No progress line or report");

  ipsph::CompareOptions compare;
  CLI::App* compare_cmd = app.add_subcommand(
      "compare",
      "Work-precision sweep: each solver over its accuracy knob (IP: step and Newton tolerance; "
      "WCSPH: CFL factor at the scene's stiffness and at c = 10 v_max); writes compare.csv, "
      "compare.md, compare.png and runs/<name>/ (docs/results.md)");
  compare_cmd->add_option("scene", compare.scene_path, "Scene file (JSON, see docs/scenes.md)")->required();
  compare_cmd->add_option("--out", compare.out_dir, "Output folder")->required();
  compare_cmd->add_option("--solvers", compare.solvers, "Solvers to sweep, comma-separated: ip,wcsph")
      ->delimiter(',')
      ->capture_default_str();
  compare_cmd->add_option("--dts", compare.dts,
                          "IP time steps in s, comma-separated (default: up to 5 steps from the "
                          "WCSPH CFL step to the output interval)")
      ->delimiter(',');
  compare_cmd->add_option("--cfls", compare.cfls, "WCSPH CFL factors, comma-separated (default: 0.1,0.2,0.4)")
      ->delimiter(',');
  compare_cmd->add_option("--tolerances", compare.tolerances,
                          "IP density tolerances: the first at every step, the others at two "
                          "middle steps (default: the scene's and 10 times it)")
      ->delimiter(',');
  compare_cmd->add_option("--set", compare.overrides, "Override a scene field of every run: path=value (repeatable)");
  compare_cmd->add_option("--threads", compare.threads, "OpenMP threads, the same for every run (default: all cores)");
  compare_cmd->add_option("--budget", compare.budget, "Wall-time budget of each run in s; a run past it stops as over_budget (0: none)")
      ->capture_default_str();
  compare_cmd->add_option("--reference-dt", compare.reference_dt,
                          "Step of an extra IP reference run (default: the reference is the IP run at the smallest step)");
  compare_cmd->add_flag("--no-plot", [&](int64_t) { compare.plot = false; }, "Do not write compare.png");
  compare_cmd->add_flag("--quiet", compare.quiet, "No progress on stderr, no final table on stdout");

  ipsph::RenderOptions render;
  CLI::App* render_cmd = add_render_command(app, render);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : ipsph::exit_bad_input;
  }
  try {
    if (*run_cmd) return run_command(run);
    if (*compare_cmd) return ipsph::run_compare(compare);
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
