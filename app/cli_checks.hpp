#pragma once
// Checks of the command line that the option parser cannot make alone: numbers that must be
// positive and finite, an output folder that can be made, and a scene that is not too large
// to set up. All run before anything is written, so bad input exits 2 leaving no files.

#include <string>
#include <vector>

#include "scenes/scene_size.hpp"

namespace ipsph::cli {

/// The most OpenMP threads `--threads` accepts (0 means the OpenMP default).
inline constexpr int max_threads = 1024;

/// Validators in CLI11's form: "" when `text` is acceptable, else what is wrong with it.
std::string positive_finite(const std::string& text);
std::string non_negative_finite(const std::string& text);

/// Throws std::invalid_argument naming `option` unless `folder` is a folder that exists and
/// is writable, or can be created (its nearest existing ancestor is a writable folder).
void check_output_folder(const std::string& option, const std::string& folder);

/// Loads the scene (throws SceneError for bad input), holds it to the size limits and returns
/// the size estimate.
SizeEstimate check_scene_input(const std::string& scene_path, const std::vector<std::string>& overrides,
                               const SizeLimits& limits);

}  // namespace ipsph::cli
