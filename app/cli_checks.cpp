#include "app/cli_checks.hpp"

#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>

#include "scenes/scene_parser.hpp"

namespace ipsph::cli {

namespace {

/// The number `text` spells (NaN unless all of it is a number).
double parse_number(const std::string& text) {
  char* end = nullptr;
  errno = 0;
  const double value = std::strtod(text.c_str(), &end);
  if (text.empty() || end != text.c_str() + text.size()) return std::nan("");
  return value;
}

}  // namespace

std::string positive_finite(const std::string& text) {
  const double value = parse_number(text);
  if (std::isfinite(value) && value > 0) return "";
  return "expected a positive finite number, got " + text;
}

std::string non_negative_finite(const std::string& text) {
  const double value = parse_number(text);
  if (std::isfinite(value) && value >= 0) return "";
  return "expected a non-negative finite number, got " + text;
}

void check_output_folder(const std::string& option, const std::string& folder) {
  namespace fs = std::filesystem;
  const std::string name = option + " " + folder;
  if (folder.empty())
    throw std::invalid_argument(option + ": expected a folder, got an empty path");
  std::error_code error;
  const fs::file_status status = fs::status(folder, error);
  if (fs::exists(status)) {
    if (!fs::is_directory(status))
      throw std::invalid_argument(name + ": expected a folder, got an existing file");
    if (::access(folder.c_str(), W_OK | X_OK) != 0)
      throw std::invalid_argument(name + ": the folder is not writable");
    return;
  }
  // The folder will be created: its nearest existing ancestor must be a writable folder.
  fs::path ancestor = fs::absolute(folder, error).parent_path();
  while (!ancestor.empty() && !fs::exists(fs::status(ancestor, error)) &&
         ancestor != ancestor.root_path())
    ancestor = ancestor.parent_path();
  if (!fs::is_directory(fs::status(ancestor, error)))
    throw std::invalid_argument(name + ": cannot be created: " + ancestor.string() +
                                " is not a folder");
  if (::access(ancestor.c_str(), W_OK | X_OK) != 0)
    throw std::invalid_argument(name + ": cannot be created: " + ancestor.string() +
                                " is not writable");
}

SizeEstimate check_scene_input(const std::string& scene_path, const std::vector<std::string>& overrides,
                               const SizeLimits& limits) {
  const Scene scene = load_scene(scene_path, overrides);
  check_scene_size(scene, limits);
  return estimate_size(scene);
}

}  // namespace ipsph::cli
