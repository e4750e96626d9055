#pragma once
// Reading JSON text with the limits a scene file needs: bounded nesting, no duplicate keys,
// no number that overflows a double. Every refusal is a SceneError naming the file and, when
// the parser got that far, the field (its JSON path). Internal to scenes/.

#include <nlohmann/json.hpp>
#include <string>

#include "scenes/scene_error.hpp"

namespace ipsph::scene_json {

/// Deepest nesting of objects and arrays a scene may use (the format needs 4 levels).
inline constexpr int max_nesting_depth = 64;

/// Parses `text`. `file` names it in errors; `root` is the JSON path of the parsed value in
/// the scene ("" for a whole file, the field an override sets for a `--set` value). Throws
/// SceneError for nesting deeper than max_nesting_depth, a duplicate key and, when
/// `syntax_errors_throw` is set, malformed JSON (a number that overflows, NaN, Infinity, a
/// syntax error); otherwise malformed JSON returns a discarded value.
nlohmann::json parse_json_text(const std::string& text, const std::string& file,
                               const std::string& root, bool syntax_errors_throw = true);

}  // namespace ipsph::scene_json
