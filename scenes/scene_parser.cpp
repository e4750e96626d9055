#include "scenes/scene_parser.hpp"

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <utility>

namespace ipsph {

using nlohmann::json;

namespace {

std::string field_message(const std::string& file, const std::string& field,
                          const std::string& expected, const std::string& got) {
  std::string message = file + ": field '" + field + "': expected " + expected;
  if (!got.empty()) message += ", got " + got;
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

namespace {

/// A JSON value as a message shows it: strings quoted, long values cut short.
std::string describe(const json& value) {
  std::string text = value.dump();
  if (text.size() > 60) text = text.substr(0, 57) + "...";
  return text;
}

std::string format_number(double value) { return json(value).dump(); }

std::string format_vector(const std::vector<double>& values) { return json(values).dump(); }

std::string join_quoted(const std::vector<std::string>& words) {
  std::string text;
  for (const std::string& word : words) text += (text.empty() ? "\"" : ", \"") + word + "\"";
  return text;
}

const char* axis_name(int axis) { return axis == 0 ? "x" : axis == 1 ? "y" : "z"; }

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

enum class Presence { optional, required };
enum class Bound { positive, non_negative };

const char* number_kind(Bound bound) {
  return bound == Bound::positive ? "a positive number" : "a non-negative number";
}

const char* const missing = "nothing (the field is required)";

/// One JSON object of the scene, read field by field. Each reader leaves its output at the
/// struct default when an optional key is absent, and throws SceneError naming the field's
/// JSON path otherwise.
class ObjectReader {
 public:
  ObjectReader(const json& object, std::string path, const std::string& file)
      : object_(object), path_(std::move(path)), file_(file) {
    if (!object_.is_object()) throw SceneError(file_, path_, "an object", describe(object_));
  }
  ObjectReader(const json& object, std::string path, const std::string& file,
               const std::vector<std::string>& allowed)
      : ObjectReader(object, std::move(path), file) {
    only_keys(allowed);
  }

  /// Rejects every key not in `allowed`: checked before the fields are read, so a misspelt
  /// required field reports the typo rather than a missing field.
  void only_keys(const std::vector<std::string>& allowed) const {
    for (auto it = object_.begin(); it != object_.end(); ++it) {
      if (std::find(allowed.begin(), allowed.end(), it.key()) != allowed.end()) continue;
      const std::string suggestion = closest_key(it.key(), allowed);
      fail(it.key(), "one of the keys " + join_quoted(allowed),
           "an unknown key" + (suggestion.empty() ? "" : " (did you mean '" + suggestion + "'?)"));
    }
  }

  std::string field(const std::string& key) const {
    return path_.empty() ? key : path_ + "." + key;
  }

  /// The value at `key`, or nullptr if it is absent and optional.
  const json* find(const std::string& key, Presence presence = Presence::optional,
                   const char* expected = "a value") const {
    const auto it = object_.find(key);
    if (it != object_.end()) return &*it;
    if (presence == Presence::required) fail(key, expected, missing);
    return nullptr;
  }

  [[noreturn]] void fail(const std::string& key, const std::string& expected,
                         const std::string& got) const {
    throw SceneError(file_, field(key), expected, got);
  }

  void number(const std::string& key, double& out, Bound bound,
              Presence presence = Presence::optional) const {
    const json* value = find(key, presence, number_kind(bound));
    if (!value) return;
    const double parsed = value->is_number() ? value->get<double>() : std::nan("");
    const bool valid =
        std::isfinite(parsed) && (bound == Bound::positive ? parsed > 0 : parsed >= 0);
    if (!valid) fail(key, number_kind(bound), describe(*value));
    out = parsed;
  }

  void integer(const std::string& key, int& out, int minimum,
               Presence presence = Presence::optional) const {
    const std::string expected = minimum == 0 ? "a non-negative integer"
                                 : minimum == 1
                                     ? "a positive integer"
                                     : "an integer of at least " + std::to_string(minimum);
    const json* value = find(key, presence, expected.c_str());
    if (!value) return;
    // Unsigned values beyond LLONG_MAX wrap negative here and fail the range test as they should.
    const bool valid = value->is_number_integer() && value->get<long long>() >= minimum &&
                       value->get<long long>() <= INT_MAX;
    if (!valid) fail(key, expected, describe(*value));
    out = static_cast<int>(value->get<long long>());
  }

  void boolean(const std::string& key, bool& out) const {
    const json* value = find(key);
    if (!value) return;
    if (!value->is_boolean()) fail(key, "true or false", describe(*value));
    out = value->get<bool>();
  }

  void string(const std::string& key, std::string& out,
              Presence presence = Presence::optional) const {
    const json* value = find(key, presence, "a string");
    if (!value) return;
    if (!value->is_string()) fail(key, "a string", describe(*value));
    out = value->get<std::string>();
  }

  void choice(const std::string& key, std::string& out, const std::vector<std::string>& allowed,
              Presence presence = Presence::optional) const {
    const std::string expected = "one of " + join_quoted(allowed);
    const json* value = find(key, presence, expected.c_str());
    if (!value) return;
    const bool valid = value->is_string() && std::find(allowed.begin(), allowed.end(),
                                                       value->get<std::string>()) != allowed.end();
    if (!valid) fail(key, expected, describe(*value));
    out = value->get<std::string>();
  }

  /// An array of exactly `size` numbers (a point, a velocity: `size` is the scene's dimension).
  void vector(const std::string& key, std::vector<double>& out, std::size_t size,
              Presence presence = Presence::optional) const {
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

  /// The array at `key`, or nullptr if it is absent and optional.
  const json* array(const std::string& key, Presence presence = Presence::optional) const {
    const json* value = find(key, presence, "an array");
    if (value && !value->is_array()) fail(key, "an array", describe(*value));
    return value;
  }

 private:
  const json& object_;
  std::string path_;
  const std::string& file_;
};

/// Fails unless max > min in every axis.
void check_increasing(const ObjectReader& reader, const std::vector<double>& min,
                      const std::vector<double>& max) {
  for (std::size_t d = 0; d < min.size(); ++d) {
    if (max[d] > min[d]) continue;
    const std::string axis = std::to_string(d);
    reader.fail("max", "max > min in every axis",
                "max[" + axis + "] = " + format_number(max[d]) + " <= min[" + axis +
                    "] = " + format_number(min[d]));
  }
}

class SceneParser {
 public:
  explicit SceneParser(const std::string& file) : file_(file) {}

  Scene parse(const json& document) {
    if (!document.is_object())
      throw SceneError::about_file(
          file_, "expected a JSON object at the top level, got " + describe(document));
    const ObjectReader top(
        document, "", file_,
        {"description", "name", "dimension", "particle_spacing", "kernel", "support_radius_factor",
         "fluid", "gravity", "end_time", "output_interval", "reorder_interval", "blocks",
         "colliders", "solvers", "validation"});
    Scene scene;
    scene.file = file_;
    std::string description;  // for the reader of the file; only its type is checked
    top.string("description", description);
    top.string("name", scene.name);
    if (scene.name.empty()) scene.name = std::filesystem::path(file_).stem().string();

    const json& dimension = *top.find("dimension", Presence::required, "2 or 3");
    if (!dimension.is_number_integer() || (dimension != 2 && dimension != 3))
      top.fail("dimension", "2 or 3", describe(dimension));
    scene.dimension = dimension.get<int>();
    dimension_ = static_cast<std::size_t>(scene.dimension);
    top.number("particle_spacing", scene.particle_spacing, Bound::positive, Presence::required);
    spacing_ = scene.particle_spacing;
    top.choice("kernel", scene.kernel, {"cubic_spline", "wendland_c2"});
    top.number("support_radius_factor", scene.support_radius_factor, Bound::positive);

    parse_fluid(*top.find("fluid", Presence::required, "an object"), scene.fluid);
    top.vector("gravity", scene.gravity, dimension_);
    top.number("end_time", scene.end_time, Bound::positive, Presence::required);
    top.number("output_interval", scene.output_interval, Bound::positive);
    top.integer("reorder_interval", scene.reorder_interval, 0);

    const json& blocks = *top.array("blocks", Presence::required);
    if (blocks.empty()) top.fail("blocks", "at least one fluid block", "an empty array");
    for (std::size_t i = 0; i < blocks.size(); ++i)
      scene.blocks.push_back(parse_block(blocks[i], indexed("blocks", i)));

    if (const json* colliders = top.array("colliders"))
      for (std::size_t i = 0; i < colliders->size(); ++i)
        scene.colliders.push_back(parse_collider((*colliders)[i], indexed("colliders", i)));

    if (const json* solvers = top.find("solvers")) parse_solvers(*solvers, scene);
    if (const json* validation = top.find("validation"))
      scene.validation = parse_validation(*validation);

    check_blocks_inside_colliders(scene);
    check_validation_has_tank(scene);
    return scene;
  }

 private:
  static std::string indexed(const std::string& key, std::size_t i) {
    return key + "[" + std::to_string(i) + "]";
  }

  void parse_fluid(const json& value, FluidMaterial& fluid) const {
    const ObjectReader reader(value, "fluid", file_, {"rest_density", "bulk_modulus", "viscosity"});
    reader.number("rest_density", fluid.rest_density, Bound::positive);
    reader.number("bulk_modulus", fluid.bulk_modulus, Bound::positive);
    reader.number("viscosity", fluid.viscosity, Bound::non_negative);
  }

  FluidBlock parse_block(const json& value, const std::string& path) const {
    const ObjectReader reader(value, path, file_);
    FluidBlock block;
    reader.choice("shape", block.shape, {"box", "sphere"});
    if (block.shape == "box") {
      reader.only_keys({"shape", "min", "max", "velocity", "velocity_gradient"});
      reader.vector("min", block.min, dimension_, Presence::required);
      reader.vector("max", block.max, dimension_, Presence::required);
      check_increasing(reader, block.min, block.max);
      // Mirrors sample_box (sph/sampling.hpp): floor(extent / s) lattice points per axis.
      for (std::size_t d = 0; d < dimension_; ++d) {
        const double extent = block.max[d] - block.min[d];
        if (std::floor(extent / spacing_ + 1e-9) < 1)
          throw SceneError(file_, path,
                           "a block at least one particle spacing (" + format_number(spacing_) +
                               ") wide in every axis",
                           "empty fluid: its extent in " +
                               std::string(axis_name(static_cast<int>(d))) + " is " +
                               format_number(extent));
      }
      // The velocity gradient acts about the block's centre; for a box that is its midpoint.
      block.center.resize(dimension_);
      for (std::size_t d = 0; d < dimension_; ++d)
        block.center[d] = 0.5 * (block.min[d] + block.max[d]);
    } else {
      reader.only_keys({"shape", "center", "radius", "velocity", "velocity_gradient"});
      reader.vector("center", block.center, dimension_, Presence::required);
      reader.number("radius", block.radius, Bound::positive, Presence::required);
      // Mirrors sample_ball: the lattice centre + (k + 1/2) s has no point nearer to the centre
      // than (s / 2) sqrt(dimension).
      const double smallest = 0.5 * spacing_ * std::sqrt(static_cast<double>(dimension_));
      if (block.radius < smallest)
        reader.fail("radius",
                    "a radius of at least " + format_number(smallest) +
                        " (half a particle spacing times sqrt(dimension))",
                    "empty fluid: radius " + format_number(block.radius) +
                        " holds no particle at spacing " + format_number(spacing_));
    }
    reader.vector("velocity", block.velocity, dimension_);
    reader.vector("velocity_gradient", block.velocity_gradient, dimension_ * dimension_);
    return block;
  }

  ColliderSpec parse_collider(const json& value, const std::string& path) const {
    const ObjectReader reader(value, path, file_);
    ColliderSpec collider;
    reader.choice("type", collider.type, {"box", "sphere", "half_space"}, Presence::required);
    if (collider.type == "box") {
      reader.only_keys({"type", "min", "max", "velocity", "boundary_samples"});
      reader.vector("min", collider.min, dimension_, Presence::required);
      reader.vector("max", collider.max, dimension_, Presence::required);
      check_increasing(reader, collider.min, collider.max);
    } else if (collider.type == "sphere") {
      reader.only_keys({"type", "center", "radius", "velocity", "boundary_samples"});
      reader.vector("center", collider.center, dimension_, Presence::required);
      reader.number("radius", collider.radius, Bound::positive, Presence::required);
    } else {
      reader.only_keys({"type", "normal", "point", "velocity", "boundary_samples"});
      reader.vector("normal", collider.normal, dimension_, Presence::required);
      reader.vector("point", collider.point, dimension_, Presence::required);
      double length = 0;
      for (double component : collider.normal) length += component * component;
      length = std::sqrt(length);
      if (length == 0) reader.fail("normal", "a non-zero vector", format_vector(collider.normal));
      // The collider's distance is normal . (x - point): it must be a unit vector.
      for (double& component : collider.normal) component /= length;
    }
    reader.vector("velocity", collider.velocity, dimension_);
    reader.boolean("boundary_samples", collider.boundary_samples);
    return collider;
  }

  void parse_solvers(const json& value, Scene& scene) const {
    const ObjectReader reader(value, "solvers", file_, {"wcsph", "ip"});
    if (const json* wcsph = reader.find("wcsph")) parse_wcsph(*wcsph, scene.wcsph);
    if (const json* ip = reader.find("ip")) parse_ip(*ip, scene.ip);
  }

  void parse_wcsph(const json& value, WcsphSettings& settings) const {
    const ObjectReader reader(
        value, "solvers.wcsph", file_,
        {"cfl", "sound_speed", "artificial_viscosity", "xsph", "max_density_error", "max_dt",
         "clamp_pressure"});
    reader.number("cfl", settings.cfl, Bound::positive);
    reader.number("sound_speed", settings.sound_speed, Bound::non_negative);
    reader.number("artificial_viscosity", settings.artificial_viscosity, Bound::non_negative);
    reader.number("xsph", settings.xsph, Bound::non_negative);
    reader.number("max_density_error", settings.max_density_error, Bound::positive);
    reader.number("max_dt", settings.max_dt, Bound::non_negative);
    reader.boolean("clamp_pressure", settings.clamp_pressure);
  }

  void parse_ip(const json& value, IpSettings& settings) const {
    const ObjectReader reader(
        value, "solvers.ip", file_,
        {"dt", "hessian", "linear", "compression_only", "active_margin", "velocity_tolerance",
         "density_tolerance", "max_iterations", "on_max_iterations", "barrier_distance",
         "barrier_stiffness", "max_displacement", "numerical_viscosity", "monotone_active_set", "neighbor_skin", "minimizer", "start_point", "boundary_energy"});
    reader.number("dt", settings.dt, Bound::positive);
    reader.choice("hessian", settings.hessian, {"gauss_newton", "lumped", "projected"});
    reader.choice("linear", settings.linear, {"schur", "full"});
    reader.choice("minimizer", settings.minimizer, {"newton", "lbfgs"});
    reader.choice("start_point", settings.start_point, {"prediction", "inertial"});
    reader.boolean("compression_only", settings.compression_only);
    reader.boolean("monotone_active_set", settings.monotone_active_set);
    reader.boolean("boundary_energy", settings.boundary_energy);
    reader.number("active_margin", settings.active_margin, Bound::non_negative);
    reader.number("velocity_tolerance", settings.velocity_tolerance, Bound::positive);
    reader.number("density_tolerance", settings.density_tolerance, Bound::positive);
    reader.integer("max_iterations", settings.max_iterations, 1);
    reader.choice("on_max_iterations", settings.on_max_iterations, {"continue", "fail"});
    reader.number("barrier_distance", settings.barrier_distance, Bound::non_negative);
    reader.number("barrier_stiffness", settings.barrier_stiffness, Bound::non_negative);
    reader.number("max_displacement", settings.max_displacement, Bound::non_negative);
    reader.number("numerical_viscosity", settings.numerical_viscosity, Bound::non_negative);
    reader.number("neighbor_skin", settings.neighbor_skin, Bound::non_negative);
  }

  ValidationSpec parse_validation(const json& value) const {
    const ObjectReader reader(value, "validation", file_);
    ValidationSpec validation;
    reader.choice("type", validation.type, {"martin_moyce", "elliptical_drop", "hydrostatic"},
                  Presence::required);
    if (validation.type == "martin_moyce") {
      reader.only_keys({"type", "column_width", "column_height", "data_file"});
      reader.number("column_width", validation.column_width, Bound::positive, Presence::required);
      reader.number("column_height", validation.column_height, Bound::positive, Presence::required);
    } else if (validation.type == "elliptical_drop") {
      reader.only_keys({"type", "data_file"});
    } else {
      reader.only_keys({"type"});  // the exact solution p = rho0 g (H - y) needs no data
    }
    reader.string("data_file", validation.data_file);
    return validation;
  }

  /// A block reaching outside a box container or behind a half-space would start with
  /// particles where the barrier is infinite (DESIGN §1): refuse it here, by name.
  void check_blocks_inside_colliders(const Scene& scene) const {
    const double tolerance = 1e-6 * spacing_;  // round-off in hand-written coordinates
    for (std::size_t b = 0; b < scene.blocks.size(); ++b) {
      const FluidBlock& block = scene.blocks[b];
      std::vector<double> lo = block.min, hi = block.max;
      if (block.shape == "sphere") {
        lo = hi = block.center;
        for (std::size_t d = 0; d < dimension_; ++d) {
          lo[d] -= block.radius;
          hi[d] += block.radius;
        }
      }
      const std::string block_text =
          block.shape == "box"
              ? "a box from " + format_vector(lo) + " to " + format_vector(hi)
              : "a sphere reaching from " + format_vector(lo) + " to " + format_vector(hi);
      for (std::size_t c = 0; c < scene.colliders.size(); ++c) {
        const ColliderSpec& collider = scene.colliders[c];
        const std::string name = indexed("colliders", c);
        if (collider.type == "box") {
          for (std::size_t d = 0; d < dimension_; ++d)
            if (lo[d] < collider.min[d] - tolerance || hi[d] > collider.max[d] + tolerance)
              throw SceneError(file_, indexed("blocks", b),
                               "a block inside the box container " + name + " (" +
                                   format_vector(collider.min) + " to " +
                                   format_vector(collider.max) + ")",
                               block_text);
        } else if (collider.type == "half_space") {
          // The lowest point of the block along the normal: per axis the bound the normal
          // points away from (exact for a box; for a sphere, the centre minus the radius).
          double lowest = 0;
          for (std::size_t d = 0; d < dimension_; ++d) {
            const double corner =
                block.shape == "box" ? (collider.normal[d] >= 0 ? lo[d] : hi[d]) : block.center[d];
            lowest += collider.normal[d] * (corner - collider.point[d]);
          }
          if (block.shape == "sphere") lowest -= block.radius;
          if (lowest < -tolerance)
            throw SceneError(
                file_, indexed("blocks", b),
                "a block on the side of the half-space " + name + " its normal points to",
                block_text + ", reaching " + format_number(-lowest) + " behind it");
        }
      }
    }
  }

  /// The dam-break and hydrostatic metrics measure from the walls of a box container (the
  /// back wall, the floor, the tank's width): without one they cannot be computed.
  void check_validation_has_tank(const Scene& scene) const {
    const std::string& type = scene.validation.type;
    if (type != "martin_moyce" && type != "hydrostatic") return;
    const bool has_tank =
        std::any_of(scene.colliders.begin(), scene.colliders.end(),
                    [](const ColliderSpec& collider) { return collider.type == "box"; });
    if (!has_tank)
      throw SceneError(file_, "validation.type", "a scene with a box collider for \"" + type + "\"",
                       "a scene without one");
  }

  const std::string& file_;
  std::size_t dimension_ = 2;
  double spacing_ = 0;
};

/// One step of an override path: a key, or an array index written as `.0` or `[0]`.
struct PathStep {
  std::string text;
  bool bracketed = false;  // `[n]`: must index an array
};

bool is_index(const std::string& text) {
  return !text.empty() &&
         std::all_of(text.begin(), text.end(), [](char c) { return c >= '0' && c <= '9'; });
}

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

}  // namespace

Scene parse_scene(const json& document, const std::string& file_for_messages) {
  return SceneParser(file_for_messages).parse(document);
}

std::string apply_override(json& document, const std::string& override_text,
                           const std::string& file_for_messages) {
  const std::string& file = file_for_messages;
  const std::size_t equals = override_text.find('=');
  if (equals == std::string::npos || equals == 0)
    throw SceneError(file, override_text, "an override of the form a.b.c=value",
                     "--set " + override_text);
  const std::string path = override_text.substr(0, equals);
  const std::string text = override_text.substr(equals + 1);
  // `--set kernel=wendland_c2` should not need shell-escaped quotes: what is not JSON is a string.
  json value = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (value.is_discarded()) value = text;

  json* node = &document;
  std::string walked;
  for (const PathStep& step : split_path(path, override_text, file)) {
    if (node->is_array()) {
      if (!is_index(step.text))
        throw SceneError(file, walked, "an array index (" + walked + ".0 or " + walked + "[0])",
                         "'" + step.text + "' in --set " + override_text);
      const std::size_t index = std::stoul(step.text);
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
  *node = std::move(value);
  return walked;
}

Scene load_scene(const std::string& path, const std::vector<std::string>& overrides) {
  if (std::filesystem::is_directory(path))
    throw SceneError::about_file(path, "cannot open the scene file: it is a directory");
  std::ifstream in(path);
  if (!in)
    throw SceneError::about_file(
        path, std::string("cannot open the scene file: ") + std::strerror(errno));
  json document;
  try {
    document = json::parse(in);
  } catch (const json::parse_error& error) {
    // Drop the "[json.exception.parse_error.101] " tag; keep "parse error at line L, column C".
    std::string message = error.what();
    const std::size_t tag_end = message.find("] ");
    if (tag_end != std::string::npos) message = message.substr(tag_end + 2);
    throw SceneError::about_file(path, "malformed JSON: " + message);
  }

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
