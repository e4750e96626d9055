// Bad input (issue 11): every class is exit status 2 from the `ipsph` executable, with a
// message naming the file (or the option) and the field, within seconds, and nothing written:
// no output folder, no stale file beside the inputs.

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <set>
#include <string>
#include <vector>

#include "scenes/build_world.hpp"
#include "scenes/scene_parser.hpp"
#include "test_support.hpp"

namespace ipsph {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing_support::TempFolder;

/// A small valid 2D scene (a few hundred particles); each test breaks one thing in it.
const char* const small_scene = R"({
  "dimension": 2,
  "particle_spacing": 0.01,
  "fluid": {"rest_density": 1000, "bulk_modulus": 1e6},
  "gravity": [0, -9.81],
  "end_time": 0.1,
  "blocks": [{"min": [0, 0], "max": [0.1, 0.1]}],
  "colliders": [{"type": "box", "min": [0, 0], "max": [0.2, 0.2]}]
})";

struct Outcome {
  int exit_code = -1;  // -1: killed by a signal
  std::string error;   // stderr
  double seconds = 0;
};

/// One bad-input case: a scene text (written as scene.json in a fresh folder) and the
/// arguments after `ipsph run scene.json --out out`.
class BadInput {
 public:
  explicit BadInput(const std::string& scene_text = small_scene) {
    std::ofstream(folder_.path() / "scene.json") << scene_text;
  }
  const fs::path& folder() const { return folder_.path(); }

  /// Runs `ipsph <command> scene.json --out out <arguments>` in the folder (`--out out` unless
  /// the arguments name a folder).
  Outcome run(const std::string& arguments, const std::string& command = "run") const {
    const fs::path err = folder_.path() / "stderr.txt";
    const bool names_out = arguments.find("--out ") != std::string::npos;
    const std::string line = "cd '" + folder_.path().string() + "' && " + IPSPH_BINARY + " " +
                             command + " scene.json " + (names_out ? "" : "--out out ") +
                             "--quiet --no-" + (command == "run" ? "frames " : "plot ") +
                             arguments + " > /dev/null 2> stderr.txt";
    const auto start = std::chrono::steady_clock::now();
    const int status = std::system(line.c_str());
    Outcome outcome;
    outcome.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (WIFEXITED(status)) outcome.exit_code = WEXITSTATUS(status);
    outcome.error = testing_support::read_text(err);
    fs::remove(err);
    return outcome;
  }

  /// The run exits 2 at once, says every fragment, and leaves only the inputs behind.
  void expect_refused(const std::string& arguments, const std::vector<std::string>& fragments,
                      const std::string& command = "run",
                      const std::set<std::string>& inputs = {"scene.json"}) const {
    const Outcome outcome = run(arguments, command);
    EXPECT_EQ(outcome.exit_code, 2) << arguments << "\n" << outcome.error;
    for (const std::string& fragment : fragments)
      EXPECT_NE(outcome.error.find(fragment), std::string::npos)
          << "'" << fragment << "' missing from: " << outcome.error;
    EXPECT_LT(outcome.seconds, 5.0) << "bad input took " << outcome.seconds << " s to report";
    std::set<std::string> left;
    for (const fs::directory_entry& entry : fs::directory_iterator(folder_.path()))
      left.insert(entry.path().filename().string());
    EXPECT_EQ(left, inputs) << "something was written for " << arguments;
  }

 private:
  TempFolder folder_;
};

/// small_scene with one edit applied to its JSON.
std::string edited(const std::function<void(json&)>& edit) {
  json document = json::parse(small_scene);
  edit(document);
  return document.dump(2);
}

std::string replaced(const std::string& from, const std::string& to) {
  std::string text = small_scene;
  text.replace(text.find(from), from.size(), to);
  return text;
}

// --- malformed or pathological JSON --------------------------------------------------------

TEST(BadInput, DeepNestingIsRefusedNamingTheDepth) {
  std::string deep;
  for (int i = 0; i < 100000; ++i) deep += "{\"a\":";
  deep += "1";
  for (int i = 0; i < 100000; ++i) deep += "}";
  BadInput(deep).expect_refused("", {"scene.json: field 'a.a.a", "at most 64 levels"});
  // The same nesting as a --set value (as deep as one command-line argument can hold).
  std::string deep_array(1000, '[');
  deep_array += std::string(1000, ']');
  BadInput().expect_refused("--set 'blocks=" + deep_array + "'", {"field 'blocks", "64 levels"});
}

