#include "scenes/json_reader.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <utility>

namespace ipsph {

namespace {

/// A message part cut to a readable length: a field path or a found value can be as long as
/// the file (a key of a megabyte, a --set value).
std::string bounded(const std::string& text, std::size_t limit = 240) {
  return text.size() <= limit ? text : text.substr(0, limit - 3) + "...";
}

std::string field_message(const std::string& file, const std::string& field,
                          const std::string& expected, const std::string& got) {
  std::string message = bounded(file) + ": field '" + bounded(field) + "': expected " + expected;
  if (!got.empty()) message += ", got " + bounded(got);
  return message;
}

}  // namespace

SceneError::SceneError(std::string file, std::string field, std::string expected, std::string got)
    : std::runtime_error(field_message(file, field, expected, got)),
      file_(std::move(file)),
      field_(std::move(field)),
      expected_(std::move(expected)),
      got_(std::move(got)) {}

SceneError::SceneError(std::string file, std::string message)
    : std::runtime_error(file + ": " + message), file_(std::move(file)) {}

SceneError SceneError::about_file(std::string file, const std::string& problem) {
  return SceneError(std::move(file), problem);
}

namespace scene_json {

namespace {

/// JSON text of a scalar, never throwing on a string cut inside a UTF-8 sequence.
std::string dump_scalar(const json& value) {
  return value.dump(-1, ' ', false, json::error_handler_t::replace);
}

/// Appends the JSON text of `value` to `out` until `out` holds more than `limit` characters:
/// each level adds a bracket, so the recursion is as shallow as the limit however deep the
/// value (a whole dump of a deeply nested value overflows the stack).
void describe_into(const json& value, std::string& out, std::size_t limit) {
  if (value.is_string()) {
    const std::string& text = value.get_ref<const std::string&>();
    out += dump_scalar(json(text.substr(0, limit + 1)));
    return;
  }
  if (!value.is_structured()) {
    out += dump_scalar(value);
    return;
  }
  out += value.is_object() ? '{' : '[';
  bool first = true;
  for (auto it = value.begin(); it != value.end(); ++it) {
    if (out.size() > limit) return;
    if (!first) out += ',';
    first = false;
    if (value.is_object()) out += dump_scalar(json(it.key().substr(0, limit + 1))) + ':';
    describe_into(it.value(), out, limit);
  }
  out += value.is_object() ? '}' : ']';
}

}  // namespace

std::string describe(const json& value) {
  std::string text;
  describe_into(value, text, 60);
  if (text.size() > 60) text = text.substr(0, 57) + "...";
  return text;
}

std::string format_number(double value) { return json(value).dump(); }

std::string format_vector(const std::vector<double>& values) { return json(values).dump(); }

namespace {

std::string join_quoted(const std::vector<std::string>& words) {
  std::string text;
  for (const std::string& word : words) text += (text.empty() ? "\"" : ", \"") + word + "\"";
  return text;
}

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

/// The allowed key a typo most likely meant, or "" if none is close.
std::string closest_key(const std::string& key, const std::vector<std::string>& allowed) {
  std::string best;
  std::size_t best_distance = std::max<std::size_t>(2, key.size() / 3) + 1;
  for (const std::string& candidate : allowed) {
    const std::size_t distance = edit_distance(key, candidate);
    if (distance < best_distance) {
      best = candidate;
      best_distance = distance;
    }
  }
  return best;
}

const char* number_kind(Bound bound) {
  return bound == Bound::positive ? "a positive number" : "a non-negative number";
}

const char* const missing = "nothing (the field is required)";

}  // namespace

ObjectReader::ObjectReader(const json& object, std::string path, const std::string& file)
    : object_(object), path_(std::move(path)), file_(file) {
  if (!object_.is_object()) throw SceneError(file_, path_, "an object", describe(object_));
}

ObjectReader::ObjectReader(const json& object, std::string path, const std::string& file,
                           const std::vector<std::string>& allowed)
    : ObjectReader(object, std::move(path), file) {
  only_keys(allowed);
}

void ObjectReader::only_keys(const std::vector<std::string>& allowed) const {
  for (auto it = object_.begin(); it != object_.end(); ++it) {
    if (std::find(allowed.begin(), allowed.end(), it.key()) != allowed.end()) continue;
    const std::string suggestion = closest_key(it.key(), allowed);
    fail(it.key(), "one of the keys " + join_quoted(allowed),
         "an unknown key" + (suggestion.empty() ? "" : " (did you mean '" + suggestion + "'?)"));
  }
}

std::string ObjectReader::field(const std::string& key) const {
  return path_.empty() ? key : path_ + "." + key;
}

const json* ObjectReader::find(const std::string& key, Presence presence,
                               const char* expected) const {
  const auto it = object_.find(key);
  if (it != object_.end()) return &*it;
  if (presence == Presence::required) fail(key, expected, missing);
  return nullptr;
}

void ObjectReader::fail(const std::string& key, const std::string& expected,
                        const std::string& got) const {
  throw SceneError(file_, field(key), expected, got);
}

void ObjectReader::number(const std::string& key, double& out, Bound bound,
                          Presence presence) const {
  const json* value = find(key, presence, number_kind(bound));
  if (!value) return;
  const double parsed = value->is_number() ? value->get<double>() : std::nan("");
  const bool valid = std::isfinite(parsed) && (bound == Bound::positive ? parsed > 0 : parsed >= 0);
  if (!valid) fail(key, number_kind(bound), describe(*value));
  out = parsed;
}

void ObjectReader::integer(const std::string& key, int& out, int minimum, Presence presence) const {
  const std::string expected = minimum == 0   ? "a non-negative integer"
                               : minimum == 1 ? "a positive integer"
                                              : "an integer of at least " + std::to_string(minimum);
  const json* value = find(key, presence, expected.c_str());
  if (!value) return;
  // Unsigned values beyond LLONG_MAX wrap negative here and fail the range test as they should.
  const bool valid = value->is_number_integer() && value->get<long long>() >= minimum &&
                     value->get<long long>() <= INT_MAX;
  if (!valid) fail(key, expected, describe(*value));
  out = static_cast<int>(value->get<long long>());
}

void ObjectReader::boolean(const std::string& key, bool& out) const {
  const json* value = find(key);
  if (!value) return;
  if (!value->is_boolean()) fail(key, "true or false", describe(*value));
  out = value->get<bool>();
}

void ObjectReader::boolean_or_choice(const std::string& key, std::string& out,
                                     const std::vector<std::string>& words) const {
  const json* value = find(key);
  if (!value) return;
  const bool valid = value->is_boolean() ||
                     (value->is_string() &&
                      std::find(words.begin(), words.end(), value->get<std::string>()) != words.end());
  if (!valid) fail(key, "true, false or " + join_quoted(words), describe(*value));
  out = value->is_boolean() ? (value->get<bool>() ? "true" : "false") : value->get<std::string>();
}

void ObjectReader::string(const std::string& key, std::string& out, Presence presence) const {
  const json* value = find(key, presence, "a string");
  if (!value) return;
  if (!value->is_string()) fail(key, "a string", describe(*value));
  out = value->get<std::string>();
}

void ObjectReader::choice(const std::string& key, std::string& out,
                          const std::vector<std::string>& allowed, Presence presence) const {
  const std::string expected = "one of " + join_quoted(allowed);
  const json* value = find(key, presence, expected.c_str());
  if (!value) return;
  const bool valid = value->is_string() && std::find(allowed.begin(), allowed.end(),
                                                     value->get<std::string>()) != allowed.end();
  if (!valid) fail(key, expected, describe(*value));
  out = value->get<std::string>();
}

void ObjectReader::vector(const std::string& key, std::vector<double>& out, std::size_t size,
                          Presence presence) const {
  const std::string expected = "an array of " + std::to_string(size) + " numbers";
  const json* value = find(key, presence, expected.c_str());
  if (!value) return;
  const bool valid = value->is_array() && value->size() == size &&
                     std::all_of(value->begin(), value->end(), [](const json& entry) {
                       return entry.is_number() && std::isfinite(entry.get<double>());
                     });
  if (!valid) fail(key, expected, describe(*value));
  out = value->get<std::vector<double>>();
}

const json* ObjectReader::array(const std::string& key, Presence presence) const {
  const json* value = find(key, presence, "an array");
  if (value && !value->is_array()) fail(key, "an array", describe(*value));
  return value;
}

}  // namespace scene_json

}  // namespace ipsph
