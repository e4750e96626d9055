// Scene format: every shipped scene loads, and every class of mistake is an error that names
// the file and the field (docs/design.md §5).

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "scenes/scene_parser.hpp"

namespace ipsph {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

/// A small valid 2D scene; each test breaks one thing in it.
json minimal_scene() {
  return json::parse(R"({
    "dimension": 2,
    "particle_spacing": 0.01,
    "fluid": {"rest_density": 1000, "bulk_modulus": 1e6},
    "gravity": [0, -9.81],
    "end_time": 0.1,
    "blocks": [{"min": [0, 0], "max": [0.1, 0.1]}],
    "colliders": [{"type": "box", "min": [0, 0], "max": [0.2, 0.2]}]
  })");
}

/// Writes `text` to a file of its own in the temp directory and returns its path.
std::string write_scene_text(const std::string& name, const std::string& text) {
  const fs::path directory = fs::temp_directory_path() / "ipsph_test_scene_parser";
  fs::create_directories(directory);
  const fs::path path = directory / (name + ".json");
  std::ofstream(path) << text;
  return path.string();
}

std::string write_scene(const std::string& name, const json& document) {
  return write_scene_text(name, document.dump(2));
}

/// Loads the scene and returns the SceneError it must throw (fails the test if none).
SceneError load_error(const std::string& path, const std::vector<std::string>& overrides = {}) {
  try {
    load_scene(path, overrides);
  } catch (const SceneError& error) {
    return error;
  }
  ADD_FAILURE() << "no SceneError for " << path;
  return SceneError(path, "", "", "");
}

/// Breaks the minimal scene with `edit`, loads it, and checks that the error names the file
/// and `field` and contains `fragment`.
void expect_field_error(const std::string& name, const std::function<void(json&)>& edit,
                        const std::string& field, const std::string& fragment) {
  json document = minimal_scene();
  edit(document);
  const std::string path = write_scene(name, document);
  const SceneError error = load_error(path);
  const std::string message = error.what();
  EXPECT_EQ(error.file(), path);
  EXPECT_EQ(error.field(), field) << message;
  EXPECT_NE(message.find(path), std::string::npos) << message;
  EXPECT_NE(message.find("field '" + field + "'"), std::string::npos) << message;
  EXPECT_NE(message.find(fragment), std::string::npos) << message;
}

TEST(SceneParser, LoadsEveryShippedScene) {
  int count = 0;
  for (const fs::directory_entry& entry : fs::directory_iterator("scenes")) {
    if (entry.path().extension() != ".json") continue;
    SCOPED_TRACE(entry.path().string());
    EXPECT_NO_THROW(load_scene(entry.path().string()));
    ++count;
  }
  EXPECT_GE(count, 4);
}

TEST(SceneParser, ShippedDamBreak2d) {
  const Scene scene = load_scene("scenes/dam_break_2d.json");
  const double a = 0.05715;
  EXPECT_EQ(scene.file, "scenes/dam_break_2d.json");
  EXPECT_EQ(scene.name, "dam_break_2d");
  EXPECT_EQ(scene.dimension, 2);
  EXPECT_DOUBLE_EQ(scene.particle_spacing, a / 20);
  ASSERT_EQ(scene.blocks.size(), 1u);
  EXPECT_EQ(scene.blocks[0].max, (std::vector<double>{a, 2 * a}));
  ASSERT_EQ(scene.colliders.size(), 1u);
  EXPECT_EQ(scene.colliders[0].type, "box");
  EXPECT_GT(scene.colliders[0].max[0], 4.2 * a);  // the front must not reach the far wall
  EXPECT_EQ(scene.gravity, (std::vector<double>{0, -9.81}));
  EXPECT_DOUBLE_EQ(scene.fluid.bulk_modulus, 1.0e6);
  EXPECT_DOUBLE_EQ(scene.wcsph.artificial_viscosity, 0.05);
  EXPECT_DOUBLE_EQ(scene.ip.dt, 0.002);
  EXPECT_EQ(scene.validation.type, "martin_moyce");
  EXPECT_DOUBLE_EQ(scene.validation.column_width, a);
  EXPECT_DOUBLE_EQ(scene.validation.column_height, 2 * a);
}