TEST(BadInput, OverflowingNumberNamesTheField) {
  BadInput(replaced("1e6", "1e999"))
      .expect_refused("", {"scene.json: field 'fluid.bulk_modulus'", "number overflow"});
  // Through --set the text is not a number: the field says what it expected.
  BadInput().expect_refused("--set fluid.bulk_modulus=1e999",
                            {"field 'fluid.bulk_modulus'", "positive number", "--set"});
}

TEST(BadInput, DuplicateKeyNamesTheKeyPath) {
  BadInput(replaced("\"bulk_modulus\": 1e6", "\"bulk_modulus\": 1e6, \"bulk_modulus\": 2e6"))
      .expect_refused("", {"scene.json: field 'fluid.bulk_modulus'", "each key once"});
}

TEST(BadInput, NanAndInfinityLiteralsNameTheField) {
  BadInput(replaced("1000,", "NaN,"))
      .expect_refused("", {"scene.json: field 'fluid.rest_density'", "malformed JSON"});
  BadInput(replaced("0.1,", "Infinity,"))
      .expect_refused("", {"scene.json: field 'end_time'", "malformed JSON"});
}

// --- physical values -----------------------------------------------------------------------

TEST(BadInput, NonPositiveOrNonFinitePhysicalValuesNameTheField) {
  BadInput(edited([](json& s) {
    s["particle_spacing"] = 0;
  })).expect_refused("", {"scene.json: field 'particle_spacing'", "positive"});
  BadInput(edited([](json& s) {
    s["fluid"]["rest_density"] = -1;
  })).expect_refused("", {"field 'fluid.rest_density'", "positive"});
  BadInput(edited([](json& s) {
    s["output_interval"] = 0;
  })).expect_refused("", {"field 'output_interval'", "positive"});
  BadInput().expect_refused("--set fluid.bulk_modulus=inf",
                            {"field 'fluid.bulk_modulus'", "positive number"});
  BadInput().expect_refused("--set gravity=[0,nan]", {"field 'gravity'", "2 numbers"});
  BadInput().expect_refused("--set solvers.ip.dt=-1", {"field 'solvers.ip.dt'", "positive"});
}

TEST(BadInput, SupportRadiusFactorOutOfRange) {
  BadInput().expect_refused("--set support_radius_factor=1e6",
                            {"field 'support_radius_factor'", "from 1.0 to 6.0"});
  BadInput().expect_refused("--set support_radius_factor=0.5", {"field 'support_radius_factor'"});
}

// --- sizes ---------------------------------------------------------------------------------

TEST(BadInput, ParticleCountAboveTheLimitIsRefusedAtOnce) {
  // 10^9 particles: refused from the estimate, before anything is allocated.
  BadInput().expect_refused(
      "--set particle_spacing=3e-6",
      {"field 'particle_spacing'", "at most 5000000 particles", "--max-particles", "blocks[0]"});
  // The limit is an option: the small scene is over a limit of 100.
  BadInput().expect_refused("--max-particles 100", {"at most 100 particles"});
  BadInput().expect_refused("--max-particles 0", {"--max-particles"});
}

TEST(BadInput, MemoryEstimateAboveTheLimitIsRefused) {
  BadInput().expect_refused("--max-memory 1e-6",
                            {"field 'particle_spacing'", "GiB", "--max-memory"});
}

TEST(BadInput, HugeColliderExtentIsRefusedAtOnce) {
  BadInput().expect_refused("--set 'colliders[0].max=[1e9,0.2]'",
                            {"particle spacings along every axis", "colliders[0]"});
  BadInput().expect_refused("--set 'colliders[0].max=[1.5e3,1.5e3]' --set particle_spacing=0.002",
                            {"at most 5000000 particles", "colliders[0]"});
}

// --- geometry ------------------------------------------------------------------------------

TEST(BadInput, OverlappingBlocksNameBothBlocks) {
  const std::string coincident = edited([](json& s) { s["blocks"].push_back(s["blocks"][0]); });
  BadInput(coincident).expect_refused("", {"field 'blocks[1]'", "blocks[0]", "overlap"});
  const std::string sphere_in_box = edited([](json& s) {
    s["blocks"].push_back({{"shape", "sphere"}, {"center", {0.14, 0.1}}, {"radius", 0.05}});
  });
  BadInput(sphere_in_box).expect_refused("", {"field 'blocks[1]'", "blocks[0]"});
  // Blocks that share a face touch without overlapping: accepted (checked by parsing).
  const std::string touching = edited([](json& s) {
    s["blocks"].push_back({{"min", {0.1, 0.0}}, {"max", {0.2, 0.1}}});
  });
  EXPECT_NO_THROW(load_scene_text(touching, "touching.json"));
}

