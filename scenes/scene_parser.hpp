#pragma once
// Reading a scene file: JSON -> validated Scene (the format is documented in docs/scenes.md).
//
// Validation is strict because a typo in a scene must not silently run a different
// simulation: an unknown key, a wrong type, a missing required field, an out-of-range value or
// a block that samples no fluid is an error naming the file, the field (as a JSON path such as
// `blocks[0].min`) and what was expected.

#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "scenes/scene.hpp"

namespace ipsph {

/// A scene that cannot be used. what() reads
///   `scenes/x.json: field 'fluid.bulk_modulus': expected a positive number, got "abc"`
/// or, for problems of the file as a whole (field() empty),
///   `scenes/x.json: malformed JSON: parse error at line 3, column 5: ...`.
class SceneError : public std::runtime_error {
 public:
  /// A field that is missing, ill-typed or out of range. `got` describes what was found.
  SceneError(std::string file, std::string field, std::string expected, std::string got);

  /// A problem of the whole file (cannot open it, malformed JSON): no field.
  static SceneError about_file(std::string file, const std::string& problem);

  const std::string& file() const { return file_; }
  const std::string& field() const { return field_; }  // JSON path; empty for file problems
  const std::string& expected() const { return expected_; }
  const std::string& got() const { return got_; }

 private:
  SceneError(std::string file, std::string message);

  std::string file_, field_, expected_, got_;
};

/// Validates a scene document and fills the Scene; `file_for_messages` names it in errors and
/// becomes Scene::file (and the default name). Throws SceneError.
Scene parse_scene(const nlohmann::json& document, const std::string& file_for_messages);

/// Reads the scene file at `path`, applies the overrides in order, then validates it.
/// Each override is `a.b.c=value`: the value is parsed as JSON if it parses, else taken as a
/// string; array entries are addressed as `blocks.0.velocity` or `blocks[0].velocity`. An
/// override must name a field the format knows (it may be absent from the file). Throws
/// SceneError; an error in an overridden field says which override set it.
Scene load_scene(const std::string& path, const std::vector<std::string>& overrides = {});

/// Applies one `a.b.c=value` override to a scene document (used by load_scene; exposed for the
/// tools that edit scenes) and returns the field's JSON path (`blocks[0].velocity`). Throws
/// SceneError for a malformed override or a path that cannot exist (an index out of range, a
/// field inside a number); whether the field is known is decided by parse_scene.
std::string apply_override(nlohmann::json& document, const std::string& override_text,
                           const std::string& file_for_messages);

}  // namespace ipsph
