#pragma once
// Validation figures against the verification data of docs/design.md §6 (shared/data):
//  - dam break against Martin & Moyce (1952), Phil. Trans. R. Soc. A 244, Tables 2 and 6:
//    surge front Z = x_front / a against T = n t sqrt(g / a), residual column height
//    H = y_top / (n^2 a) against T = t sqrt(g / a), for a column of width a and height n^2 a;
//  - elliptical drop against the exact semi-axes of Monaghan (1994), J. Comput. Phys. 110;
//  - hydrostatic tank against the exact pressure p = rho0 g (H - y).

#include <string>
#include <utility>
#include <vector>

#include "sph/types.hpp"

namespace ipsph {

/// A reference curve: value[k] at time t[k] (in the units of the data file).
struct ReferenceSeries {
  std::vector<double> t, value;
  int size() const { return static_cast<int>(t.size()); }
};

/// martin_moyce_1952_n2_2.csv (columns series,T,value): T and Z of the surge front, T and H
/// of the residual column height, both dimensionless.
struct MartinMoyceReference {
  ReferenceSeries front, height;
};

/// elliptical_drop_monaghan1994.csv (columns t,x_semi_axis,y_semi_axis,...), in seconds and
/// metres for a drop of initial radius 1 m.
struct EllipticalDropReference {
  std::vector<double> t, x_semi_axis, y_semi_axis;
  int size() const { return static_cast<int>(t.size()); }
};

/// Loaders: skip '#' comment lines and blank lines, read the header line, select columns by
/// name. Throw std::runtime_error naming the file (and the line) on a missing file, a
/// missing column, a malformed number or an empty series.
MartinMoyceReference load_martin_moyce(const std::string& path);
EllipticalDropReference load_elliptical_drop(const std::string& path);

/// Path of a verification data file, searched in order in: $IPSPH_DATA_DIR,
/// <source dir>/../shared/data, <source dir>/scenes/data (the project's copy), ./data,
/// ../shared/data (the source dir is
/// the compile definition IPSPH_SOURCE_DIR). Throws std::runtime_error listing the places
/// searched if it is in none.
std::string find_reference_data(const std::string& file_name);

/// Surge front of a dam break, measured from the back wall: max x over particles with at
/// least 2 other particles closer than support_radius (isolated spray is ignored), plus
/// spacing / 2 (the front particle's own extent), minus wall_x. x: Dim by N positions.
/// NaN if no particle has 2 neighbours.
template <int Dim>
double dam_break_front(const Points<Dim>& x, double support_radius, double spacing, double wall_x);

/// Residual column height at the back wall: max y (axis 1) over particles with
/// x - wall_x < support_radius, plus spacing / 2, minus floor_y; 0 if there is none.
template <int Dim>
double dam_break_height(const Points<Dim>& x, double support_radius, double spacing, double wall_x,
                        double floor_y);

/// Compares a simulated dam break with Martin & Moyce. The column is a wide and
/// column_height = n^2 a high, so n = sqrt(column_height / a); front T = n t sqrt(g / a),
/// height T = t sqrt(g / a). Each error is the RMS, over the experimental points whose T lies
/// in the recorded time range, of the simulated value linearly interpolated at that T minus
/// the experimental value. The front stops counting once the simulated front reaches
/// 0.95 tank_width (the far wall). NaN when no experimental point is in range.
class MartinMoyceMetric {
 public:
  /// column_width a, column_height n^2 a and tank_width (from the back wall to the far
  /// wall, available to the front) in metres; gravity magnitude g in m/s^2.
  MartinMoyceMetric(double column_width, double column_height, double gravity, double tank_width,
                    MartinMoyceReference reference);

  /// Records one output frame: front and height in metres (dam_break_front,
  /// dam_break_height) at time t in seconds. Times must not decrease; a record at the same
  /// time as the previous one replaces it.
  void record(double t, double front, double height);

  /// RMS of Z_sim - Z_exp (front in units of a).
  double front_rms_error() const;
  /// RMS of H_sim - H_exp (height in units of the column height).
  double height_rms_error() const;
  int front_points_used() const;
  int height_points_used() const;

  /// RMS of Z_sim(T - shift) - Z_exp(T) for the best constant shift in [-1, 1] (a positive
  /// shift delays the simulation: simulations lead the experiment, whose gate took time to
  /// lift). Found by a scan of step 1e-3 refined by golden-section search. Only shifts that
  /// keep at least half (rounded up) of the points used without shift are considered, so
  /// that the shift cannot win by dropping points. Writes the shift and the number of points
  /// used at it if the pointers are given. NaN (shift NaN, 0 points) if no point is in range.
  double front_rms_error_shifted(double* best_shift = nullptr, int* points_used = nullptr) const;

  int record_count() const { return static_cast<int>(t_.size()); }

 private:
  /// Front RMS with the simulation delayed by `shift` (in T units), and the points used.
  std::pair<double, int> front_rms_at_shift(double shift) const;

  double column_width_, column_height_, gravity_, tank_width_;
  MartinMoyceReference reference_;
  std::vector<double> t_, front_, height_;  // seconds, metres, metres
};

/// Semi-axes of a particle cloud from its second moments, a_x = 2 sqrt(<(x - x_c)^2>) and
/// a_y = 2 sqrt(<(y - y_c)^2>): exact for a uniform ellipse, where <x^2> = a^2 / 4.
/// x: Dim by N positions (axes 0 and 1 are used). NaN if there are no particles.
template <int Dim>
std::pair<double, double> semi_axes_from_moments(const Points<Dim>& x);

/// Compares the semi-axes of a simulated elliptical drop with Monaghan (1994).
class EllipticalDropMetric {
 public:
  explicit EllipticalDropMetric(EllipticalDropReference reference);

  /// Records the measured semi-axes (metres) at time t (seconds). The first record must be
  /// the initial state, at the reference's first time (t = 0). Times must not decrease; a
  /// record at the same time as the previous one replaces it.
  void record(double t, double x_semi_axis, double y_semi_axis);

  /// max over reference times within the recorded range of
  /// max(|a_x - a_x,ref| / a_x,ref, |a_y - a_y,ref| / a_y,ref), the simulated values
  /// linearly interpolated. NaN if no reference time is in range.
  double semi_axis_error() const;
  int points_used() const;

 private:
  EllipticalDropReference reference_;
  std::vector<double> t_, x_semi_axis_, y_semi_axis_;
};

/// sqrt(mean_i (p_i - rho0 g (H - (y_i - floor_y)))^2) / (rho0 g H): the RMS deviation from
/// the exact hydrostatic pressure, relative to the pressure at the floor. y is axis 1 (the
/// vertical axis, in 2D and 3D); gravity is the magnitude g. NaN if there are no particles.
template <int Dim>
double hydrostatic_pressure_rms_error(const Points<Dim>& x, const std::vector<double>& pressure,
                                      double rest_density, double gravity, double height,
                                      double floor_y);

/// Fluid height H = n V0 / extent of n particles of rest volume V0 filling a tank whose
/// horizontal extent is `horizontal_extent` (the width in 2D, the floor area in 3D).
double fluid_height_from_volume(int n, double rest_volume, double horizontal_extent);

}  // namespace ipsph