TEST(SceneParser, ShippedDamBreak3d) {
  const Scene scene = load_scene("scenes/dam_break_3d.json");
  EXPECT_EQ(scene.dimension, 3);
  EXPECT_DOUBLE_EQ(scene.particle_spacing, 0.05715 / 8);
  EXPECT_EQ(scene.gravity.size(), 3u);
  EXPECT_EQ(scene.validation.type, "martin_moyce");
}

TEST(SceneParser, ShippedEllipticalDrop) {
  const Scene scene = load_scene("scenes/elliptical_drop_2d.json");
  EXPECT_TRUE(scene.gravity.empty());
  EXPECT_TRUE(scene.colliders.empty());
  ASSERT_EQ(scene.blocks.size(), 1u);
  EXPECT_EQ(scene.blocks[0].shape, "sphere");
  EXPECT_DOUBLE_EQ(scene.blocks[0].radius, 1.0);
  EXPECT_EQ(scene.blocks[0].velocity_gradient, (std::vector<double>{-100, 0, 0, 100}));
  EXPECT_DOUBLE_EQ(scene.fluid.bulk_modulus, 1.0e9);
  EXPECT_EQ(scene.validation.type, "elliptical_drop");
}

TEST(SceneParser, ShippedHydrostatic) {
  const Scene scene = load_scene("scenes/hydrostatic_2d.json");
  EXPECT_DOUBLE_EQ(scene.ip.dt, 0.01);
  EXPECT_DOUBLE_EQ(scene.wcsph.artificial_viscosity, 0.1);
  EXPECT_EQ(scene.validation.type, "hydrostatic");
}

TEST(SceneParser, OptionalFieldsKeepTheirDefaults) {
  const Scene scene = load_scene(write_scene("defaults", minimal_scene()));
  const Scene defaults;
  EXPECT_EQ(scene.name, "defaults");  // the file's stem
  EXPECT_EQ(scene.kernel, defaults.kernel);
  EXPECT_DOUBLE_EQ(scene.output_interval, defaults.output_interval);
  EXPECT_DOUBLE_EQ(scene.fluid.viscosity, defaults.fluid.viscosity);
  EXPECT_DOUBLE_EQ(scene.ip.dt, defaults.ip.dt);
  EXPECT_EQ(scene.ip.hessian, defaults.ip.hessian);
  EXPECT_DOUBLE_EQ(scene.wcsph.cfl, defaults.wcsph.cfl);
  EXPECT_EQ(scene.validation.type, "");
  EXPECT_TRUE(scene.colliders[0].boundary_samples);
}

TEST(SceneParser, MissingRequiredField) {
  for (const char* key : {"dimension", "particle_spacing", "fluid", "blocks", "end_time"}) {
    SCOPED_TRACE(key);
    expect_field_error(
        "missing_" + std::string(key), [&](json& d) { d.erase(key); }, key, "required");
  }
  expect_field_error(
      "missing_block_max", [](json& d) { d["blocks"][0].erase("max"); }, "blocks[0].max",
      "required");
}

TEST(SceneParser, WrongType) {
  expect_field_error(
      "wrong_type_bulk", [](json& d) { d["fluid"]["bulk_modulus"] = "abc"; }, "fluid.bulk_modulus",
      "expected a positive number, got \"abc\"");
  expect_field_error(
      "wrong_type_dimension", [](json& d) { d["dimension"] = 2.5; }, "dimension",
      "expected 2 or 3, got 2.5");
  expect_field_error(
      "wrong_type_bool", [](json& d) { d["colliders"][0]["boundary_samples"] = 1; },
      "colliders[0].boundary_samples", "true or false");
  expect_field_error(
      "wrong_type_iterations", [](json& d) { d["solvers"]["ip"]["max_iterations"] = "many"; },
      "solvers.ip.max_iterations", "a positive integer");
  expect_field_error(
      "negative_step_cuts", [](json& d) { d["solvers"]["ip"]["step_cuts"] = -1; }, "solvers.ip.step_cuts",
      "a non-negative integer");
  expect_field_error(
      "deep_step_cuts", [](json& d) { d["solvers"]["ip"]["step_cuts"] = 9; }, "solvers.ip.step_cuts",
      "an integer from 0 to 8");
  expect_field_error(
      "wrong_type_reversal", [](json& d) { d["solvers"]["ip"]["reversal_step"] = "yes"; },
      "solvers.ip.reversal_step", "true or false");
  expect_field_error(
      "wrong_type_extrapolation", [](json& d) { d["solvers"]["ip"]["extrapolation_step"] = 1; },
      "solvers.ip.extrapolation_step", "true or false");
  expect_field_error(
      "wrong_word_curvature", [](json& d) { d["solvers"]["ip"]["curvature_step"] = "always"; },
      "solvers.ip.curvature_step", "expected true, false or \"auto\", got \"always\"");
}