TEST(BadInput, BlockInsideAColliderSolidNamesBlockAndCollider) {
  BadInput().expect_refused("--set 'blocks[0].max=[0.3,0.1]'",
                            {"field 'blocks[0]'", "box container colliders[0]"});
  const std::string behind_floor = edited([](json& s) {
    s["colliders"].push_back({{"type", "half_space"}, {"normal", {0, 1}}, {"point", {0, 0.05}}});
  });
  BadInput(behind_floor).expect_refused("", {"field 'blocks[0]'", "half-space colliders[1]"});
  const std::string in_obstacle = edited([](json& s) {
    s["colliders"].push_back({{"type", "sphere"}, {"center", {0.05, 0.05}}, {"radius", 0.5}});
  });
  BadInput(in_obstacle).expect_refused("", {"field 'blocks[0]'", "sphere obstacle colliders[1]"});
}

TEST(BadInput, InitialParticleOnAColliderNamesParticleAndCollider) {
  // The parser refuses such scenes by their blocks; build_world checks every particle too
  // (what a scene made in code, or a rounding the block check lets through, relies on).
  Scene scene = load_scene_text(small_scene, "scene.json");
  scene.colliders[0].max = {0.2, 0.055};  // the top row of particles sits at y = 0.095
  try {
    (void)build_world<2>(scene);
    FAIL() << "a particle outside the box container was accepted";
  } catch (const SceneError& error) {
    const std::string message = error.what();
    EXPECT_EQ(error.field(), "colliders[0]") << message;
    EXPECT_NE(message.find("particle "), std::string::npos) << message;
    EXPECT_NE(message.find("distance > 0"), std::string::npos) << message;
  }
  // A particle exactly at the barrier distance d_hat = s / 2 from a wall stays valid: the
  // shipped tanks start so.
  EXPECT_NO_THROW(build_world<2>(load_scene_text(small_scene, "scene.json")));
}

// --- command-line values -------------------------------------------------------------------

TEST(BadInput, CommandLineValuesOutOfRangeNameTheOption) {
  const BadInput input;
  for (const char* threads : {"-1", "100000", "nan"})
    input.expect_refused(std::string("--threads ") + threads, {"--threads"});
  for (const char* option : {"--dt", "--end-time"})
    for (const char* value : {"0", "-1", "nan", "inf"})
      input.expect_refused(std::string(option) + " " + value, {option});
  for (const char* budget : {"-1", "nan", "inf"})
    input.expect_refused(std::string("--budget ") + budget, {"--budget"});
  for (const char* value : {"0", "-1", "nan"})
    input.expect_refused(std::string("--dts ") + value, {"--dts"}, "compare");
  input.expect_refused("--threads 100000", {"--threads"}, "compare");
  input.expect_refused("--budget -1", {"--budget"}, "compare");
}

TEST(BadInput, ZeroThreadsAndZeroBudgetKeepTheirMeaning) {
  const BadInput input;
  const Outcome outcome = input.run("--threads 0 --budget 0 --end-time 0.002 --dt 0.001");
  EXPECT_EQ(outcome.exit_code, 0) << outcome.error;
  EXPECT_TRUE(fs::is_regular_file(input.folder() / "out" / "summary.json"));
}

TEST(BadInput, HugeSetIndexNamesTheOverride) {
  BadInput().expect_refused("--set blocks.99999999999999999999.min=1",
                            {"field 'blocks[99999999999999999999]'", "an index below 1",
                             "--set blocks.99999999999999999999.min=1"});
  BadInput().expect_refused("--set 'blocks[4294967296].min=1'", {"an index below 1"});
}

TEST(BadInput, UnusableOutputFolderIsRefusedWithoutWriting) {
  const BadInput input;
  std::ofstream(input.folder() / "a_file") << "keep";
  const std::set<std::string> inputs = {"scene.json", "a_file"};
  input.expect_refused("--out a_file", {"--out a_file", "expected a folder"}, "run", inputs);
  input.expect_refused("--out a_file/sub", {"--out a_file/sub", "cannot be created"}, "run",
                       inputs);
  input.expect_refused("--out a_file", {"--out a_file"}, "compare", inputs);
  EXPECT_EQ(testing_support::read_text(input.folder() / "a_file"), "keep");
}

}  // namespace
}  // namespace ipsph
