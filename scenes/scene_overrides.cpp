// Loading a scene file: reading the JSON, applying the `--set` overrides, and saying which
// override made a field wrong when the parsed scene is refused.
#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <utility>

#include "scenes/json_text.hpp"
#include "scenes/scene_parser.hpp"

namespace ipsph {

using nlohmann::json;

namespace {

/// One step of an override path: a key, or an array index written as `.0` or `[0]`.
struct PathStep {
  std::string text;
  bool bracketed = false;  // `[n]`: must index an array
};

bool is_index(const std::string& text) {
  return !text.empty() &&
         std::all_of(text.begin(), text.end(), [](char c) { return c >= '0' && c <= '9'; });
}

/// The largest scene file read (the shipped scenes are a few kB): a device or a runaway file
/// is refused rather than read until memory runs out.
constexpr std::size_t max_scene_bytes = std::size_t{64} << 20;

std::vector<PathStep> split_path(const std::string& path, const std::string& override_text,
                                 const std::string& file) {
  const auto malformed = [&]() {
    return SceneError(file, path, "a field path such as fluid.bulk_modulus or blocks[0].min",
                      "--set " + override_text);
  };
  std::vector<PathStep> steps;
  std::size_t start = 0;
  while (true) {
    const std::size_t dot = path.find('.', start);
    const std::string segment =
        path.substr(start, dot == std::string::npos ? std::string::npos : dot - start);
    const std::size_t bracket = segment.find('[');
    const std::string key = segment.substr(0, bracket);
    if (key.empty()) throw malformed();
    steps.push_back({key, false});
    std::size_t pos = bracket;
    while (pos != std::string::npos) {
      const std::size_t close = segment.find(']', pos);
      if (close == std::string::npos) throw malformed();
      const std::string index = segment.substr(pos + 1, close - pos - 1);
      if (!is_index(index)) throw malformed();
      steps.push_back({index, true});
      pos = close + 1;
      if (pos == segment.size()) break;
      if (segment[pos] != '[') throw malformed();
    }
    if (dot == std::string::npos) break;
    start = dot + 1;
  }
  if (steps.size() > static_cast<std::size_t>(scene_json::max_nesting_depth))
    throw SceneError(
        file, path,
        "a field path of at most " + std::to_string(scene_json::max_nesting_depth) + " steps",
        "--set " + override_text);
  return steps;
}

/// Whether an error about `field` concerns the field an override set at `path`: the same
/// field, one inside it, or one containing it.
bool concerns(const std::string& field, const std::string& path) {
  const auto within = [](const std::string& inner, const std::string& outer) {
    return inner.size() > outer.size() && inner.compare(0, outer.size(), outer) == 0 &&
           (inner[outer.size()] == '.' || inner[outer.size()] == '[');
  };
  return field == path || within(field, path) || within(path, field);
}

/// The path of the object holding `path`'s field: `blocks[0]` for `blocks[0].velocity`.
std::string parent_path(const std::string& path) {
  const std::size_t last = path.find_last_of(".[");
  return last == std::string::npos ? "" : path.substr(0, last);
}

/// The value of an override. `--set kernel=wendland_c2` should not need shell-escaped quotes:
/// what is not JSON is a string (then it must be UTF-8, as summary.json will hold it).
json override_value(const std::string& text, const std::string& field,
                    const std::string& override_text, const std::string& file) {
  json value = scene_json::parse_json_text(text, file, field, /*syntax_errors_throw=*/false);
  if (!value.is_discarded()) return value;
  value = text;
  try {
    (void)value.dump();
  } catch (const json::type_error&) {
    throw SceneError(file, field, "a JSON value or UTF-8 text",
                     "invalid UTF-8 in --set " + override_text);
  }
  return value;
}

/// The text of the scene file at `path`, at most max_scene_bytes.
std::string read_scene_file(const std::string& path) {
  if (std::filesystem::is_directory(path))
    throw SceneError::about_file(path, "cannot open the scene file: it is a directory");
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw SceneError::about_file(
        path, std::string("cannot open the scene file: ") + std::strerror(errno));
  std::string text;
  char buffer[1 << 16];
  while (in.read(buffer, sizeof buffer) || in.gcount() > 0) {
    text.append(buffer, static_cast<std::size_t>(in.gcount()));
    if (text.size() > max_scene_bytes)
      throw SceneError::about_file(
          path, "the scene file is larger than " + std::to_string(max_scene_bytes >> 20) + " MiB");
  }
  return text;
}

}  // namespace

std::string apply_override(json& document, const std::string& override_text,
                           const std::string& file_for_messages) {
  const std::string& file = file_for_messages;
  const std::size_t equals = override_text.find('=');
  if (equals == std::string::npos || equals == 0)
    throw SceneError(file, override_text, "an override of the form a.b.c=value",
                     "--set " + override_text);
  const std::string path = override_text.substr(0, equals);
  const std::string text = override_text.substr(equals + 1);

  json* node = &document;
  std::string walked;
  for (const PathStep& step : split_path(path, override_text, file)) {
    if (node->is_array()) {
      if (!is_index(step.text))
        throw SceneError(file, walked, "an array index (" + walked + ".0 or " + walked + "[0])",
                         "'" + step.text + "' in --set " + override_text);
      // More digits than any array can have indices: refused before std::stoul overflows.
      const bool too_long = step.text.size() > 9;
      const std::size_t index = too_long ? node->size() : std::stoul(step.text);
      walked += "[" + step.text + "]";
      if (index >= node->size())
        throw SceneError(file, walked,
                         "an index below " + std::to_string(node->size()) + " (the array's length)",
                         "--set " + override_text);
      node = &(*node)[index];
    } else if ((node->is_object() || node->is_null()) && !step.bracketed) {
      walked += (walked.empty() ? "" : ".") + step.text;
      node = &(*node)[step.text];  // an absent field is created; parse_scene judges the name
    } else {
      const std::string kind = node->is_null() ? "nothing" : std::string("a ") + node->type_name();
      throw SceneError(file, walked,
                       step.bracketed ? "an array" : "an object with the field '" + step.text + "'",
                       kind + " (in --set " + override_text + ")");
    }
  }
  *node = override_value(text, walked, override_text, file);
  return walked;
}

Scene load_scene(const std::string& path, const std::vector<std::string>& overrides) {
  return load_scene_text(read_scene_file(path), path, overrides);
}

Scene load_scene_text(const std::string& text, const std::string& path,
                      const std::vector<std::string>& overrides) {
  json document = scene_json::parse_json_text(text, path, "");
  std::vector<std::pair<std::string, std::string>> overridden;  // (field path, override)
  for (const std::string& override_text : overrides)
    overridden.emplace_back(apply_override(document, override_text, path), override_text);
  try {
    return parse_scene(document, path);
  } catch (const SceneError& error) {
    // Say which override made the field wrong: the file alone would not explain it.
    for (auto it = overridden.rbegin(); it != overridden.rend(); ++it)
      if (concerns(error.field(), it->first))
        throw SceneError(error.file(), error.field(), error.expected(),
                         error.got() + " (set by --set " + it->second + ")");
    // An override of a sibling can be the cause too: `colliders.0.type=sphere` makes the
    // box's `min` an unknown key.
    for (auto it = overridden.rbegin(); it != overridden.rend(); ++it)
      if (concerns(error.field(), parent_path(it->first)))
        throw SceneError(error.file(), error.field(), error.expected(),
                         error.got() + " (after --set " + it->second + ")");
    throw;
  }
}

}  // namespace ipsph