TEST(SceneParser, ReversalStepIsOnUnlessTheSceneTurnsItOff) {
  EXPECT_TRUE(load_scene(write_scene("reversal_default", minimal_scene())).ip.reversal_step);
  EXPECT_FALSE(load_scene(write_scene("reversal_off", minimal_scene()), {"solvers.ip.reversal_step=false"})
                   .ip.reversal_step);
}

TEST(SceneParser, ExtrapolationStepIsOnUnlessTheSceneTurnsItOff) {
  EXPECT_TRUE(load_scene(write_scene("extrapolation_default", minimal_scene())).ip.extrapolation_step);
  EXPECT_FALSE(load_scene(write_scene("extrapolation_off", minimal_scene()),
                          {"solvers.ip.extrapolation_step=false"})
                   .ip.extrapolation_step);
}

TEST(SceneParser, CurvatureStepTakesABooleanOrAuto) {
  EXPECT_EQ(load_scene(write_scene("curvature_default", minimal_scene())).ip.curvature_step,
            IpCurvatureStep::automatic);
  const std::pair<const char*, IpCurvatureStep> cases[] = {
      {"true", IpCurvatureStep::on}, {"false", IpCurvatureStep::off}, {"auto", IpCurvatureStep::automatic}};
  for (const auto& [word, mode] : cases) {
    const Scene scene = load_scene(write_scene("curvature", minimal_scene()),
                                   {std::string("solvers.ip.curvature_step=") + word});
    EXPECT_EQ(scene.ip.curvature_step, mode) << word;
    EXPECT_EQ(to_string(scene.ip.curvature_step), word);
  }
}

TEST(SceneParser, UnknownKeyAtTopLevel) {
  expect_field_error(
      "unknown_top", [](json& d) { d["end_tme"] = 1.0; }, "end_tme", "did you mean 'end_time'?");
  expect_field_error(
      "unknown_top_list", [](json& d) { d["colour"] = "blue"; }, "colour",
      "one of the keys \"description\", \"name\", \"dimension\"");
}

TEST(SceneParser, UnknownKeyNested) {
  expect_field_error(
      "unknown_fluid", [](json& d) { d["fluid"]["bulk_modulos"] = 1e6; }, "fluid.bulk_modulos",
      "\"rest_density\", \"bulk_modulus\", \"viscosity\"");
  expect_field_error(
      "unknown_ip", [](json& d) { d["solvers"]["ip"]["tolerance"] = 1e-3; }, "solvers.ip.tolerance",
      "an unknown key");
  // A field of another collider type is unknown for this one.
  expect_field_error(
      "unknown_collider", [](json& d) { d["colliders"][0]["radius"] = 0.1; }, "colliders[0].radius",
      "\"type\", \"min\", \"max\", \"velocity\", \"boundary_samples\"");
}

TEST(SceneParser, OutOfRangeValues) {
  expect_field_error(
      "negative_spacing", [](json& d) { d["particle_spacing"] = -0.01; }, "particle_spacing",
      "expected a positive number, got -0.01");
  expect_field_error(
      "zero_end_time", [](json& d) { d["end_time"] = 0; }, "end_time", "a positive number");
  expect_field_error(
      "negative_viscosity", [](json& d) { d["fluid"]["viscosity"] = -1; }, "fluid.viscosity",
      "a non-negative number");
  expect_field_error(
      "dimension_four", [](json& d) { d["dimension"] = 4; }, "dimension", "expected 2 or 3");
  expect_field_error(
      "box_inverted",
      [](json& d) {
        d["blocks"][0]["max"] = {0.1, 0};
      },
      "blocks[0].max", "max > min");
}

