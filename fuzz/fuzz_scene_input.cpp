#include "fuzz/fuzz_scene_input.hpp"

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <vector>

#include "scenes/build_world.hpp"
#include "scenes/scene_parser.hpp"
#include "scenes/scene_size.hpp"

namespace ipsph::fuzz {

namespace {

/// Small enough that an input builds in milliseconds: the fuzzer looks for crashes, not for
/// large worlds (the size limits themselves are exercised by their estimate).
constexpr double fuzz_max_particles = 20000;

struct SceneInput {
  std::string text;
  std::vector<std::string> overrides;
};

SceneInput split_input(const std::string& bytes) {
  static const std::string marker = "\n#set\n";
  SceneInput input;
  const std::size_t at = bytes.find(marker);
  input.text = bytes.substr(0, at);
  if (at == std::string::npos) return input;
  std::size_t start = at + marker.size();
  while (start <= bytes.size()) {
    std::size_t end = bytes.find('\n', start);
    if (end == std::string::npos) end = bytes.size();
    if (end > start) input.overrides.push_back(bytes.substr(start, end - start));
    start = end + 1;
  }
  return input;
}

}  // namespace

void run_scene_input(const std::uint8_t* data, std::size_t size) {
  const SceneInput input = split_input(std::string(reinterpret_cast<const char*>(data), size));
  try {
    const Scene scene = load_scene_text(input.text, "fuzz.json", input.overrides);
    SizeLimits limits;
    limits.max_particles = fuzz_max_particles;
    check_scene_size(scene, limits);
    if (scene.dimension == 2)
      (void)build_world<2>(scene);
    else
      (void)build_world<3>(scene);
  } catch (const SceneError&) {
    // Bad input, reported as such: what the scene format promises.
  } catch (const std::exception& error) {
    std::fprintf(stderr, "bad input escaped as %s\n", error.what());
    std::abort();
  }
}

}  // namespace ipsph::fuzz
