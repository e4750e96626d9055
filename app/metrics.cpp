#include "app/metrics.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <stdexcept>

#include "sph/neighbor_search.hpp"

namespace ipsph {

namespace {

constexpr double nan_value = std::numeric_limits<double>::quiet_NaN();

std::string trim(const std::string& text) {
  const auto begin = text.find_first_not_of(" \t\r\n");
  if (begin == std::string::npos) return {};
  const auto end = text.find_last_not_of(" \t\r\n");
  return text.substr(begin, end - begin + 1);
}

std::vector<std::string> split_fields(const std::string& line) {
  std::vector<std::string> fields;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    fields.push_back(trim(line.substr(start, comma - start)));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return fields;
}

/// A CSV file after its comment lines: the header and the rows, fields as text.
struct CsvTable {
  std::string path;
  std::vector<std::string> columns;
  std::vector<std::vector<std::string>> rows;
  std::vector<int> line_numbers;  // of each row in the file, for error messages

  int column(const std::string& name) const {
    for (std::size_t c = 0; c < columns.size(); ++c)
      if (columns[c] == name) return static_cast<int>(c);
    throw std::runtime_error("reference data '" + path + "': no column '" + name + "'");
  }

  double number(int row, int column) const {
    const std::string& text = rows[row][column];
    errno = 0;
    char* end = nullptr;
    const double value = std::strtod(text.c_str(), &end);
    if (text.empty() || end != text.c_str() + text.size() || errno == ERANGE ||
        !std::isfinite(value)) {
      throw std::runtime_error("reference data '" + path + "' line " +
                               std::to_string(line_numbers[row]) + ": '" + text + "' in column '" +
                               columns[column] + "' is not a finite number");
    }
    return value;
  }
};

/// Reads a CSV file, skipping blank lines and lines starting with '#'.
CsvTable read_csv_table(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open reference data '" + path + "'");
  CsvTable table;
  table.path = path;
  std::string line;
  int line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    const std::string text = trim(line);
    if (text.empty() || text[0] == '#') continue;
    std::vector<std::string> fields = split_fields(text);
    if (table.columns.empty()) {
      table.columns = std::move(fields);
      continue;
    }
    if (fields.size() != table.columns.size()) {
      throw std::runtime_error("reference data '" + path + "' line " + std::to_string(line_number) +
                               ": " + std::to_string(fields.size()) + " fields for " +
                               std::to_string(table.columns.size()) + " columns");
    }
    table.rows.push_back(std::move(fields));
    table.line_numbers.push_back(line_number);
  }
  if (in.bad()) throw std::runtime_error("error reading reference data '" + path + "'");
  if (table.columns.empty()) throw std::runtime_error("reference data '" + path + "' is empty");
  return table;
}

/// Linear interpolation of v(t) at `at`; t non-decreasing, `at` clamped to [t.front(),
/// t.back()] (callers only ask within the range, up to rounding).
double interpolate(const std::vector<double>& t, const std::vector<double>& v, double at) {
  if (at <= t.front()) return v.front();
  if (at >= t.back()) return v.back();
  const std::size_t k = static_cast<std::size_t>(std::upper_bound(t.begin(), t.end(), at) -
                                                 t.begin());  // t[k-1] <= at < t[k]
  const double w = (at - t[k - 1]) / (t[k] - t[k - 1]);
  return (1 - w) * v[k - 1] + w * v[k];
}

/// A reference time compared with recorded times computed in floating point: a point that
/// is in range up to rounding counts.
bool within(double at, double lo, double hi) {
  const double tolerance = 1e-9 * std::max({1.0, std::fabs(lo), std::fabs(hi)});
  return at >= lo - tolerance && at <= hi + tolerance;
}

/// Appends a record to a history whose times must not decrease (same time: replaces).
/// Returns whether the time is new.
bool append_record(std::vector<double>& t, double time, const char* who) {
  if (!t.empty() && time < t.back()) {
    throw std::invalid_argument(std::string(who) + ": record at t = " + std::to_string(time) +
                                " after t = " + std::to_string(t.back()));
  }
  const bool new_time = t.empty() || time > t.back();
  if (new_time) t.push_back(time);
  return new_time;
}

/// The value of a series at the time append_record just recorded: a new entry, or the last
/// one replaced when the time was recorded already.
void record_value(std::vector<double>& series, bool new_time, double value) {
  if (new_time)
    series.push_back(value);
  else
    series.back() = value;
}

}  // namespace