TEST(SceneParser, EmptyFluid) {
  expect_field_error(
      "no_blocks", [](json& d) { d["blocks"] = json::array(); }, "blocks",
      "at least one fluid block");
  expect_field_error(
      "thin_box",
      [](json& d) {
        d["blocks"][0]["max"] = {0.1, 0.005};
      },
      "blocks[0]", "empty fluid");
  expect_field_error(
      "small_sphere",
      [](json& d) {
        d["blocks"][0] = {{"shape", "sphere"}, {"center", {0.1, 0.1}}, {"radius", 0.004}};
      },
      "blocks[0].radius", "empty fluid");
}

TEST(SceneParser, BlockOutsideContainer) {
  expect_field_error(
      "outside_box",
      [](json& d) {
        d["blocks"][0]["max"] = {0.3, 0.1};
      },
      "blocks[0]", "inside the box container colliders[0]");
}

TEST(SceneParser, ValidationNeedsATank) {
  expect_field_error(
      "no_tank",
      [](json& d) {
        d.erase("colliders");
        d["validation"] = {{"type", "hydrostatic"}};
      },
      "validation.type", "box collider");
}

TEST(SceneParser, WrongVectorLength) {
  expect_field_error(
      "short_gravity",
      [](json& d) {
        d["gravity"] = {0, -9.81, 0};
      },
      "gravity", "expected an array of 2 numbers, got [0,-9.81,0]");
  expect_field_error(
      "long_min",
      [](json& d) {
        d["blocks"][0]["min"] = {0, 0, 0};
      },
      "blocks[0].min", "an array of 2 numbers");
  expect_field_error(
      "gradient",
      [](json& d) {
        d["blocks"][0]["velocity_gradient"] = {1, 0};
      },
      "blocks[0].velocity_gradient", "an array of 4 numbers");
}

TEST(SceneParser, BadEnum) {
  expect_field_error(
      "bad_kernel", [](json& d) { d["kernel"] = "gaussian"; }, "kernel",
      "one of \"cubic_spline\", \"wendland_c2\", got \"gaussian\"");
  expect_field_error(
      "bad_hessian", [](json& d) { d["solvers"]["ip"]["hessian"] = "newton"; },
      "solvers.ip.hessian", "\"gauss_newton\", \"lumped\", \"projected\"");
  expect_field_error(
      "bad_policy", [](json& d) { d["solvers"]["ip"]["on_max_iterations"] = "stop"; },
      "solvers.ip.on_max_iterations", "\"continue\", \"fail\"");
  expect_field_error(
      "bad_collider", [](json& d) { d["colliders"][0]["type"] = "capsule"; }, "colliders[0].type",
      "\"box\", \"sphere\", \"half_space\"");
  expect_field_error(
      "bad_validation",
      [](json& d) {
        d["validation"] = {{"type", "dam"}};
      },
      "validation.type", "\"martin_moyce\", \"elliptical_drop\", \"hydrostatic\"");
}

TEST(SceneParser, MalformedJson) {
  const std::string path = write_scene_text("malformed", "{\n  \"dimension\": 2,\n  oops\n}\n");
  const SceneError error = load_error(path);
  const std::string message = error.what();
  EXPECT_EQ(error.file(), path);
  EXPECT_EQ(message.rfind(path + ": malformed JSON", 0), 0u) << message;
  EXPECT_NE(message.find("line 3, column"), std::string::npos) << message;
}

TEST(SceneParser, MissingFile) {
  const std::string path = (fs::temp_directory_path() / "ipsph_no_such_scene.json").string();
  const SceneError error = load_error(path);
  const std::string message = error.what();
  EXPECT_EQ(error.file(), path);
  EXPECT_NE(message.find(path), std::string::npos) << message;
  EXPECT_NE(message.find("cannot open"), std::string::npos) << message;
}

