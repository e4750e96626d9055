// Tests of app/metrics: reference data loading, dam-break front and height, the Martin &
// Moyce (1952) and Monaghan (1994) elliptical-drop comparisons, the hydrostatic error.

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "app/metrics.hpp"

namespace ipsph {
namespace {

namespace fs = std::filesystem;

// --- reference data ---------------------------------------------------------------------

TEST(MetricsData, FindsAndLoadsMartinMoyce) {
  const std::string path = find_reference_data("martin_moyce_1952_n2_2.csv");
  EXPECT_TRUE(fs::is_regular_file(path)) << path;
  const MartinMoyceReference reference = load_martin_moyce(path);
  ASSERT_EQ(reference.front.size(), 15);
  ASSERT_EQ(reference.height.size(), 17);
  EXPECT_EQ(reference.front.t.front(), 0.41);
  EXPECT_EQ(reference.front.value.front(), 1.11);
  EXPECT_EQ(reference.front.t.back(), 3.33);
  EXPECT_EQ(reference.front.value.back(), 4.11);
  EXPECT_EQ(reference.height.t.front(), 0.56);
  EXPECT_EQ(reference.height.value.back(), 0.06);
}

TEST(MetricsData, FindsAndLoadsEllipticalDrop) {
  const EllipticalDropReference reference =
      load_elliptical_drop(find_reference_data("elliptical_drop_monaghan1994.csv"));
  ASSERT_EQ(reference.size(), 11);
  EXPECT_EQ(reference.t.front(), 0.0);
  EXPECT_EQ(reference.x_semi_axis.front(), 1.0);
  EXPECT_EQ(reference.t.back(), 0.01);
  EXPECT_EQ(reference.x_semi_axis.back(), 0.439461);
  EXPECT_EQ(reference.y_semi_axis.back(), 2.275516);
}

TEST(MetricsData, ErrorsNameTheFileAndThePlacesSearched) {
  try {
    find_reference_data("no_such_file_anywhere.csv");
    FAIL() << "expected std::runtime_error";
  } catch (const std::runtime_error& error) {
    const std::string message = error.what();
    EXPECT_NE(message.find("no_such_file_anywhere.csv"), std::string::npos) << message;
    EXPECT_NE(message.find("shared/data"), std::string::npos) << message;
  }
  const fs::path bad =
      fs::temp_directory_path() / ("ipsph_bad_" + std::to_string(::getpid()) + ".csv");
  {
    std::ofstream out(bad);
    out << "# comment\nseries,T,value\nfront,0.4,1.1\nfront,zero,1.2\n";
  }
  try {
    load_martin_moyce(bad.string());
    FAIL() << "expected std::runtime_error";
  } catch (const std::runtime_error& error) {
    const std::string message = error.what();
    EXPECT_NE(message.find(bad.string()), std::string::npos) << message;
    EXPECT_NE(message.find("line 4"), std::string::npos) << message;
  }
  EXPECT_THROW(load_elliptical_drop(bad.string()), std::runtime_error);  // no column t
  fs::remove(bad);
  EXPECT_THROW(load_martin_moyce(bad.string()), std::runtime_error);  // missing file
}

// --- dam break front and height ---------------------------------------------------------

/// A block of nx by ny particles (nz layers in 3D) on a lattice of spacing s whose lower
/// left particle sits at origin + s/2, with extra particles appended.
template <int Dim>
Points<Dim> block(int nx, int ny, double s, const Vec<Dim>& origin,
                  const std::vector<Vec<Dim>>& extra) {
  const int nz = Dim == 3 ? 3 : 1;
  Points<Dim> x(Dim, nx * ny * nz + static_cast<int>(extra.size()));
  int k = 0;
  for (int c = 0; c < nz; ++c)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        Vec<Dim> p = origin;
        p[0] += (i + 0.5) * s;
        p[1] += (j + 0.5) * s;
        if constexpr (Dim == 3) p[2] += (c + 0.5) * s;
        x.col(k++) = p;
      }
  for (const Vec<Dim>& p : extra) x.col(k++) = p;
  return x;
}

template <int Dim>
void check_front_and_height() {
  const double s = 0.1, support_radius = 2 * s, wall_x = -0.3, floor_y = 0.2;
  Vec<Dim> origin = Vec<Dim>::Zero();
  origin[0] = wall_x;
  origin[1] = floor_y;
  Vec<Dim> isolated = origin, pair_a = origin, pair_b = origin, spray = origin;
  isolated[0] += 5.0;  // far ahead of the block: ignored
  pair_a[0] += 7.0;    // two particles with one neighbour each: ignored too
  pair_b[0] += 7.0 + 0.5 * s;
  spray[0] += 3.0;  // high above the floor, away from the wall: not the column height
  spray[1] += 10.0;
  const Points<Dim> x = block<Dim>(10, 20, s, origin, {isolated, pair_a, pair_b, spray});
  // Front: last lattice column at wall_x + 0.95, plus s/2, from the wall.
  EXPECT_NEAR(dam_break_front<Dim>(x, support_radius, s, wall_x), 1.0, 1e-12);
  // Height: top row at floor_y + 1.95, plus s/2, from the floor.
  EXPECT_NEAR(dam_break_height<Dim>(x, support_radius, s, wall_x, floor_y), 2.0, 1e-12);
  // Nothing near the wall: height 0.
  EXPECT_EQ(dam_break_height<Dim>(x, support_radius, s, wall_x - 10, floor_y), 0.0);
}

TEST(MetricsDamBreak, FrontIgnoresSprayAndHeightIsAtTheWall2D) { check_front_and_height<2>(); }
TEST(MetricsDamBreak, FrontIgnoresSprayAndHeightIsAtTheWall3D) { check_front_and_height<3>(); }

TEST(MetricsDamBreak, FrontOfScatteredParticlesIsNaN) {
  Points<2> x(2, 3);
  x << 0, 1, 2, 0, 0, 0;
  EXPECT_TRUE(std::isnan(dam_break_front<2>(x, 0.5, 0.1, 0.0)));
}

// --- Martin & Moyce ---------------------------------------------------------------------

/// Piecewise-linear curve through (0, start) and the series, extrapolated linearly.
double curve(const ReferenceSeries& series, double start, double at) {
  std::vector<double> t{0.0}, v{start};
  t.insert(t.end(), series.t.begin(), series.t.end());
  v.insert(v.end(), series.value.begin(), series.value.end());
  std::size_t k = 1;
  while (k + 1 < t.size() && at > t[k]) ++k;
  const double w = (at - t[k - 1]) / (t[k] - t[k - 1]);
  return (1 - w) * v[k - 1] + w * v[k];
}

struct DamBreakCase {
  double a = 0.05715, column_height = 2 * 0.05715, g = 9.81;
  double front_scale() const { return std::sqrt(2 * g / a); }  // T = t sqrt(2 g / a)
  double height_scale() const { return std::sqrt(g / a); }     // T = t sqrt(g / a)
};

/// Records a synthetic history with front Z(T + lead) + offset and height H(T): at the
/// experimental times (so linear interpolation of the history is exact there), at the
/// experimental front times minus `lead`, and on a fine grid.
void record_synthetic(MartinMoyceMetric& metric, const MartinMoyceReference& reference,
                      const DamBreakCase& c, double lead, double z_offset) {
  std::vector<double> times{0.0};
  for (double T : reference.front.t) {
    times.push_back(T / c.front_scale());
    if (T - lead >= 0) times.push_back((T - lead) / c.front_scale());
  }
  for (double T : reference.height.t) times.push_back(T / c.height_scale());
  const double end = 7.5 / c.height_scale();
  for (int k = 0; k <= 1000; ++k) times.push_back(end * k / 1000);
  std::sort(times.begin(), times.end());
  times.erase(std::unique(times.begin(), times.end()), times.end());
  for (double t : times) {
    const double z = curve(reference.front, 1.0, t * c.front_scale() + lead) + z_offset;
    const double h = curve(reference.height, 1.0, t * c.height_scale());
    metric.record(t, z * c.a, h * c.column_height);
  }
}

MartinMoyceReference martin_moyce() {
  return load_martin_moyce(find_reference_data("martin_moyce_1952_n2_2.csv"));
}

TEST(MetricsMartinMoyce, ExactHistoryGivesZeroError) {
  const DamBreakCase c;
  const MartinMoyceReference reference = martin_moyce();
  MartinMoyceMetric metric(c.a, c.column_height, c.g, 100 * c.a, reference);
  record_synthetic(metric, reference, c, 0.0, 0.0);
  EXPECT_NEAR(metric.front_rms_error(), 0.0, 1e-12);
  EXPECT_NEAR(metric.height_rms_error(), 0.0, 1e-12);
  EXPECT_EQ(metric.front_points_used(), 15);
  EXPECT_EQ(metric.height_points_used(), 17);
  double shift = -9;
  int used = 0;
  EXPECT_NEAR(metric.front_rms_error_shifted(&shift, &used), 0.0, 1e-12);
  EXPECT_NEAR(shift, 0.0, 1e-9);
  EXPECT_EQ(used, 15);
}

TEST(MetricsMartinMoyce, OffsetInZGivesThatError) {
  const DamBreakCase c;
  const MartinMoyceReference reference = martin_moyce();
  MartinMoyceMetric metric(c.a, c.column_height, c.g, 100 * c.a, reference);
  record_synthetic(metric, reference, c, 0.0, 0.1);
  EXPECT_NEAR(metric.front_rms_error(), 0.1, 1e-12);
  EXPECT_NEAR(metric.height_rms_error(), 0.0, 1e-12);
}

TEST(MetricsMartinMoyce, ShiftedErrorRecoversTheLead) {
  const DamBreakCase c;
  const MartinMoyceReference reference = martin_moyce();
  MartinMoyceMetric metric(c.a, c.column_height, c.g, 100 * c.a, reference);
  const double lead = 0.2;  // the simulation is ahead by 0.2 in T
  record_synthetic(metric, reference, c, lead, 0.0);
  EXPECT_GT(metric.front_rms_error(), 0.05);
  double shift = 0;
  int used = 0;
  EXPECT_NEAR(metric.front_rms_error_shifted(&shift, &used), 0.0, 1e-6);
  EXPECT_NEAR(shift, lead, 1e-6);
  EXPECT_EQ(used, 15);
}

TEST(MetricsMartinMoyce, FrontStopsAtTheFarWallAndEmptyIsNaN) {
  const DamBreakCase c;
  const MartinMoyceReference reference = martin_moyce();
  // 0.95 of a 3a tank is Z = 2.85, reached between the points at T = 2.32 and T = 2.51.
  MartinMoyceMetric metric(c.a, c.column_height, c.g, 3 * c.a, reference);
  EXPECT_TRUE(std::isnan(metric.front_rms_error()));
  EXPECT_TRUE(std::isnan(metric.height_rms_error()));
  double shift = 0;
  EXPECT_TRUE(std::isnan(metric.front_rms_error_shifted(&shift)));
  EXPECT_TRUE(std::isnan(shift));
  record_synthetic(metric, reference, c, 0.0, 0.0);
  EXPECT_EQ(metric.front_points_used(), 9);
  EXPECT_NEAR(metric.front_rms_error(), 0.0, 1e-12);
  EXPECT_THROW(metric.record(0.0, 0.0, 0.0), std::invalid_argument);  // time went back
}

// --- elliptical drop --------------------------------------------------------------------

TEST(MetricsEllipticalDrop, SemiAxesOfLatticeSampledEllipse) {
  const double ax = 2.0, ay = 0.7, s = 0.02;
  std::vector<Vec<3>> inside;
  for (double x = -ax + s / 2; x < ax; x += s)
    for (double y = -ay + s / 2; y < ay; y += s)
      if ((x / ax) * (x / ax) + (y / ay) * (y / ay) < 1) inside.push_back(Vec<3>(x + 3, y - 1, 0));
  Points<2> x2(2, static_cast<int>(inside.size()));
  Points<3> x3(3, 2 * static_cast<int>(inside.size()));  // two layers in z
  for (std::size_t i = 0; i < inside.size(); ++i) {
    x2.col(i) = inside[i].head<2>();
    x3.col(2 * i) = inside[i];
    x3.col(2 * i + 1) = inside[i] + Vec<3>(0, 0, s);
  }
  const auto [ax2, ay2] = semi_axes_from_moments<2>(x2);
  EXPECT_NEAR(ax2 / ax, 1.0, 0.02);
  EXPECT_NEAR(ay2 / ay, 1.0, 0.02);
  const auto [ax3, ay3] = semi_axes_from_moments<3>(x3);
  EXPECT_NEAR(ax3, ax2, 1e-12);
  EXPECT_NEAR(ay3, ay2, 1e-12);
}

EllipticalDropReference elliptical_drop() {
  return load_elliptical_drop(find_reference_data("elliptical_drop_monaghan1994.csv"));
}

TEST(MetricsEllipticalDrop, ExactReferenceGivesZeroError) {
  const EllipticalDropReference reference = elliptical_drop();
  EllipticalDropMetric metric(reference);
  EXPECT_TRUE(std::isnan(metric.semi_axis_error()));
  for (int k = 0; k < reference.size(); ++k)
    metric.record(reference.t[k], reference.x_semi_axis[k], reference.y_semi_axis[k]);
  EXPECT_NEAR(metric.semi_axis_error(), 0.0, 1e-14);
  EXPECT_EQ(metric.points_used(), reference.size());
}

TEST(MetricsEllipticalDrop, NormalisedByTheInitialMeasurement) {
  const EllipticalDropReference reference = elliptical_drop();
  // A lattice disk measuring 0.97 R0 at t = 0 that then follows the exact axes (scaled):
  // zero error; then 1 % too long in x after t = 0: 0.01.
  EllipticalDropMetric scaled(reference), longer(reference);
  for (int k = 0; k < reference.size(); ++k) {
    scaled.record(reference.t[k], 0.97 * reference.x_semi_axis[k], 0.98 * reference.y_semi_axis[k]);
    longer.record(reference.t[k], reference.x_semi_axis[k] * (k > 0 ? 1.01 : 1.0),
                  reference.y_semi_axis[k]);
  }
  EXPECT_NEAR(scaled.semi_axis_error(), 0.0, 1e-14);
  EXPECT_NEAR(longer.semi_axis_error(), 0.01, 1e-12);
  // Only the reference times within the recorded range count.
  EllipticalDropMetric part(reference);
  part.record(0.0, 1.0, 1.0);
  part.record(0.0045, 0.6, 1.5);
  EXPECT_EQ(part.points_used(), 5);
  EXPECT_THROW(EllipticalDropMetric(reference).record(0.001, 1.0, 1.0), std::invalid_argument);
}

// --- hydrostatic tank -------------------------------------------------------------------

TEST(MetricsHydrostatic, ExactAndScaledPressures) {
  const double rho0 = 1000, g = 9.81, s = 0.05, width = 1.0, floor_y = 0.2;
  const int nx = 20, ny = 10;
  const double height = fluid_height_from_volume(nx * ny, s * s, width);
  EXPECT_NEAR(height, 0.5, 1e-12);
  const Points<2> x = block<2>(nx, ny, s, Vec<2>(-0.5, floor_y), {});
  std::vector<double> exact(x.cols()), scaled(x.cols());
  double sum_of_squares = 0;
  for (int i = 0; i < x.cols(); ++i) {
    exact[i] = rho0 * g * (height - (x(1, i) - floor_y));
    scaled[i] = 1.1 * exact[i];
    sum_of_squares += exact[i] * exact[i];
  }
  const double rms_exact = std::sqrt(sum_of_squares / static_cast<double>(x.cols()));
  EXPECT_NEAR(hydrostatic_pressure_rms_error<2>(x, exact, rho0, g, height, floor_y), 0.0, 1e-14);
  EXPECT_NEAR(hydrostatic_pressure_rms_error<2>(x, scaled, rho0, g, height, floor_y),
              0.1 * rms_exact / (rho0 * g * height), 1e-12);
  EXPECT_THROW(hydrostatic_pressure_rms_error<2>(x, {1.0}, rho0, g, height, floor_y),
               std::invalid_argument);

  // 3D: the vertical axis is y (axis 1) too.
  const Points<3> x3 = block<3>(nx, ny, s, Vec<3>(0, floor_y, 0), {});
  std::vector<double> exact3(x3.cols());
  for (int i = 0; i < x3.cols(); ++i) exact3[i] = rho0 * g * (height - (x3(1, i) - floor_y));
  EXPECT_NEAR(hydrostatic_pressure_rms_error<3>(x3, exact3, rho0, g, height, floor_y), 0.0, 1e-14);
}

}  // namespace
}  // namespace ipsph