MartinMoyceReference load_martin_moyce(const std::string& path) {
  const CsvTable table = read_csv_table(path);
  const int series = table.column("series"), time = table.column("T"),
            value = table.column("value");
  MartinMoyceReference reference;
  for (int r = 0; r < static_cast<int>(table.rows.size()); ++r) {
    const std::string& name = table.rows[r][series];
    ReferenceSeries* target = name == "front"    ? &reference.front
                              : name == "height" ? &reference.height
                                                 : nullptr;
    if (target == nullptr) {
      throw std::runtime_error("reference data '" + path + "' line " +
                               std::to_string(table.line_numbers[r]) + ": unknown series '" + name +
                               "' (expected front or height)");
    }
    target->t.push_back(table.number(r, time));
    target->value.push_back(table.number(r, value));
  }
  if (reference.front.t.empty() || reference.height.t.empty())
    throw std::runtime_error("reference data '" + path + "' lacks the front or height series");
  return reference;
}

EllipticalDropReference load_elliptical_drop(const std::string& path) {
  const CsvTable table = read_csv_table(path);
  const int time = table.column("t"), x_axis = table.column("x_semi_axis"),
            y_axis = table.column("y_semi_axis");
  EllipticalDropReference reference;
  for (int r = 0; r < static_cast<int>(table.rows.size()); ++r) {
    reference.t.push_back(table.number(r, time));
    reference.x_semi_axis.push_back(table.number(r, x_axis));
    reference.y_semi_axis.push_back(table.number(r, y_axis));
    if (r > 0 && !(reference.t[r] > reference.t[r - 1])) {
      throw std::runtime_error("reference data '" + path + "' line " +
                               std::to_string(table.line_numbers[r]) + ": times must increase");
    }
  }
  if (reference.t.empty()) throw std::runtime_error("reference data '" + path + "' has no rows");
  return reference;
}

std::string find_reference_data(const std::string& file_name) {
  namespace fs = std::filesystem;
  std::vector<fs::path> folders;
  if (const char* env = std::getenv("IPSPH_DATA_DIR"); env != nullptr && *env != '\0')
    folders.emplace_back(env);
#ifdef IPSPH_SOURCE_DIR
  folders.push_back(fs::path(IPSPH_SOURCE_DIR) / ".." / "shared" / "data");
  // A copy shipped with the project (same files, same sources cited in their headers).
  folders.push_back(fs::path(IPSPH_SOURCE_DIR) / "scenes" / "data");
#endif
  folders.emplace_back("data");
  folders.push_back(fs::path("..") / "shared" / "data");
  std::string searched;
  for (const fs::path& folder : folders) {
    const fs::path candidate = folder / file_name;
    std::error_code ec;
    if (fs::is_regular_file(candidate, ec)) return candidate.lexically_normal().string();
    searched += (searched.empty() ? "" : ", ") + folder.lexically_normal().string();
  }
  throw std::runtime_error("reference data '" + file_name + "' not found; searched: " + searched +
                           " (set IPSPH_DATA_DIR to its folder)");
}

template <int Dim>
double dam_break_front(const Points<Dim>& x, double support_radius, double spacing, double wall_x) {
  if (!x.allFinite()) return nan_value;
  CellGrid<Dim> grid;
  grid.build(x, support_radius);
  const int n = static_cast<int>(x.cols());
  // A separate flag: the private copies of a max reduction start at the type's least value,
  // which OpenMP runtimes define differently (-inf or -DBL_MAX), so `front` alone cannot say
  // whether any particle qualified (clang's libomp made this return -DBL_MAX).
  double front = -std::numeric_limits<double>::infinity();
  int found = 0;
#pragma omp parallel for schedule(static) reduction(max : front, found)
  for (int i = 0; i < n; ++i) {
    if (!(x(0, i) > front)) continue;
    int others = 0;
    grid.for_each_near(x.col(i), [&](int j) { others += j != i; });
    if (others >= 2) {
      front = x(0, i);
      found = 1;
    }
  }
  if (!found) return nan_value;
  return front + spacing / 2 - wall_x;
}

template <int Dim>
double dam_break_height(const Points<Dim>& x, double support_radius, double spacing, double wall_x,
                        double floor_y) {
  if (!x.allFinite()) return nan_value;
  bool any = false;
  double top = -std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < x.cols(); ++i) {
    if (x(0, i) - wall_x < support_radius) {
      any = true;
      top = std::max(top, x(1, i));
    }
  }
  return any ? top + spacing / 2 - floor_y : 0.0;
}

MartinMoyceMetric::MartinMoyceMetric(double column_width, double column_height, double gravity,
                                     double tank_width, MartinMoyceReference reference)
    : column_width_(column_width),
      column_height_(column_height),
      gravity_(gravity),
      tank_width_(tank_width),
      reference_(std::move(reference)) {
  if (!(column_width_ > 0) || !(column_height_ > 0) || !(gravity_ > 0) || !(tank_width_ > 0)) {
    throw std::invalid_argument(
        "MartinMoyceMetric: column width, column height, gravity and tank width must be "
        "positive");
  }
}