TEST(SceneParser, OverrideChangesValues) {
  const Scene scene =
      load_scene("scenes/dam_break_2d.json",
                 {"fluid.bulk_modulus=2.2e9", "blocks.0.velocity=[1,0]",
                  "solvers.ip.hessian=projected", "blocks[0].min[1]=0.01", "fluid.viscosity=1e-6"});
  EXPECT_DOUBLE_EQ(scene.fluid.bulk_modulus, 2.2e9);
  EXPECT_EQ(scene.blocks[0].velocity, (std::vector<double>{1, 0}));
  EXPECT_EQ(to_string(scene.ip.hessian), "projected");  // not JSON, so taken as a string
  EXPECT_DOUBLE_EQ(scene.blocks[0].min[1], 0.01);
  EXPECT_DOUBLE_EQ(scene.fluid.viscosity, 1e-6);  // absent from the file, but a known field
}

TEST(SceneParser, OverrideCreatesAbsentObjects) {
  const Scene scene = load_scene(write_scene("override_absent", minimal_scene()),
                                 {"solvers.wcsph.cfl=0.2", "validation.type=hydrostatic"});
  EXPECT_DOUBLE_EQ(scene.wcsph.cfl, 0.2);
  EXPECT_EQ(scene.validation.type, "hydrostatic");
}

/// Checks an override error: names the file and `field`, and says which override caused it.
void expect_override_error(const std::string& override_text, const std::string& field,
                           const std::string& fragment) {
  SCOPED_TRACE(override_text);
  const std::string path = "scenes/dam_break_2d.json";
  const SceneError error = load_error(path, {override_text});
  const std::string message = error.what();
  EXPECT_EQ(error.field(), field) << message;
  EXPECT_NE(message.find(path), std::string::npos) << message;
  EXPECT_NE(message.find("field '" + field + "'"), std::string::npos) << message;
  EXPECT_NE(message.find(fragment), std::string::npos) << message;
}

TEST(SceneParser, OverrideOfUnknownField) {
  expect_override_error("fluid.bulk_modulos=1e6", "fluid.bulk_modulos",
                        "an unknown key (did you mean 'bulk_modulus'?) (set by --set "
                        "fluid.bulk_modulos=1e6)");
  expect_override_error("solvers.ip.nonsense.deep=1", "solvers.ip.nonsense", "an unknown key");
  expect_override_error("blocks.3.velocity=[1,0]", "blocks[3]", "an index below 1");
  expect_override_error("fluid.bulk_modulus.x=1", "fluid.bulk_modulus",
                        "expected an object with the field 'x', got a number");
  // Changing a collider's type makes the old type's fields unknown; the error says why.
  expect_override_error("colliders.0.type=sphere", "colliders[0].max",
                        "(after --set colliders.0.type=sphere)");
}

TEST(SceneParser, OverrideOfWrongValue) {
  expect_override_error("fluid.bulk_modulus=-1", "fluid.bulk_modulus",
                        "expected a positive number, got -1 (set by --set fluid.bulk_modulus=-1)");
  expect_override_error("blocks.0.velocity=[1,0,0]", "blocks[0].velocity", "an array of 2 numbers");
  expect_override_error("end_time", "end_time", "an override of the form a.b.c=value");
}

TEST(SceneParser, MessagesStayShortWhateverTheValue) {
  // A value nested as deep as allowed, a long string and a long key: each message is cut
  // before it is formatted (a whole dump of a deep value overflowed the stack).
  const std::string path = write_scene("short_messages", minimal_scene());
  const std::string deep = std::string(60, '[') + std::string(60, ']');
  const std::string long_text(1 << 20, 'x');
  for (const std::string& override_text :
       {"fluid=" + deep, "name=" + deep, "fluid.rest_density=\"" + long_text + "\"",
        "fluid." + long_text + "=1"}) {
    const std::string message = load_error(path, {override_text}).what();
    EXPECT_LT(message.size(), 1500u) << message.substr(0, 200);
  }
}

TEST(SceneParser, TextIsParsedLikeAFile) {
  const Scene scene = load_scene_text(minimal_scene().dump(), "inline.json", {"end_time=0.5"});
  EXPECT_EQ(scene.file, "inline.json");
  EXPECT_EQ(scene.end_time, 0.5);
}

}  // namespace
}  // namespace ipsph
