// Tests of scenes/refine: the validation length of each scene type, refining by spacing and by
// particles across, and the override that gives a scene file the refined spacing.

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "scenes/build_world.hpp"
#include "scenes/refine.hpp"
#include "scenes/scene_parser.hpp"

namespace ipsph {
namespace {

TEST(Refine, ValidationLengthOfEachShippedScene) {
  // The dam break's column width a, the drop's radius, the tank's width.
  EXPECT_DOUBLE_EQ(validation_length(load_scene("scenes/dam_break_2d.json")), 0.05715);
  EXPECT_DOUBLE_EQ(validation_length(load_scene("scenes/dam_break_3d.json")), 0.05715);
  EXPECT_DOUBLE_EQ(validation_length(load_scene("scenes/elliptical_drop_2d.json")), 1.0);
  EXPECT_DOUBLE_EQ(validation_length(load_scene("scenes/hydrostatic_2d.json")), 0.1);
  // The shipped spacings: 20 across the column, 8 in 3D, 40 across the drop and the tank.
  EXPECT_NEAR(particles_across(load_scene("scenes/dam_break_2d.json")), 20, 1e-12);
  EXPECT_NEAR(particles_across(load_scene("scenes/dam_break_3d.json")), 8, 1e-12);
  EXPECT_NEAR(particles_across(load_scene("scenes/elliptical_drop_2d.json")), 40, 1e-12);
  EXPECT_NEAR(particles_across(load_scene("scenes/hydrostatic_2d.json")), 40, 1e-12);
}

TEST(Refine, WithoutAValidationTypeTheFirstBlocksSmallestExtent) {
  Scene scene = load_scene("scenes/dam_break_2d.json");
  scene.validation = ValidationSpec{};
  EXPECT_DOUBLE_EQ(validation_length(scene), 0.05715);  // the box is a wide, 2a high
  scene.blocks.front().shape = "sphere";
  scene.blocks.front().radius = 0.3;
  EXPECT_DOUBLE_EQ(validation_length(scene), 0.3);
}

TEST(Refine, ToResolutionChangesTheSpacingOnly) {
  const Scene scene = load_scene("scenes/dam_break_2d.json");
  const Scene coarse = refine_to_resolution(scene, 10);
  EXPECT_DOUBLE_EQ(coarse.particle_spacing, 0.005715);
  EXPECT_NEAR(particles_across(coarse), 10, 1e-12);
  // Geometry, material and the spacing-relative settings as they were.
  EXPECT_EQ(coarse.blocks.front().max, scene.blocks.front().max);
  EXPECT_EQ(coarse.colliders.front().max, scene.colliders.front().max);
  EXPECT_EQ(coarse.support_radius_factor, scene.support_radius_factor);
  EXPECT_EQ(coarse.ip.barrier_distance, 0.0);  // still s/2, of the new s
  EXPECT_EQ(coarse.fluid.bulk_modulus, scene.fluid.bulk_modulus);
  // 10 particles across the column, 20 up it.
  const World<2> world = build_world<2>(coarse);
  EXPECT_EQ(world.fluid.size(), 200);
  EXPECT_DOUBLE_EQ(world.support_radius(), 2 * 0.005715);
  EXPECT_DOUBLE_EQ(refine_to_spacing(scene, 0.001).particle_spacing, 0.001);
}

TEST(Refine, SpacingOverrideReadsBackExactly) {
  const Scene scene = load_scene("scenes/elliptical_drop_2d.json");
  const double spacing = spacing_for_resolution(scene, 7);  // 1/7: no short decimal
  EXPECT_EQ(spacing_override(spacing).rfind("particle_spacing=", 0), 0u);
  const Scene loaded = load_scene("scenes/elliptical_drop_2d.json", {spacing_override(spacing)});
  EXPECT_EQ(loaded.particle_spacing, spacing);
  EXPECT_EQ(loaded.particle_spacing, refine_to_resolution(scene, 7).particle_spacing);
}

TEST(Refine, RejectsNonPositiveValues) {
  const Scene scene = load_scene("scenes/hydrostatic_2d.json");
  EXPECT_THROW(refine_to_resolution(scene, 0), std::invalid_argument);
  EXPECT_THROW(refine_to_resolution(scene, -3), std::invalid_argument);
  EXPECT_THROW(refine_to_spacing(scene, std::nan("")), std::invalid_argument);
  EXPECT_THROW(spacing_for_resolution(scene, INFINITY), std::invalid_argument);
}

}  // namespace
}  // namespace ipsph
