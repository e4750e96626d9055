// Seeded mutations of whole runs (issue 11): shipped scenes with numbers scaled by 0, -1 or
// 1e300, values replaced by NaN strings or other types, keys deleted or duplicated, extreme
// --set values, run through the `ipsph` executable with a tiny end time. Whatever the input,
// the process must not die of a signal, must not hang, must exit 0, 2 or 3, and an exit 3
// must leave its summary.json (a bad-input exit 2 must leave no output folder).

#include <fcntl.h>
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "test_support.hpp"

extern char** environ;

namespace ipsph {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct Finished {
  bool timed_out = false;
  int signal = 0;      // the signal that ended it, 0 if it exited
  int exit_code = -1;  // when it exited
};

/// Runs `args` (args[0] the program) with stdout and stderr to `log`, killing it after
/// `timeout_s`.
Finished run_with_timeout(const std::vector<std::string>& args, const fs::path& log,
                          double timeout_s) {
  std::vector<char*> argv;
  for (const std::string& arg : args) argv.push_back(const_cast<char*>(arg.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  pid_t pid = 0;
  const int spawned = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  Finished finished;
  if (spawned != 0) return finished;
  const auto start = std::chrono::steady_clock::now();
  int status = 0;
  while (waitpid(pid, &status, WNOHANG) == 0) {
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >
        timeout_s) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      finished.timed_out = true;
      return finished;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (WIFSIGNALED(status)) finished.signal = WTERMSIG(status);
  if (WIFEXITED(status)) finished.exit_code = WEXITSTATUS(status);
  return finished;
}

/// One mutated run: the scene text and the extra arguments.
struct Mutant {
  std::string scene_text;
  std::vector<std::string> arguments;
  std::string description;
};

class Mutator {
 public:
  explicit Mutator(unsigned seed) : random_(seed) {}

  Mutant mutate(const json& scene) {
    Mutant mutant;
    json document = scene;
    std::string duplicate;  // a key to write twice in the text
    const int count = 1 + static_cast<int>(pick(2));
    for (int m = 0; m < count; ++m) {
      const std::vector<std::string> leaves = leaf_paths(document);
      if (leaves.empty()) break;
      const std::string path = leaves[pick(leaves.size())];
      const json::json_pointer pointer(path);
      switch (pick(6)) {
        case 0:
        case 1:
          if (document.at(pointer).is_number()) {
            static const double factors[] = {0, -1, 1e300, 1e-300, 10, 0.1, 3};
            const double factor = factors[pick(7)];
            document.at(pointer) = document.at(pointer).get<double>() * factor;
            mutant.description += " " + path + "*=" + std::to_string(factor);
            break;
          }
          [[fallthrough]];
        case 2: {
          static const json replacements[] = {"NaN",          "Infinity", "-1e999", json::array(),
                                              json::object(), true,       nullptr,  "x",
                                              1e308};
          const json& value = replacements[pick(9)];
          document.at(pointer) = value;
          mutant.description += " " + path + "=" + value.dump();
          break;
        }
        case 3: {
          json& parent = document.at(pointer.parent_pointer());
          if (parent.is_array())
            parent.erase(std::stoul(pointer.back()));
          else
            parent.erase(pointer.back());
          mutant.description += " delete " + path;
          break;
        }
        case 4:
          duplicate = pointer.back();
          mutant.description += " duplicate " + duplicate;
          break;
        default: {
          static const char* const values[] = {"1e308", "-1e308", "nan", "[]", "{}",
                                               "\"x\"", "1e999",  "0",   "-1", "[[[[1]]]]"};
          std::string field = path.substr(1);
          std::replace(field.begin(), field.end(), '/', '.');
          mutant.arguments.push_back("--set");
          mutant.arguments.push_back(field + "=" + values[pick(10)]);
          mutant.description += " --set " + mutant.arguments.back();
        }
      }
    }
    mutant.scene_text = document.dump(2);
    const std::string key = "\"" + duplicate + "\":";
    const std::size_t at = duplicate.empty() ? std::string::npos : mutant.scene_text.find(key);
    if (at != std::string::npos) mutant.scene_text.insert(at, key + " 0, ");
    if (pick(2) == 0) mutant.arguments.insert(mutant.arguments.end(), {"--solver", "wcsph"});
    return mutant;
  }

 private:
  std::size_t pick(std::size_t n) {
    return std::uniform_int_distribution<std::size_t>(0, n - 1)(random_);
  }

  static std::vector<std::string> leaf_paths(const json& document) {
    std::vector<std::string> paths;
    const json leaves = document.flatten();
    for (const auto& entry : leaves.items())
      if (entry.key() != "/description") paths.push_back(entry.key());
    return paths;
  }

  std::mt19937 random_;
};

TEST(Mutation, MutatedRunsExitCleanly) {
  const fs::path scenes = fs::path(IPSPH_SOURCE_DIR) / "scenes";
  std::vector<json> shipped;
  for (const char* name :
       {"dam_break_2d.json", "hydrostatic_2d.json", "elliptical_drop_2d.json", "dam_break_3d.json"})
    shipped.push_back(json::parse(testing_support::read_text(scenes / name)));
  testing_support::TempFolder folder;
  // A longer search: IPSPH_MUTATION_SEED=<n> IPSPH_MUTATION_RUNS=<n> (docs/testing.md).
  const char* seed = std::getenv("IPSPH_MUTATION_SEED");
  const char* count = std::getenv("IPSPH_MUTATION_RUNS");
  Mutator mutator(seed ? static_cast<unsigned>(std::stoul(seed)) : 11u);
  const int runs = count ? std::stoi(count) : 80;
  int exits[4] = {0, 0, 0, 0};
  for (int run = 0; run < runs; ++run) {
    const Mutant mutant = mutator.mutate(shipped[run % shipped.size()]);
    const fs::path scene = folder.path() / ("mutant_" + std::to_string(run) + ".json");
    const fs::path out = folder.path() / ("out_" + std::to_string(run));
    std::ofstream(scene) << mutant.scene_text;
    std::vector<std::string> args = {IPSPH_BINARY,
                                     "run",
                                     scene.string(),
                                     "--out",
                                     out.string(),
                                     "--end-time",
                                     "0.003",
                                     "--threads",
                                     "1",
                                     "--no-frames",
                                     "--quiet",
                                     "--budget",
                                     "2",
                                     "--max-particles",
                                     "20000"};
    args.insert(args.end(), mutant.arguments.begin(), mutant.arguments.end());
    const fs::path log = folder.path() / "log.txt";
    const Finished finished = run_with_timeout(args, log, 60);
    const std::string what = "mutant " + std::to_string(run) + ":" + mutant.description + "\n" +
                             testing_support::read_text(log);
    EXPECT_FALSE(finished.timed_out) << what;
    EXPECT_EQ(finished.signal, 0) << what;
    const int code = finished.exit_code;
    EXPECT_TRUE(code == 0 || code == 2 || code == 3) << "exit " << code << " " << what;
    if (code == 3) {
      EXPECT_TRUE(fs::is_regular_file(out / "summary.json")) << what;
    }
    if (code == 2) {
      EXPECT_FALSE(fs::exists(out)) << what;
    }
    if (code >= 0 && code <= 3) ++exits[code];
    fs::remove_all(out);
  }
  RecordProperty("exit_0", exits[0]);
  RecordProperty("exit_2", exits[2]);
  RecordProperty("exit_3", exits[3]);
  std::printf("mutated runs: %d exit 0, %d exit 2, %d exit 3\n", exits[0], exits[2], exits[3]);
}

}  // namespace
}  // namespace ipsph
