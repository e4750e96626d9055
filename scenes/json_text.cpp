#include "scenes/json_text.hpp"

#include <set>
#include <utility>
#include <vector>

namespace ipsph::scene_json {

using nlohmann::json;

namespace {

/// One open object or array while parsing, and where the parser is inside it.
struct OpenValue {
  bool is_array = false;
  std::string path;            // JSON path of this value
  std::size_t next_index = 0;  // array: index of the element being read
  std::set<std::string> keys;  // object: the keys seen so far
  std::string key;             // object: the key whose value is being read ("" between)
};

/// Follows the parser's events to know the JSON path it is at, and refuses what the scene
/// format cannot hold (nesting, duplicate keys) before the document is complete.
class PathTracker {
 public:
  PathTracker(const std::string& file, std::string root) : file_(file), root_(std::move(root)) {}

  /// The JSON path of the value the parser is reading ("" before the first key of the top).
  std::string current() const {
    if (open_.empty()) return root_;
    const OpenValue& top = open_.back();
    if (top.is_array) return top.path + "[" + std::to_string(top.next_index) + "]";
    if (top.key.empty()) return top.path;
    return top.path.empty() ? top.key : top.path + "." + top.key;
  }

  bool on_event(json::parse_event_t event, const json& parsed) {
    switch (event) {
      case json::parse_event_t::object_start:
      case json::parse_event_t::array_start:
        open(event == json::parse_event_t::array_start);
        break;
      case json::parse_event_t::key:
        add_key(parsed.get<std::string>());
        break;
      case json::parse_event_t::object_end:
      case json::parse_event_t::array_end:
        open_.pop_back();
        value_done();
        break;
      case json::parse_event_t::value:
        value_done();
        break;
    }
    return true;
  }

 private:
  void open(bool is_array) {
    const std::string path = current();
    if (static_cast<int>(open_.size()) >= max_nesting_depth)
      throw SceneError(
          file_, path,
          "at most " + std::to_string(max_nesting_depth) + " levels of nested objects and arrays",
          "deeper nesting");
    open_.push_back(OpenValue{is_array, path, 0, {}, ""});
  }

  void add_key(const std::string& key) {
    OpenValue& top = open_.back();
    if (!top.keys.insert(key).second) {
      top.key = key;
      throw SceneError(file_, current(), "each key once in an object",
                       "a second '" + key + "' (JSON would keep only the last)");
    }
    top.key = key;
  }

  void value_done() {
    if (open_.empty()) return;
    OpenValue& top = open_.back();
    if (top.is_array)
      ++top.next_index;
    else
      top.key.clear();
  }

  const std::string& file_;
  std::string root_;
  std::vector<OpenValue> open_;
};

/// nlohmann's message without its "[json.exception.parse_error.101] " tag.
std::string parser_message(const json::exception& error) {
  std::string message = error.what();
  const std::size_t tag_end = message.find("] ");
  if (tag_end != std::string::npos) message = message.substr(tag_end + 2);
  return message;
}

}  // namespace

json parse_json_text(const std::string& text, const std::string& file, const std::string& root,
                     bool syntax_errors_throw) {
  PathTracker tracker(file, root);
  const json::parser_callback_t callback = [&tracker](int, json::parse_event_t event,
                                                      json& parsed) {
    return tracker.on_event(event, parsed);
  };
  try {
    return json::parse(text, callback);
  } catch (const json::exception& error) {
    // A syntax error, or a number beyond a double (nlohmann reports 1e999 as out_of_range).
    if (!syntax_errors_throw) return json::value_t::discarded;
    const std::string where = tracker.current();
    const std::string message = "malformed JSON: " + parser_message(error);
    if (where.empty()) throw SceneError::about_file(file, message);
    throw SceneError(file, where, "a JSON value (finite numbers; no NaN or Infinity)", message);
  }
}

}  // namespace ipsph::scene_json
