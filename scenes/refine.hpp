#pragma once
// Refining a scene by its particle spacing: the same geometry, fluid and settings sampled at
// another spacing. `ipsph compare --resolutions` sweeps resolution with it, and a scaling
// benchmark can grow a scene with it. Only `particle_spacing` changes: everything the scene
// format ties to the spacing follows by itself (r_s = support_radius_factor × s, a
// `barrier_distance` or `barrier_stiffness` of 0, the `neighbor_skin` and `max_displacement`
// fractions of r_s); every length in metres (blocks, colliders, an explicit barrier distance)
// stays as it is (docs/scenes.md, "Refining a scene").

#include <string>

#include "scenes/scene.hpp"

namespace ipsph {

/// The length a scene's resolution is counted across (m): for `martin_moyce` the column width
/// `validation.column_width`; for `elliptical_drop` the drop's initial semi-axis, the radius of
/// the first sphere block; for `hydrostatic` the tank's width, the x extent of the first box
/// collider; for a scene without a validation type (or without the shape its type names) the
/// first block's smallest extent (a box's smallest side, a sphere's radius).
double validation_length(const Scene& scene);

/// Particles across the validation length at the scene's spacing: validation_length / s.
double particles_across(const Scene& scene);

/// The spacing that puts `particles` particles across the validation length. Throws
/// std::invalid_argument unless `particles` is positive and finite.
double spacing_for_resolution(const Scene& scene, double particles);

/// The scene at spacing `spacing` (geometry fixed, see above). Throws std::invalid_argument
/// unless the spacing is positive and finite. The result is not re-validated: a block narrower
/// than the new spacing holds no fluid; to get the parser's checks, load the file with
/// spacing_override(spacing) among the overrides instead (what `ipsph compare` does).
Scene refine_to_spacing(const Scene& scene, double spacing);

/// refine_to_spacing at spacing_for_resolution(scene, particles).
Scene refine_to_resolution(const Scene& scene, double particles);

/// The `--set` override that gives a scene file this spacing: "particle_spacing=<s>", s
/// written so that it reads back exactly.
std::string spacing_override(double spacing);

}  // namespace ipsph
