#pragma once
// The validation figures of a scene (summary.json "metrics"), chosen by scene.validation.type:
// martin_moyce (dam break), elliptical_drop, hydrostatic. Definitions: docs/scenes.md.

#include <array>
#include <cmath>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "app/metrics.hpp"
#include "app/output.hpp"
#include "scenes/scene.hpp"
#include "sph/world.hpp"

namespace ipsph {

template <int Dim>
class SceneMetrics {
 public:
  SceneMetrics(const Scene& scene, const World<Dim>& world) : type_(scene.validation.type) {
    spacing_ = world.spacing;
    support_radius_ = world.support_radius();
    gravity_ = world.gravity.norm();
    for (const Collider<Dim>& c : world.colliders) {
      if (c.type == ColliderType::box_container) {
        tank_ = c;
        has_tank_ = true;
        break;
      }
    }
    if (type_ == "martin_moyce") {
      if (!has_tank_) throw std::invalid_argument(scene.file + ": validation martin_moyce needs a box collider");
      const std::string file = scene.validation.data_file.empty() ? "martin_moyce_1952_n2_2.csv"
                                                                  : scene.validation.data_file;
      dam_ = std::make_unique<MartinMoyceMetric>(
          scene.validation.column_width, scene.validation.column_height, gravity_,
          tank_.max[0] - tank_.min[0], load_martin_moyce(find_reference_data(file)));
    } else if (type_ == "elliptical_drop") {
      const std::string file = scene.validation.data_file.empty() ? "elliptical_drop_monaghan1994.csv"
                                                                  : scene.validation.data_file;
      drop_ = std::make_unique<EllipticalDropMetric>(load_elliptical_drop(find_reference_data(file)));
    } else if (type_ == "hydrostatic") {
      if (!has_tank_) throw std::invalid_argument(scene.file + ": validation hydrostatic needs a box collider");
    }
  }

  /// Called at every output frame (t = 0 included) with the fields of the current state.
  void record(double t, const World<Dim>& world, const std::vector<double>& density,
              const std::vector<double>& pressure) {
    const Points<Dim>& x = world.fluid.position;
    if (!x.allFinite()) return;
    if (dam_) {
      replay({t, dam_break_front<Dim>(x, support_radius_, spacing_, tank_.min[0]),
              dam_break_height<Dim>(x, support_radius_, spacing_, tank_.min[0], tank_.min[1])});
    }
    if (drop_) {
      const auto axes = semi_axes_from_moments<Dim>(x);
      replay({t, axes.first, axes.second});
    }
    if (type_ == "hydrostatic") {
      double extent = tank_.max[0] - tank_.min[0];
      if (Dim == 3) extent *= tank_.max[2] - tank_.min[2];
      // The lattice cell s^d is the volume a particle fills at rest (the calibrated mass / rho0
      // differs from it by the kernel's lattice-sum error, 3.8 % for Wendland C2 at r_s = 2 s).
      height_ = fluid_height_from_volume(world.fluid.size(), std::pow(spacing_, Dim), extent);
      pressure_error_ = hydrostatic_pressure_rms_error<Dim>(x, pressure, world.rest_density,
                                                            gravity_, height_, tank_.min[1]);
      residual_speed_ = world.fluid.velocity.cols() ? world.fluid.velocity.colwise().norm().maxCoeff() : 0;
      // The same error for the pressure read from the density, kappa max(1 - rho0/rho, 0):
      // at real stiffness it differs from a solver's own pressure (docs/design.md §2a).
      std::vector<double> from_density(density.size());
      for (size_t i = 0; i < density.size(); ++i)
        from_density[i] = world.bulk_modulus * std::max(0.0, 1.0 - world.rest_density / density[i]);
      density_pressure_error_ = hydrostatic_pressure_rms_error<Dim>(
          x, from_density, world.rest_density, gravity_, height_, tank_.min[1]);
    }
  }

  /// The history the figures are made of, for a checkpoint; load_state on metrics built for
  /// the same scene restores it exactly.
  nlohmann::json save_state() const {
    return {{"records", records_},
            {"hydrostatic", {height_, pressure_error_, residual_speed_, density_pressure_error_}}};
  }
  void load_state(const nlohmann::json& state) {
    for (const std::array<double, 3>& r :
         state.at("records").get<std::vector<std::array<double, 3>>>())
      replay(r);
    const std::vector<double> h = state.at("hydrostatic").get<std::vector<double>>();
    height_ = h.at(0), pressure_error_ = h.at(1), residual_speed_ = h.at(2);
    density_pressure_error_ = h.at(3);
  }

  /// The metrics object of summary.json (the last recorded frame is the end state).
  nlohmann::json finish(double, const World<Dim>&) const {
    nlohmann::json m = nlohmann::json::object();
    if (dam_) {
      double shift = 0;
      int used = 0;
      const double shifted = dam_->front_rms_error_shifted(&shift, &used);
      m["front_rms_error"] = finite_or_null(dam_->front_rms_error());
      m["height_rms_error"] = finite_or_null(dam_->height_rms_error());
      m["front_points"] = dam_->front_points_used();
      m["height_points"] = dam_->height_points_used();
      m["front_rms_error_shifted"] = finite_or_null(shifted);
      m["front_best_shift_T"] = finite_or_null(shift);
    }
    if (drop_) {
      m["semi_axis_error"] = finite_or_null(drop_->semi_axis_error());
      m["semi_axis_points"] = drop_->points_used();
    }
    if (type_ == "hydrostatic") {
      m["pressure_rms_error"] = finite_or_null(pressure_error_);
      m["pressure_rms_error_from_density"] = finite_or_null(density_pressure_error_);
      m["fluid_height"] = height_;
      m["residual_max_speed"] = finite_or_null(residual_speed_);
    }
    return m;
  }

 private:
  /// One recorded frame (t and the two measured values) into the metric, and the history.
  void replay(const std::array<double, 3>& r) {
    records_.push_back(r);
    if (dam_) dam_->record(r[0], r[1], r[2]);
    if (drop_) drop_->record(r[0], r[1], r[2]);
  }

  std::vector<std::array<double, 3>> records_;
  std::string type_;
  double spacing_ = 0, support_radius_ = 0, gravity_ = 0;
  bool has_tank_ = false;
  Collider<Dim> tank_;
  std::unique_ptr<MartinMoyceMetric> dam_;
  std::unique_ptr<EllipticalDropMetric> drop_;
  double height_ = 0, pressure_error_ = std::nan(""), residual_speed_ = 0;
  double density_pressure_error_ = std::nan("");
};

}  // namespace ipsph
