#include "app/render.hpp"

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <vector>

#include "scenes/scene_parser.hpp"

extern char** environ;

namespace ipsph {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const char* const python = "/usr/bin/python3";  // Debian's: the pyenv one has no matplotlib
const char* const ffmpeg = "/usr/bin/ffmpeg";

/// Runs a program to its end; throws std::runtime_error naming it unless it exits with 0.
void run_tool(const std::vector<std::string>& args) {
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  pid_t pid = 0;
  const int error = posix_spawn(&pid, argv[0], nullptr, nullptr, argv.data(), environ);
  if (error != 0) throw std::runtime_error("cannot start " + args[0] + ": " + std::strerror(error));
  int status = 0;
  if (waitpid(pid, &status, 0) < 0) throw std::runtime_error("waiting for " + args[0] + " failed");
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw std::runtime_error(args[0] + " " + (args.size() > 1 ? args[1] : "") +
                             " failed (its message is above)");
}

json read_json(const fs::path& path) {
  std::ifstream in(path);
  try {
    return json::parse(in);
  } catch (const json::exception& e) {
    throw std::invalid_argument(path.string() + ": not readable JSON (" + e.what() + ")");
  }
}

/// The run's scene file: as the summary names it, else relative to the run folder's parent.
fs::path scene_of(const json& summary, const fs::path& run_dir) {
  const fs::path named = summary.value("scene", std::string());
  if (named.empty()) throw std::invalid_argument(run_dir.string() + "/summary.json names no scene");
  for (const fs::path& candidate : {named, run_dir.parent_path() / named})
    if (fs::is_regular_file(candidate)) return candidate;
  throw std::invalid_argument("the run's scene " + named.string() +
                              " is not found (needed for the walls)");
}

json colliders_of(const Scene& scene) {
  json colliders = json::array();
  for (const ColliderSpec& c : scene.colliders) {
    json one = {{"type", c.type}, {"velocity", c.velocity}};
    if (c.type == "box") one.update({{"min", c.min}, {"max", c.max}});
    if (c.type == "sphere") one.update({{"center", c.center}, {"radius", c.radius}});
    if (c.type == "half_space") one.update({{"normal", c.normal}, {"point", c.point}});
    colliders.push_back(one);
  }
  return colliders;
}

/// The settings file the drawing script reads (app/render_frames.py).
fs::path write_settings(const RenderOptions& options, const json& summary, const fs::path& folder) {
  const fs::path run_dir = options.run_dir;
  const Scene scene = load_scene(scene_of(summary, run_dir).string());
  const json settings = {{"field", options.field},
                         {"every", options.png_every},
                         {"rest_density", scene.fluid.rest_density},
                         {"spacing", summary.value("particle_spacing", scene.particle_spacing)},
                         {"dimension", summary.value("dimension", scene.dimension)},
                         {"title", summary.value("scene_name", std::string()) + ", " +
                                       summary.value("solver", std::string())},
                         {"colliders", colliders_of(scene)}};
  const fs::path path = folder / "render_settings.json";
  std::ofstream(path) << settings.dump(2) << "\n";
  return path;
}

}  // namespace

int run_render(const RenderOptions& options) {
  const fs::path run_dir = options.run_dir;
  if (!fs::is_directory(run_dir)) throw std::invalid_argument(options.run_dir + ": no such folder");
  if (!fs::is_regular_file(run_dir / "summary.json"))
    throw std::invalid_argument(options.run_dir + " is not a run folder (no summary.json)");
  if (!fs::is_regular_file(run_dir / "particles.pvd"))
    throw std::invalid_argument(options.run_dir +
                                " has no frames (particles.pvd): run without --no-frames");
  if (options.png_every < 1) throw std::invalid_argument("--png-every must be at least 1");
  if (!options.mp4.empty() && ::access(ffmpeg, X_OK) != 0)
    throw std::runtime_error(std::string(ffmpeg) + " is not installed (Debian package ffmpeg)");
  if (::access(python, X_OK) != 0)
    throw std::runtime_error(std::string(python) + " is not available");
  const json summary = read_json(run_dir / "summary.json");
  const fs::path folder = run_dir / "render";
  fs::remove_all(folder);
  fs::create_directories(folder);
  const fs::path settings = write_settings(options, summary, folder);
  run_tool({python, std::string(IPSPH_SOURCE_DIR) + "/app/render_frames.py", run_dir.string(),
            folder.string(), settings.string()});
  int pngs = 0;
  for (const auto& entry : fs::directory_iterator(folder))
    pngs += entry.path().extension() == ".png";
  if (pngs == 0)
    throw std::runtime_error("the drawing script wrote no PNG into " + folder.string());
  if (!options.mp4.empty()) {
    // Real time where the player allows it: one output interval per frame, 5 to 50 frames/s.
    const double interval = summary.value("end_time", 1.0) / std::max(1, pngs - 1);
    const int rate = std::clamp(static_cast<int>(std::lround(1.0 / interval)), 5, 50);
    run_tool({ffmpeg, "-loglevel", "error", "-y", "-framerate", std::to_string(rate), "-i",
              (folder / "frame_%06d.png").string(), "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",
              "-pix_fmt", "yuv420p", "-c:v", "libx264", options.mp4});
  }
  return pngs;
}

}  // namespace ipsph
