// The scene sections: the top level, fluid, blocks, colliders, solvers and validation, each
// read with the typed field readers of scenes/json_reader.hpp, and the checks across sections.
#include "scenes/scene_parser.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "scenes/json_reader.hpp"
#include "scenes/scene_checks.hpp"

namespace ipsph {

using namespace scene_json;

namespace {

const char* axis_name(int axis) { return axis == 0 ? "x" : axis == 1 ? "y" : "z"; }

/// solvers.ip.curvature_step: true, false or "auto".
void read_curvature_step(const ObjectReader& reader, IpCurvatureStep& out) {
  std::string word = to_string(out);
  reader.boolean_or_choice("curvature_step", word, {"auto"});
  out = word == "auto" ? IpCurvatureStep::automatic : word == "true" ? IpCurvatureStep::on : IpCurvatureStep::off;
}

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
    check_scene_consistency(scene);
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
    reader.number("spacing", block.spacing, Bound::positive);
    const double spacing = block.spacing > 0 ? block.spacing : spacing_;
    if (block.shape == "box") {
      reader.only_keys({"shape", "min", "max", "velocity", "velocity_gradient", "spacing"});
      reader.vector("min", block.min, dimension_, Presence::required);
      reader.vector("max", block.max, dimension_, Presence::required);
      check_increasing(reader, block.min, block.max);
      // Mirrors sample_box (sph/sampling.hpp): floor(extent / s) lattice points per axis.
      for (std::size_t d = 0; d < dimension_; ++d) {
        const double extent = block.max[d] - block.min[d];
        if (std::floor(extent / spacing + 1e-9) < 1)
          throw SceneError(file_, path,
                           "a block at least one particle spacing (" + format_number(spacing) +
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
      reader.only_keys({"shape", "center", "radius", "velocity", "velocity_gradient", "spacing"});
      reader.vector("center", block.center, dimension_, Presence::required);
      reader.number("radius", block.radius, Bound::positive, Presence::required);
      // Mirrors sample_ball: the lattice centre + (k + 1/2) s has no point nearer to the centre
      // than (s / 2) sqrt(dimension).
      const double smallest = 0.5 * spacing * std::sqrt(static_cast<double>(dimension_));
      if (block.radius < smallest)
        reader.fail("radius",
                    "a radius of at least " + format_number(smallest) +
                        " (half a particle spacing times sqrt(dimension))",
                    "empty fluid: radius " + format_number(block.radius) +
                        " holds no particle at spacing " + format_number(spacing));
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
    const ObjectReader reader(value, "solvers", file_, {"wcsph", "ip", "dfsph"});
    if (const json* wcsph = reader.find("wcsph")) parse_wcsph(*wcsph, scene.wcsph);
    if (const json* ip = reader.find("ip")) parse_ip(*ip, scene.ip);
    if (const json* dfsph = reader.find("dfsph")) parse_dfsph(*dfsph, scene.dfsph);
  }

  void parse_dfsph(const json& value, DfsphSettings& settings) const {
    const ObjectReader reader(
        value, "solvers.dfsph", file_,
        {"cfl", "max_dt", "max_density_error", "max_divergence_error", "min_iterations",
         "max_iterations", "max_divergence_iterations", "divergence_solver", "warm_start",
         "xsph", "artificial_viscosity", "sound_speed"});
    reader.number("cfl", settings.cfl, Bound::positive);
    reader.number("max_dt", settings.max_dt, Bound::non_negative);
    reader.number("max_density_error", settings.max_density_error, Bound::positive);
    reader.number("max_divergence_error", settings.max_divergence_error, Bound::positive);
    reader.integer("min_iterations", settings.min_iterations, 0);
    reader.integer("max_iterations", settings.max_iterations, 1);
    reader.integer("max_divergence_iterations", settings.max_divergence_iterations, 1);
    reader.boolean("divergence_solver", settings.divergence_solver);
    reader.boolean("warm_start", settings.warm_start);
    reader.number("xsph", settings.xsph, Bound::non_negative);
    reader.number("artificial_viscosity", settings.artificial_viscosity, Bound::non_negative);
    reader.number("sound_speed", settings.sound_speed, Bound::non_negative);
  }

  void parse_wcsph(const json& value, WcsphSettings& settings) const {
    const ObjectReader reader(value, "solvers.wcsph", file_,
                              {"cfl", "sound_speed", "artificial_viscosity", "xsph",
                               "max_density_error", "max_dt", "clamp_pressure"});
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
        {"dt", "hessian", "linear", "compression_only", "active_margin", "model_row_weight", "monotone_row_weight", "velocity_tolerance",
         "density_tolerance", "max_iterations", "on_max_iterations", "step_cuts", "decrement_tolerance", "barrier_distance",
         "barrier_stiffness", "max_displacement", "numerical_viscosity", "monotone_active_set",
         "neighbor_skin", "search_skin", "pattern_skin", "pattern_margin", "predict_activations", "activation_threshold", "minimizer", "start_point", "boundary_energy", "trace_newton", "curvature_step", "curvature_step_above", "reversal_step", "extrapolation_step", "bulk_model",
         "pcg_tolerance", "reuse_factorization", "reuse_accuracy", "reuse_preconditioner"});
    reader.number("dt", settings.dt, Bound::positive);
    reader.choice("hessian", settings.hessian, ip_hessian_words);
    reader.choice("linear", settings.linear, ip_linear_words);
    reader.choice("minimizer", settings.minimizer, ip_minimizer_words);
    reader.choice("bulk_model", settings.bulk_model, ip_bulk_model_words);
    reader.choice("start_point", settings.start_point, ip_start_point_words);
    reader.boolean("compression_only", settings.compression_only);
    reader.boolean("monotone_active_set", settings.monotone_active_set);
    reader.boolean("boundary_energy", settings.boundary_energy);
    reader.boolean("trace_newton", settings.trace_newton);
    reader.boolean("predict_activations", settings.predict_activations);
    reader.number("activation_threshold", settings.activation_threshold, Bound::non_negative);
    read_curvature_step(reader, settings.curvature_step);
    reader.number("curvature_step_above", settings.curvature_step_above, Bound::non_negative);
    reader.boolean("reversal_step", settings.reversal_step);
    reader.boolean("extrapolation_step", settings.extrapolation_step);
    reader.number("active_margin", settings.active_margin, Bound::non_negative);
    reader.number("model_row_weight", settings.model_row_weight, Bound::non_negative);
    reader.number("monotone_row_weight", settings.monotone_row_weight, Bound::non_negative);
    reader.number("velocity_tolerance", settings.velocity_tolerance, Bound::positive);
    reader.number("density_tolerance", settings.density_tolerance, Bound::positive);
    reader.number("pcg_tolerance", settings.pcg_tolerance, Bound::positive);
    reader.boolean("reuse_factorization", settings.reuse_factorization);
    reader.number("reuse_accuracy", settings.reuse_accuracy, Bound::positive);
    reader.boolean("reuse_preconditioner", settings.reuse_preconditioner);
    reader.integer("max_iterations", settings.max_iterations, 1);
    reader.choice("on_max_iterations", settings.on_max_iterations, on_iteration_cap_words);
    reader.integer("step_cuts", settings.step_cuts, 0);
    // 2^(k+1) - 1 capped solves may go into one step: beyond 8 levels (h/256) that bound is a hang.
    if (settings.step_cuts > 8)
      reader.fail("step_cuts", "an integer from 0 to 8", std::to_string(settings.step_cuts));
    reader.number("decrement_tolerance", settings.decrement_tolerance, Bound::non_negative);
    reader.number("barrier_distance", settings.barrier_distance, Bound::non_negative);
    reader.number("barrier_stiffness", settings.barrier_stiffness, Bound::non_negative);
    reader.number("max_displacement", settings.max_displacement, Bound::non_negative);
    reader.number("numerical_viscosity", settings.numerical_viscosity, Bound::non_negative);
    reader.number("neighbor_skin", settings.neighbor_skin, Bound::non_negative);
    reader.number("search_skin", settings.search_skin, Bound::non_negative);
    reader.number("pattern_skin", settings.pattern_skin, Bound::non_negative);
    reader.number("pattern_margin", settings.pattern_margin, Bound::non_negative);
  }

  ValidationSpec parse_validation(const json& value) const {
    const ObjectReader reader(value, "validation", file_);
    ValidationSpec validation;
    reader.choice("type", validation.type, {"martin_moyce", "elliptical_drop", "hydrostatic"},
                  Presence::required);
    if (validation.type == "martin_moyce") {
      reader.only_keys({"type", "column_width", "column_height", "data_file", "error_target"});
      reader.number("column_width", validation.column_width, Bound::positive, Presence::required);
      reader.number("column_height", validation.column_height, Bound::positive, Presence::required);
    } else if (validation.type == "elliptical_drop") {
      reader.only_keys({"type", "data_file", "error_target"});
    } else {
      reader.only_keys({"type", "error_target"});  // p = rho0 g (H - y) needs no data
    }
    reader.string("data_file", validation.data_file);
    reader.number("error_target", validation.error_target, Bound::positive);
    return validation;
  }

  /// A block reaching outside a box container or behind a half-space would start with
  /// particles where the barrier is infinite (docs/design.md §1): refuse it here, by name.
  void check_blocks_inside_colliders(const Scene& scene) const {
    for (std::size_t b = 0; b < scene.blocks.size(); ++b)
      for (std::size_t c = 0; c < scene.colliders.size(); ++c)
        check_block_inside(scene.blocks[b], indexed("blocks", b), scene.colliders[c],
                           indexed("colliders", c));
  }

  /// A block's axis-aligned bounds and how a message describes it.
  struct BlockExtent {
    std::vector<double> lo, hi;
    std::string text;
  };

  BlockExtent extent_of(const FluidBlock& block) const {
    BlockExtent extent{block.min, block.max, ""};
    if (block.shape == "sphere") {
      extent.lo = extent.hi = block.center;
      for (std::size_t d = 0; d < dimension_; ++d) {
        extent.lo[d] -= block.radius;
        extent.hi[d] += block.radius;
      }
    }
    const std::string range = format_vector(extent.lo) + " to " + format_vector(extent.hi);
    extent.text = block.shape == "box" ? "a box from " + range : "a sphere reaching from " + range;
    return extent;
  }

  void check_block_inside(const FluidBlock& block, const std::string& block_name,
                          const ColliderSpec& collider, const std::string& name) const {
    const double tolerance = 1e-6 * spacing_;  // round-off in hand-written coordinates
    const BlockExtent extent = extent_of(block);
    if (collider.type == "box") {
      for (std::size_t d = 0; d < dimension_; ++d)
        if (extent.lo[d] < collider.min[d] - tolerance ||
            extent.hi[d] > collider.max[d] + tolerance)
          throw SceneError(file_, block_name,
                           "a block inside the box container " + name + " (" +
                               format_vector(collider.min) + " to " + format_vector(collider.max) +
                               ")",
                           extent.text);
    } else if (collider.type == "half_space") {
      // The lowest point of the block along the normal: per axis the bound the normal
      // points away from (exact for a box; for a sphere, the centre minus the radius).
      double lowest = 0;
      for (std::size_t d = 0; d < dimension_; ++d) {
        const double corner = block.shape == "box"
                                  ? (collider.normal[d] >= 0 ? extent.lo[d] : extent.hi[d])
                                  : block.center[d];
        lowest += collider.normal[d] * (corner - collider.point[d]);
      }
      if (block.shape == "sphere") lowest -= block.radius;
      if (lowest < -tolerance)
        throw SceneError(file_, block_name,
                         "a block on the side of the half-space " + name + " its normal points to",
                         extent.text + ", reaching " + format_number(-lowest) + " behind it");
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

}  // namespace

Scene parse_scene(const json& document, const std::string& file_for_messages) {
  return SceneParser(file_for_messages).parse(document);
}

}  // namespace ipsph