void MartinMoyceMetric::record(double t, double front, double height) {
  const bool new_time = append_record(t_, t, "MartinMoyceMetric");
  record_value(front_, new_time, front);
  record_value(height_, new_time, height);
}

std::pair<double, int> MartinMoyceMetric::front_rms_at_shift(double shift) const {
  if (t_.empty()) return {nan_value, 0};
  // Martin & Moyce: T = n t sqrt(g / a) with n^2 = column height / a.
  const double n = std::sqrt(column_height_ / column_width_);
  const double time_scale = n * std::sqrt(gravity_ / column_width_);
  std::vector<double> time(t_.size()), z(t_.size());
  double last = t_.back() * time_scale;
  for (std::size_t i = 0; i < t_.size(); ++i) {
    time[i] = t_[i] * time_scale;
    z[i] = front_[i] / column_width_;
    // Past 0.95 of the tank the far wall holds the front back: stop comparing there.
    if (front_[i] >= 0.95 * tank_width_ && time[i] < last) last = time[i];
  }
  double sum = 0;
  int count = 0;
  for (int k = 0; k < reference_.front.size(); ++k) {
    const double at = reference_.front.t[k] - shift;
    if (!within(at, time.front(), last)) continue;
    const double error = interpolate(time, z, at) - reference_.front.value[k];
    sum += error * error;
    ++count;
  }
  return {count > 0 ? std::sqrt(sum / count) : nan_value, count};
}

double MartinMoyceMetric::front_rms_error() const { return front_rms_at_shift(0).first; }
int MartinMoyceMetric::front_points_used() const { return front_rms_at_shift(0).second; }

double MartinMoyceMetric::front_rms_error_shifted(double* best_shift, int* points_used) const {
  const int unshifted_count = front_rms_at_shift(0).second;
  if (best_shift != nullptr) *best_shift = nan_value;
  if (points_used != nullptr) *points_used = 0;
  if (unshifted_count == 0) return nan_value;
  const int required = (unshifted_count + 1) / 2;
  const auto objective = [&](double shift) {
    const auto [rms, count] = front_rms_at_shift(shift);
    return count >= required && std::isfinite(rms) ? rms : std::numeric_limits<double>::infinity();
  };
  constexpr double step = 1e-3, max_shift = 1.0;
  double best = 0, best_value = objective(0);
  for (int k = -1000; k <= 1000; ++k) {
    const double shift = k * step;
    const double value = objective(shift);
    if (value < best_value) {
      best = shift;
      best_value = value;
    }
  }
  // Golden-section refinement inside the scan cell around the best shift.
  const double ratio = (std::sqrt(5.0) - 1) / 2;
  double lo = std::max(best - step, -max_shift), hi = std::min(best + step, max_shift);
  double c = hi - ratio * (hi - lo), d = lo + ratio * (hi - lo);
  double fc = objective(c), fd = objective(d);
  for (int iteration = 0; iteration < 60 && hi - lo > 1e-12; ++iteration) {
    if (fc < fd) {
      hi = d;
      d = c;
      fd = fc;
      c = hi - ratio * (hi - lo);
      fc = objective(c);
    } else {
      lo = c;
      c = d;
      fc = fd;
      d = lo + ratio * (hi - lo);
      fd = objective(d);
    }
  }
  const double refined = (lo + hi) / 2;
  if (const double value = objective(refined); value < best_value) {
    best = refined;
    best_value = value;
  }
  if (!std::isfinite(best_value)) return nan_value;
  if (best_shift != nullptr) *best_shift = best;
  if (points_used != nullptr) *points_used = front_rms_at_shift(best).second;
  return best_value;
}

double MartinMoyceMetric::height_rms_error() const {
  if (t_.empty()) return nan_value;
  const double time_scale = std::sqrt(gravity_ / column_width_);  // T = t sqrt(g / a)
  std::vector<double> time(t_.size()), h(t_.size());
  for (std::size_t i = 0; i < t_.size(); ++i) {
    time[i] = t_[i] * time_scale;
    h[i] = height_[i] / column_height_;
  }
  double sum = 0;
  int count = 0;
  for (int k = 0; k < reference_.height.size(); ++k) {
    const double at = reference_.height.t[k];
    if (!within(at, time.front(), time.back())) continue;
    const double error = interpolate(time, h, at) - reference_.height.value[k];
    sum += error * error;
    ++count;
  }
  return count > 0 ? std::sqrt(sum / count) : nan_value;
}

int MartinMoyceMetric::height_points_used() const {
  if (t_.empty()) return 0;
  const double time_scale = std::sqrt(gravity_ / column_width_);
  int count = 0;
  for (double at : reference_.height.t)
    count += within(at, t_.front() * time_scale, t_.back() * time_scale);
  return count;
}

