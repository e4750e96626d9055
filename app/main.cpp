// ipsph: the command-line tool. Subcommands: run (one scene, one solver), compare (sweep).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "app/run.hpp"
#include "scenes/scene_parser.hpp"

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

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ipsph: SPH fluids by incremental-potential minimization, beside a WCSPH baseline"};
  app.set_version_flag("--version", std::string("ipsph ") + IPSPH_VERSION);
  app.require_subcommand(1);

  ipsph::RunOptions run;
  CLI::App* run_cmd = app.add_subcommand("run", "Run one scene with one solver");
  run_cmd->add_option("scene", run.scene_path, "Scene file (JSON, see docs/scenes.md)")->required();
  run_cmd->add_option("--solver", run.solver, "Solver: ip or wcsph")
      ->check(CLI::IsMember({"ip", "wcsph"}))
      ->capture_default_str();
  run_cmd->add_option("--out", run.out_dir, "Output folder")->capture_default_str();
  run_cmd->add_option("--end-time", run.end_time, "Simulated end time in s (default: the scene's)");
  run_cmd->add_option("--dt", run.dt, "Fixed time step in s (IP default: solvers.ip.dt; WCSPH default: CFL)");
  run_cmd->add_option("--set", run.overrides, "Override a scene field: path=value (repeatable)");
  run_cmd->add_option("--threads", run.threads, "OpenMP threads (default: all cores)");
  run_cmd->add_option("--budget", run.wall_time_budget, "Stop as over_budget after this many wall seconds");
  run_cmd->add_flag("--no-frames", [&](int64_t) { run.write_frames = false; }, "Do not write ParaView frames");
  run_cmd->add_flag("--quiet", run.quiet, "No progress line or report");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : ipsph::exit_bad_input;
  }
  try {
    if (*run_cmd) return run_command(run);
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
