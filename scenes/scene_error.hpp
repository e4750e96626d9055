#pragma once
// The error of a scene that cannot be used (see scenes/scene_parser.hpp).

#include <stdexcept>
#include <string>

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

}  // namespace ipsph