template <int Dim>
std::pair<double, double> semi_axes_from_moments(const Points<Dim>& x) {
  if (x.cols() == 0) return {nan_value, nan_value};
  const Vec<Dim> centre = x.rowwise().mean();
  const double n = static_cast<double>(x.cols());
  const double xx = (x.row(0).array() - centre[0]).square().sum() / n;
  const double yy = (x.row(1).array() - centre[1]).square().sum() / n;
  return {2 * std::sqrt(xx), 2 * std::sqrt(yy)};
}

EllipticalDropMetric::EllipticalDropMetric(EllipticalDropReference reference)
    : reference_(std::move(reference)) {
  if (reference_.t.empty()) throw std::invalid_argument("EllipticalDropMetric: empty reference");
}

void EllipticalDropMetric::record(double t, double x_semi_axis, double y_semi_axis) {
  if (t_.empty()) {
    const double start = reference_.t.front();
    if (std::fabs(t - start) > 1e-12 * std::max(1.0, std::fabs(start))) {
      throw std::invalid_argument(
          "EllipticalDropMetric: the first record (t = " + std::to_string(t) +
          ") must be the initial state at t = " + std::to_string(start));
    }
  }
  const bool new_time = append_record(t_, t, "EllipticalDropMetric");
  record_value(x_semi_axis_, new_time, x_semi_axis);
  record_value(y_semi_axis_, new_time, y_semi_axis);
}

double EllipticalDropMetric::semi_axis_error() const {
  if (t_.empty()) return nan_value;
  // A lattice-sampled disk's second moment is not exactly R^2 / 4, so the measured axes are
  // normalised by the t = 0 measurement: a_x(t) / a_x(0) * R0, with R0 the reference's
  // initial radius (1 in Monaghan's drop); likewise a_y.
  const double x_scale = reference_.x_semi_axis.front() / x_semi_axis_.front();
  const double y_scale = reference_.y_semi_axis.front() / y_semi_axis_.front();
  double worst = -1;
  for (int k = 0; k < reference_.size(); ++k) {
    const double at = reference_.t[k];
    if (!within(at, t_.front(), t_.back())) continue;
    const double ax = interpolate(t_, x_semi_axis_, at) * x_scale;
    const double ay = interpolate(t_, y_semi_axis_, at) * y_scale;
    const double error_x = std::fabs(ax - reference_.x_semi_axis[k]) / reference_.x_semi_axis[k];
    const double error_y = std::fabs(ay - reference_.y_semi_axis[k]) / reference_.y_semi_axis[k];
    const double error = std::max(error_x, error_y);
    if (std::isnan(error)) return nan_value;
    worst = std::max(worst, error);
  }
  return worst >= 0 ? worst : nan_value;
}

int EllipticalDropMetric::points_used() const {
  if (t_.empty()) return 0;
  int count = 0;
  for (double at : reference_.t) count += within(at, t_.front(), t_.back());
  return count;
}

template <int Dim>
double hydrostatic_pressure_rms_error(const Points<Dim>& x, const std::vector<double>& pressure,
                                      double rest_density, double gravity, double height,
                                      double floor_y) {
  if (static_cast<std::size_t>(x.cols()) != pressure.size()) {
    throw std::invalid_argument("hydrostatic_pressure_rms_error: " + std::to_string(x.cols()) +
                                " positions but " + std::to_string(pressure.size()) + " pressures");
  }
  if (pressure.empty()) return nan_value;
  const double floor_pressure = rest_density * gravity * height;
  double sum = 0;
  for (std::size_t i = 0; i < pressure.size(); ++i) {
    const double depth = height - (x(1, static_cast<Eigen::Index>(i)) - floor_y);
    const double error = pressure[i] - rest_density * gravity * depth;
    sum += error * error;
  }
  return std::sqrt(sum / static_cast<double>(pressure.size())) / floor_pressure;
}

double fluid_height_from_volume(int n, double rest_volume, double horizontal_extent) {
  if (!(horizontal_extent > 0))
    throw std::invalid_argument("fluid_height_from_volume: horizontal extent must be positive");
  return n * rest_volume / horizontal_extent;
}

template double dam_break_front<2>(const Points<2>&, double, double, double);
template double dam_break_front<3>(const Points<3>&, double, double, double);
template double dam_break_height<2>(const Points<2>&, double, double, double, double);
template double dam_break_height<3>(const Points<3>&, double, double, double, double);
template std::pair<double, double> semi_axes_from_moments<2>(const Points<2>&);
template std::pair<double, double> semi_axes_from_moments<3>(const Points<3>&);
template double hydrostatic_pressure_rms_error<2>(const Points<2>&, const std::vector<double>&,
                                                  double, double, double, double);
template double hydrostatic_pressure_rms_error<3>(const Points<3>&, const std::vector<double>&,
                                                  double, double, double, double);

}  // namespace ipsph
