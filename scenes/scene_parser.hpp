#pragma once
// Reading a scene file: JSON -> validated Scene (the format is documented in docs/scenes.md).
//
// Validation is strict because a typo in a scene must not silently run a different
// simulation: an unknown key, a wrong type, a missing required field, an out-of-range value or
// a block that samples no fluid is an error naming the file, the field (as a JSON path such as
// `blocks[0].min`) and what was expected.

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "scenes/scene.hpp"
#include "scenes/scene_error.hpp"

namespace ipsph {

/// Validates a scene document and fills the Scene; `file_for_messages` names it in errors and
/// becomes Scene::file (and the default name). Throws SceneError.
Scene parse_scene(const nlohmann::json& document, const std::string& file_for_messages);

/// Reads the scene file at `path`, applies the overrides in order, then validates it. The JSON
/// must nest at most 64 levels, hold each key once per object and no number beyond a double.
/// Each override is `a.b.c=value`: the value is parsed as JSON if it parses, else taken as a
/// string; array entries are addressed as `blocks.0.velocity` or `blocks[0].velocity`. An
/// override must name a field the format knows (it may be absent from the file). Throws
/// SceneError; an error in an overridden field says which override set it.
Scene load_scene(const std::string& path, const std::vector<std::string>& overrides = {});

/// load_scene on the text of a scene file (`path` names it in errors): what the fuzz target
/// drives. Throws SceneError.
Scene load_scene_text(const std::string& text, const std::string& path,
                      const std::vector<std::string>& overrides = {});

/// Applies one `a.b.c=value` override to a scene document (used by load_scene; exposed for the
/// tools that edit scenes) and returns the field's JSON path (`blocks[0].velocity`). Throws
/// SceneError for a malformed override or a path that cannot exist (an index out of range, a
/// field inside a number); whether the field is known is decided by parse_scene.
std::string apply_override(nlohmann::json& document, const std::string& override_text,
                           const std::string& file_for_messages);

}  // namespace ipsph
