#pragma once
// The generic layer of the scene parser: a JSON object read field by field by typed readers,
// each failing with a SceneError that names the file, the field's JSON path, what was expected
// and what was found. Internal to scenes/.

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "scenes/scene.hpp"
#include "scenes/scene_error.hpp"

namespace ipsph::scene_json {

using nlohmann::json;

/// A JSON value as a message shows it: strings quoted, long values cut short.
std::string describe(const json& value);
std::string format_number(double value);
std::string format_vector(const std::vector<double>& values);

enum class Presence { optional, required };
enum class Bound { positive, non_negative };

/// One JSON object of the scene, read field by field. Each reader leaves its output at the
/// struct default when an optional key is absent, and throws SceneError naming the field's
/// JSON path otherwise.
class ObjectReader {
 public:
  ObjectReader(const json& object, std::string path, const std::string& file);
  ObjectReader(const json& object, std::string path, const std::string& file,
               const std::vector<std::string>& allowed);

  /// Rejects every key not in `allowed`: checked before the fields are read, so a misspelt
  /// required field reports the typo rather than a missing field.
  void only_keys(const std::vector<std::string>& allowed) const;

  std::string field(const std::string& key) const;

  /// The value at `key`, or nullptr if it is absent and optional.
  const json* find(const std::string& key, Presence presence = Presence::optional,
                   const char* expected = "a value") const;

  [[noreturn]] void fail(const std::string& key, const std::string& expected,
                         const std::string& got) const;

  void number(const std::string& key, double& out, Bound bound,
              Presence presence = Presence::optional) const;
  void integer(const std::string& key, int& out, int minimum,
               Presence presence = Presence::optional) const;
  void boolean(const std::string& key, bool& out) const;
  /// true, false or one of `words`: a boolean comes back as "true" or "false".
  void boolean_or_choice(const std::string& key, std::string& out,
                         const std::vector<std::string>& words) const;
  void string(const std::string& key, std::string& out,
              Presence presence = Presence::optional) const;
  void choice(const std::string& key, std::string& out, const std::vector<std::string>& allowed,
              Presence presence = Presence::optional) const;

  /// A choice among a setting's words, stored as the value the word spells.
  template <typename Enum>
  void choice(const std::string& key, Enum& out, const std::vector<Spelling<Enum>>& words,
              Presence presence = Presence::optional) const {
    std::vector<std::string> allowed;
    for (const Spelling<Enum>& spelling : words) allowed.push_back(spelling.word);
    std::string word;
    choice(key, word, allowed, presence);
    for (const Spelling<Enum>& spelling : words)
      if (word == spelling.word) out = spelling.value;
  }

  /// An array of exactly `size` numbers (a point, a velocity: `size` is the scene's dimension).
  void vector(const std::string& key, std::vector<double>& out, std::size_t size,
              Presence presence = Presence::optional) const;

  /// The array at `key`, or nullptr if it is absent and optional.
  const json* array(const std::string& key, Presence presence = Presence::optional) const;

 private:
  const json& object_;
  std::string path_;
  const std::string& file_;
};

}  // namespace ipsph::scene_json
