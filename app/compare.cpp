#include "app/compare.hpp"

#include <omp.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include "app/output.hpp"
#include "app/run.hpp"
#include "scenes/build_world.hpp"
#include "scenes/scene_parser.hpp"

extern char** environ;

namespace ipsph {

namespace fs = std::filesystem;

namespace {

const double nan_value = std::numeric_limits<double>::quiet_NaN();

/// printf-style formatting into a std::string.
template <class... Args>
std::string format(const char* pattern, Args... args) {
  char buffer[256];
  std::snprintf(buffer, sizeof buffer, pattern, args...);
  return buffer;
}

/// 3 significant digits, as in run names and tables: 0.000138, 0.4, 1e+06.
std::string g3(double x) { return format("%.3g", x); }

/// Full precision for --set values (read back as JSON numbers).
std::string exact(double x) { return format("%.17g", x); }

double round_to_3_digits(double x) { return std::stod(g3(x)); }

template <int Dim>
SweepInputs sweep_inputs_dim(const Scene& scene) {
  const World<Dim> world = build_world<Dim>(scene);
  SweepInputs in;
  in.dimension = Dim;
  in.particles = world.fluid.size();
  in.spacing = world.spacing;
  in.support_radius = world.support_radius();
  in.rest_density = world.rest_density;
  in.bulk_modulus = world.bulk_modulus;
  in.sound_speed = std::sqrt(world.bulk_modulus / world.rest_density);
  const Points<Dim>& x = world.fluid.position;
  const Points<Dim>& v = world.fluid.velocity;
  double speed = v.cols() > 0 ? v.colwise().norm().maxCoeff() : 0.0;
  const double g = world.gravity.norm();
  if (g > 0 && x.cols() > 0) {
    // Free fall over the fluid's extent along gravity: sqrt(2 g H) (a dam break's surge).
    const Eigen::RowVectorXd height = (world.gravity / g).transpose() * x;
    const double extent = height.maxCoeff() - height.minCoeff() + world.spacing;
    speed = std::max(speed, std::sqrt(2 * g * extent));
  }
  in.max_speed = speed;
  in.wcsph_cfl = scene.wcsph.cfl;
  in.wcsph_cfl_dt = scene.wcsph.cfl * in.support_radius / (in.sound_speed + in.max_speed);
  in.output_interval = scene.output_interval;
  in.end_time = scene.end_time;
  in.density_tolerance = scene.ip.density_tolerance;
  return in;
}

bool same_step(double a, double b) { return std::fabs(a - b) <= 1e-9 * std::max(a, b); }

/// Sorted, without duplicates (relative 1e-9), every value checked positive and finite.
std::vector<double> clean_list(std::vector<double> values, const std::string& what) {
  for (double v : values)
    if (!(v > 0) || !std::isfinite(v))
      throw std::invalid_argument(what + ": expected positive numbers, got " + exact(v));
  std::sort(values.begin(), values.end());
  std::vector<double> out;
  for (double v : values)
    if (out.empty() || !same_step(out.back(), v)) out.push_back(v);
  return out;
}

}  // namespace

SweepInputs sweep_inputs(const Scene& scene) {
  return scene.dimension == 2 ? sweep_inputs_dim<2>(scene) : sweep_inputs_dim<3>(scene);
}

std::vector<double> default_ip_steps(double wcsph_cfl_dt, double output_interval) {
  if (!(output_interval > 0))
    throw std::invalid_argument("default_ip_steps: output interval must be positive");
  if (!(wcsph_cfl_dt > 0) || wcsph_cfl_dt >= output_interval)
    return {round_to_3_digits(output_interval)};
  const double span = output_interval / wcsph_cfl_dt;
  std::vector<double> steps;
  if (span > 81) {
    for (int k = 4; k >= 0; --k) steps.push_back(output_interval / std::pow(3.0, k));
  } else {
    const int n = span >= 16 ? 5 : std::max(2, static_cast<int>(std::floor(std::log2(span))) + 1);
    const double ratio = std::pow(span, 1.0 / (n - 1));
    for (int k = 0; k < n; ++k) steps.push_back(wcsph_cfl_dt * std::pow(ratio, k));
    steps.back() = output_interval;
  }
  for (double& h : steps) h = std::min(round_to_3_digits(h), output_interval);
  return clean_list(steps, "default_ip_steps");
}

std::vector<PlannedRun> plan_compare(const SweepInputs& in, const CompareOptions& options) {
  if (options.solvers.empty()) throw std::invalid_argument("--solvers: expected ip, wcsph or both");
  bool use_ip = false, use_wcsph = false;
  for (const std::string& s : options.solvers) {
    if (s == "ip")
      use_ip = true;
    else if (s == "wcsph")
      use_wcsph = true;
    else
      throw std::invalid_argument("--solvers: unknown solver '" + s + "' (expected ip or wcsph)");
  }
  if (options.budget < 0 || !std::isfinite(options.budget))
    throw std::invalid_argument("--budget: expected a number of seconds >= 0, got " +
                                exact(options.budget));
  if (options.reference_dt < 0 || !std::isfinite(options.reference_dt))
    throw std::invalid_argument("--reference-dt: expected a positive step, got " +
                                exact(options.reference_dt));

  std::vector<double> dts = options.dts.empty()
                                ? default_ip_steps(in.wcsph_cfl_dt, in.output_interval)
                                : clean_list(options.dts, "--dts");
  // The run loop never steps past an output time: a larger step would run as the interval.
  for (double& h : dts) h = std::min(h, in.output_interval);
  dts = clean_list(dts, "--dts");
  std::vector<double> tolerances = options.tolerances;
  if (tolerances.empty()) tolerances = {in.density_tolerance, 10 * in.density_tolerance};
  for (double t : tolerances)
    if (!(t > 0) || !std::isfinite(t))
      throw std::invalid_argument("--tolerances: expected positive numbers, got " + exact(t));
  const std::vector<double> cfls = clean_list(
      options.cfls.empty() ? std::vector<double>{0.1, 0.2, 0.4} : options.cfls, "--cfls");

  auto ip_run = [&](double dt, double tolerance, const std::string& name,
                    const std::string& series) {
    PlannedRun r;
    r.name = name;
    r.solver = "ip";
    r.series = series;
    r.stiffness = "scene";
    r.dt = dt;
    r.density_tolerance = tolerance;
    r.sound_speed = in.sound_speed;
    r.bulk_modulus = in.bulk_modulus;
    r.overrides = {"solvers.ip.density_tolerance=" + exact(tolerance)};
    return r;
  };
  auto ip_name = [](double dt, double tolerance) {
    return "ip_h" + g3(dt) + "_tol" + g3(tolerance);
  };

  std::vector<PlannedRun> plan;
  if (use_ip) {
    // The first tolerance at every step; the further ones where the iterations pile up, at
    // the middle step and the next larger one (DESIGN §2a: the tolerance trades compression
    // for iterations).
    const int n = static_cast<int>(dts.size());
    std::vector<int> loose_steps = {n / 2};
    if (std::min(n / 2 + 1, n - 1) != n / 2) loose_steps.push_back(n / 2 + 1);
    std::set<std::string> names;
    for (std::size_t k = 0; k < tolerances.size(); ++k) {
      const std::string series = "ip, tol " + g3(tolerances[k]);
      if (k == 0) {
        for (double h : dts)
          plan.push_back(ip_run(h, tolerances[k], ip_name(h, tolerances[k]), series));
      } else {
        for (int i : loose_steps)
          plan.push_back(ip_run(dts[i], tolerances[k], ip_name(dts[i], tolerances[k]), series));
      }
    }
    // Duplicate tolerances would give duplicate folders: keep the first of each name.
    std::vector<PlannedRun> unique;
    for (PlannedRun& r : plan)
      if (names.insert(r.name).second) unique.push_back(std::move(r));
    plan = std::move(unique);
  }

  // The reference: the finest IP run, or an extra one at --reference-dt.
  const double reference_dt = options.reference_dt > 0 ? options.reference_dt : dts.front();
  bool marked = false;
  if (use_ip) {
    for (PlannedRun& r : plan) {
      if (same_step(r.dt, reference_dt) && r.density_tolerance == tolerances.front()) {
        r.reference = true;
        marked = true;
        break;
      }
    }
  }
  if (!marked) {
    PlannedRun r = ip_run(reference_dt, tolerances.front(),
                          "ip_reference_h" + g3(reference_dt) + "_tol" + g3(tolerances.front()),
                          "ip reference");
    r.reference = true;
    plan.insert(plan.begin(), r);
  }

  if (use_wcsph) {
    struct Stiffness {
      std::string label, key;
      double sound_speed, override_speed;
    };
    std::vector<Stiffness> stiffnesses = {{"scene", "scene", in.sound_speed, 0.0}};
    const double artificial = 10 * in.max_speed;
    if (in.max_speed > 0 && std::fabs(artificial - in.sound_speed) > 0.01 * in.sound_speed)
      stiffnesses.push_back({"10 v_max", "10vmax", artificial, artificial});
    for (const Stiffness& s : stiffnesses) {
      const std::string series = s.key == "scene"
                                     ? "wcsph, scene stiffness (c = " + g3(s.sound_speed) + " m/s)"
                                     : "wcsph, c = 10 v_max = " + g3(s.sound_speed) + " m/s";
      for (double cfl : cfls) {
        PlannedRun r;
        r.name = "wcsph_" + s.key + "_cfl" + g3(cfl);
        r.solver = "wcsph";
        r.series = series;
        r.stiffness = s.label;
        r.cfl = cfl;
        r.sound_speed = s.sound_speed;
        r.bulk_modulus = in.rest_density * s.sound_speed * s.sound_speed;
        r.overrides = {"solvers.wcsph.cfl=" + exact(cfl),
                       "solvers.wcsph.sound_speed=" + exact(s.override_speed)};
        plan.push_back(r);
      }
    }
  }
  return plan;
}

// --- frames ------------------------------------------------------------------------------

std::vector<unsigned char> base64_decode(const std::string& text) {
  std::vector<unsigned char> out;
  out.reserve(text.size() / 4 * 3);
  uint32_t buffer = 0;
  int bits = 0;
  for (char c : text) {
    int value;
    if (c >= 'A' && c <= 'Z')
      value = c - 'A';
    else if (c >= 'a' && c <= 'z')
      value = c - 'a' + 26;
    else if (c >= '0' && c <= '9')
      value = c - '0' + 52;
    else if (c == '+')
      value = 62;
    else if (c == '/')
      value = 63;
    else if (c == '=')
      break;
    else if (c == ' ' || c == '\n' || c == '\r' || c == '\t')
      continue;
    else
      throw std::runtime_error(std::string("base64: unexpected character '") + c + "'");
    buffer = (buffer << 6) | static_cast<uint32_t>(value);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out.push_back(static_cast<unsigned char>((buffer >> bits) & 0xff));
    }
  }
  return out;
}

namespace {

/// The value of attribute `name` in the tag text `tag` (empty if absent).
std::string attribute(const std::string& tag, const std::string& name) {
  const std::string key = " " + name + "=\"";
  const auto at = tag.find(key);
  if (at == std::string::npos) return {};
  const auto start = at + key.size();
  const auto end = tag.find('"', start);
  return end == std::string::npos ? std::string() : tag.substr(start, end - start);
}

/// The opening tag and the text content of the DataArray named `name`.
bool find_data_array(const std::string& doc, const std::string& name, std::string& tag,
                     std::string& content) {
  std::size_t pos = 0;
  while ((pos = doc.find("<DataArray", pos)) != std::string::npos) {
    const auto close = doc.find('>', pos);
    if (close == std::string::npos) return false;
    tag = doc.substr(pos, close - pos);
    if (attribute(tag, "Name") == name) {
      const auto end = doc.find("</DataArray>", close);
      if (end == std::string::npos) return false;
      content = doc.substr(close + 1, end - close - 1);
      return true;
    }
    pos = close;
  }
  return false;
}

/// The raw bytes of a binary DataArray: base64 of [header][data], header UInt32 or UInt64.
std::vector<unsigned char> binary_payload(const std::string& content, int header_bytes,
                                          const std::string& what) {
  std::vector<unsigned char> raw = base64_decode(content);
  if (static_cast<int>(raw.size()) < header_bytes)
    throw std::runtime_error(what + ": truncated array");
  uint64_t bytes = 0;
  if (header_bytes == 4) {
    uint32_t h;
    std::memcpy(&h, raw.data(), 4);
    bytes = h;
  } else {
    std::memcpy(&bytes, raw.data(), 8);
  }
  if (raw.size() - header_bytes < bytes) throw std::runtime_error(what + ": truncated array");
  return std::vector<unsigned char>(raw.begin() + header_bytes, raw.begin() + header_bytes + bytes);
}

}  // namespace

ParticleFrame parse_vtu_frame(const std::string& doc, const std::string& what) {
  const auto file_tag_at = doc.find("<VTKFile");
  if (file_tag_at == std::string::npos) throw std::runtime_error(what + ": not a VTK XML file");
  const std::string file_tag = doc.substr(file_tag_at, doc.find('>', file_tag_at) - file_tag_at);
  const std::string header_type = attribute(file_tag, "header_type");
  const int header_bytes = header_type == "UInt64" ? 8 : 4;
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__
  const std::string host = "BigEndian";
#else
  const std::string host = "LittleEndian";
#endif
  const std::string order = attribute(file_tag, "byte_order");
  if (!order.empty() && order != host)
    throw std::runtime_error(what + ": byte order " + order + " differs from this machine's");

  ParticleFrame frame;
  std::string tag, content;
  if (find_data_array(doc, "TimeValue", tag, content)) {
    try {
      frame.time = std::stod(content);
    } catch (const std::exception&) {
      throw std::runtime_error(what + ": malformed TimeValue '" + content + "'");
    }
  }
  if (!find_data_array(doc, "Points", tag, content))
    throw std::runtime_error(what + ": no Points array");
  if (attribute(tag, "type") != "Float64" || attribute(tag, "format") != "binary" ||
      attribute(tag, "NumberOfComponents") != "3")
    throw std::runtime_error(what + ": Points must be binary Float64 with 3 components");
  const std::vector<unsigned char> points = binary_payload(content, header_bytes, what + " Points");
  if (points.size() % (3 * sizeof(double)) != 0)
    throw std::runtime_error(what + ": malformed Points");
  frame.position.resize(points.size() / sizeof(double));
  if (!points.empty()) std::memcpy(frame.position.data(), points.data(), points.size());

  if (!find_data_array(doc, "id", tag, content)) throw std::runtime_error(what + ": no id array");
  if (attribute(tag, "type") != "Int32" || attribute(tag, "format") != "binary")
    throw std::runtime_error(what + ": id must be binary Int32");
  const std::vector<unsigned char> ids = binary_payload(content, header_bytes, what + " id");
  if (ids.size() != frame.position.size() / 3 * sizeof(int32_t))
    throw std::runtime_error(what + ": id and Points have different lengths");
  std::vector<int32_t> id32(ids.size() / sizeof(int32_t));
  if (!ids.empty()) std::memcpy(id32.data(), ids.data(), ids.size());
  frame.id.assign(id32.begin(), id32.end());
  return frame;
}

namespace {

std::string read_text_file(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read '" + file.string() + "'");
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

}  // namespace

ParticleFrame read_vtu_frame(const fs::path& file) {
  return parse_vtu_frame(read_text_file(file), file.string());
}

std::vector<ParticleFrame> read_frame_series(const fs::path& run_folder) {
  const fs::path pvd = run_folder / "particles.pvd";
  std::vector<ParticleFrame> frames;
  if (!fs::exists(pvd)) return frames;
  const std::string doc = read_text_file(pvd);
  std::size_t pos = 0;
  while ((pos = doc.find("<DataSet", pos)) != std::string::npos) {
    const auto close = doc.find('>', pos);
    const std::string tag = doc.substr(pos, close - pos);
    pos = close;
    const std::string file = attribute(tag, "file");
    if (file.empty()) throw std::runtime_error(pvd.string() + ": a DataSet without a file");
    ParticleFrame frame = read_vtu_frame(run_folder / file);
    const std::string timestep = attribute(tag, "timestep");
    if (!timestep.empty()) frame.time = std::stod(timestep);
    frames.push_back(std::move(frame));
  }
  std::stable_sort(frames.begin(), frames.end(),
                   [](const ParticleFrame& a, const ParticleFrame& b) { return a.time < b.time; });
  return frames;
}

double position_rms(const ParticleFrame& a, const ParticleFrame& b) {
  if (a.size() != b.size())
    throw std::invalid_argument("position_rms: the frames hold " + std::to_string(a.size()) +
                                " and " + std::to_string(b.size()) + " particles");
  if (a.size() == 0) return nan_value;
  std::map<int, int> index_of;
  for (int i = 0; i < b.size(); ++i) index_of[b.id[i]] = i;
  double sum = 0;
  for (int i = 0; i < a.size(); ++i) {
    const auto it = index_of.find(a.id[i]);
    if (it == index_of.end())
      throw std::invalid_argument("position_rms: particle id " + std::to_string(a.id[i]) +
                                  " is missing from the other frame");
    const int j = it->second;
    for (int d = 0; d < 3; ++d) {
      const double diff = a.position[3 * i + d] - b.position[3 * j + d];
      sum += diff * diff;
    }
  }
  return std::sqrt(sum / a.size());
}

ReferenceError reference_error(const std::vector<ParticleFrame>& run,
                               const std::vector<ParticleFrame>& reference, double end_time,
                               double time_tolerance) {
  auto find = [&](const std::vector<ParticleFrame>& frames, double t) -> const ParticleFrame* {
    for (const ParticleFrame& f : frames)
      if (std::fabs(f.time - t) <= time_tolerance) return &f;
    return nullptr;
  };
  ReferenceError e;
  double sum = 0;
  for (const ParticleFrame& f : run) {
    if (f.time <= time_tolerance) continue;  // the initial state is the same in every run
    const ParticleFrame* r = find(reference, f.time);
    if (!r) continue;
    const double rms = position_rms(f, *r);
    sum += rms * rms;
    ++e.frames_used;
  }
  if (e.frames_used > 0) e.frames = std::sqrt(sum / e.frames_used);
  const ParticleFrame* a = find(run, end_time);
  const ParticleFrame* b = find(reference, end_time);
  if (a && b) e.end = position_rms(*a, *b);
  return e;
}

// --- tables ------------------------------------------------------------------------------

int CompareTable::column(const std::string& name) const {
  for (std::size_t c = 0; c < columns.size(); ++c)
    if (columns[c] == name) return static_cast<int>(c);
  return -1;
}

bool is_error_column(const std::string& name) {
  auto ends_with = [&](const std::string& suffix) {
    return name.size() >= suffix.size() &&
           name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
  };
  return ends_with("_error") || ends_with("_error_shifted") ||
         name.rfind("reference_position_rms", 0) == 0 || name == "residual_max_speed";
}

namespace {

/// Scene metrics in a fixed order first (docs/scenes.md), any other after them by name.
const std::vector<std::string> known_metrics = {"front_rms_error",    "front_rms_error_shifted",
                                                "front_best_shift_T", "height_rms_error",
                                                "front_points",       "height_points",
                                                "semi_axis_error",    "semi_axis_points",
                                                "pressure_rms_error", "fluid_height",
                                                "residual_max_speed"};

const std::vector<std::string> reference_columns = {
    "reference_position_rms", "reference_position_rms_per_spacing", "reference_position_rms_frames",
    "reference_position_rms_frames_per_spacing"};

double number_or_nan(const nlohmann::json& j, const std::string& key) {
  if (!j.is_object() || !j.contains(key)) return nan_value;
  const nlohmann::json& v = j[key];
  return v.is_number() ? v.get<double>() : nan_value;
}

}  // namespace

CompareTable make_compare_table(const std::vector<CompareResult>& results, double spacing) {
  // Every numeric metric that appears in any summary.
  std::vector<std::string> metrics;
  std::set<std::string> seen;
  for (const std::string& m : known_metrics) {
    for (const CompareResult& r : results) {
      const nlohmann::json& ms = r.summary.value("metrics", nlohmann::json::object());
      if (ms.contains(m) && (ms[m].is_number() || ms[m].is_null())) {
        metrics.push_back(m);
        seen.insert(m);
        break;
      }
    }
  }
  std::set<std::string> others;
  for (const CompareResult& r : results) {
    const nlohmann::json& ms = r.summary.value("metrics", nlohmann::json::object());
    for (auto it = ms.begin(); it != ms.end(); ++it)
      if (!seen.count(it.key()) && (it->is_number() || it->is_null())) others.insert(it.key());
  }
  metrics.insert(metrics.end(), others.begin(), others.end());

  CompareTable table;
  table.columns = {"name",
                   "solver",
                   "series",
                   "stiffness",
                   "is_reference",
                   "dt",
                   "bulk_modulus",
                   "sound_speed",
                   "cfl",
                   "density_tolerance",
                   "status",
                   "wall_time_s",
                   "steps",
                   "simulated_time",
                   "newton_iterations_total",
                   "newton_iterations_mean"};
  table.columns.insert(table.columns.end(), metrics.begin(), metrics.end());
  for (const char* c : {"max_density_error", "mean_density_error", "penetrations"})
    table.columns.push_back(c);
  table.columns.insert(table.columns.end(), reference_columns.begin(), reference_columns.end());
  table.columns.push_back("reference_frames");
  table.columns.push_back("message");

  using Cell = CompareCell;
  for (const CompareResult& r : results) {
    const nlohmann::json& s = r.summary;
    const std::string status = s.value("status", std::string("failed"));
    const bool ip = r.run.solver == "ip";
    const bool ok = status == "ok";
    auto num = [](double x) { return Cell::of_number(x); };
    auto from_summary = [&](const std::string& key) {
      return s.contains(key) ? num(number_or_nan(s, key)) : Cell{};
    };
    std::vector<Cell> row;
    row.push_back(Cell::of_text(r.run.name));
    row.push_back(Cell::of_text(r.run.solver));
    row.push_back(Cell::of_text(r.run.series));
    row.push_back(Cell::of_text(r.run.stiffness));
    row.push_back(Cell::of_text(r.run.reference ? "yes" : "no"));
    // WCSPH's step is adaptive: its column is the mean step taken.
    const long steps = s.value("steps", 0L);
    if (ip)
      row.push_back(num(r.run.dt));
    else if (steps > 0)
      row.push_back(num(s.value("simulated_time", 0.0) / steps));
    else
      row.push_back(Cell{});
    row.push_back(num(r.run.bulk_modulus));
    row.push_back(num(r.run.sound_speed));
    row.push_back(ip ? Cell{} : num(r.run.cfl));
    row.push_back(ip ? num(r.run.density_tolerance) : Cell{});
    row.push_back(Cell::of_text(status));
    row.push_back(from_summary("wall_time_s"));
    row.push_back(from_summary("steps"));
    row.push_back(from_summary("simulated_time"));
    row.push_back(ip ? from_summary("newton_iterations_total") : Cell{});
    row.push_back(ip ? from_summary("newton_iterations_mean") : Cell{});
    const nlohmann::json& ms = s.value("metrics", nlohmann::json::object());
    for (const std::string& m : metrics)
      row.push_back(ms.contains(m) ? num(number_or_nan(ms, m)) : Cell{});
    row.push_back(from_summary("max_density_error"));
    row.push_back(from_summary("mean_density_error"));
    row.push_back(from_summary("penetrations"));
    if (ok) {
      row.push_back(num(r.reference.end));
      row.push_back(num(r.reference.end / spacing));
      row.push_back(num(r.reference.frames));
      row.push_back(num(r.reference.frames / spacing));
      row.push_back(num(r.reference.frames_used));
    } else {
      for (int k = 0; k < 5; ++k) row.push_back(Cell{});
    }
    row.push_back(Cell::of_text(s.value("message", std::string())));
    table.rows.push_back(std::move(row));
  }
  return table;
}

std::vector<std::vector<bool>> best_cells(const CompareTable& table) {
  std::vector<std::vector<bool>> best(table.rows.size(),
                                      std::vector<bool>(table.columns.size(), false));
  const int solver = table.column("solver"), status = table.column("status"),
            reference = table.column("is_reference");
  for (std::size_t c = 0; c < table.columns.size(); ++c) {
    if (!is_error_column(table.columns[c])) continue;
    const bool reference_column = table.columns[c].rfind("reference_", 0) == 0;
    std::map<std::string, double> lowest;
    auto eligible = [&](const std::vector<CompareCell>& row) {
      if (row[c].kind != CompareCell::number || !std::isfinite(row[c].number_value)) return false;
      if (status >= 0 && row[status].value != "ok") return false;
      if (reference_column && reference >= 0 && row[reference].value == "yes") return false;
      return true;
    };
    for (const auto& row : table.rows) {
      if (!eligible(row)) continue;
      const std::string key = solver >= 0 ? row[solver].value : "";
      auto it = lowest.find(key);
      if (it == lowest.end() || row[c].number_value < it->second) lowest[key] = row[c].number_value;
    }
    for (std::size_t r = 0; r < table.rows.size(); ++r) {
      const auto& row = table.rows[r];
      if (eligible(row) && row[c].number_value == lowest[solver >= 0 ? row[solver].value : ""])
        best[r][c] = true;
    }
  }
  return best;
}

namespace {

std::string csv_text(const std::string& text) {
  if (text.find_first_of(",\"\r\n") == std::string::npos) return text;
  std::string out = "\"";
  for (char c : text) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

/// A number for people: integers as such, the rest to 3 significant digits.
std::string human_number(double x) {
  if (std::isnan(x)) return "nan";
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  if (x == std::floor(x) && std::fabs(x) < 1e7) return format("%.0f", x);
  return g3(x);
}

std::string human_cell(const CompareCell& cell, const std::string& column) {
  switch (cell.kind) {
    case CompareCell::empty:
      return "";
    case CompareCell::number:
      // Physical quantities to 3 digits (1e+06 Pa, not 1000000); counts in full.
      if (column == "dt" || column == "bulk_modulus" || column == "sound_speed" ||
          column == "cfl" || column == "density_tolerance")
        return std::isfinite(cell.number_value) ? g3(cell.number_value)
                                                : human_number(cell.number_value);
      return human_number(cell.number_value);
    case CompareCell::text:
      if (column == "status" && cell.value == "over_budget") return "over budget";
      return cell.value;
  }
  return "";
}

/// The columns shown to people: everything but the curve label and the message (both in the CSV).
bool shown_in_markdown(const std::string& column) {
  return column != "series" && column != "message";
}

}  // namespace

std::string compare_csv(const CompareTable& table) {
  std::string out;
  for (std::size_t c = 0; c < table.columns.size(); ++c) out += (c ? "," : "") + table.columns[c];
  out += '\n';
  for (const auto& row : table.rows) {
    for (std::size_t c = 0; c < row.size(); ++c) {
      if (c) out += ',';
      if (row[c].kind == CompareCell::number)
        out += format_csv_number(row[c].number_value);
      else if (row[c].kind == CompareCell::text)
        out += csv_text(row[c].value);
    }
    out += '\n';
  }
  return out;
}

std::string markdown_table(const CompareTable& table) {
  const auto best = best_cells(table);
  std::vector<std::size_t> shown;
  for (std::size_t c = 0; c < table.columns.size(); ++c)
    if (shown_in_markdown(table.columns[c])) shown.push_back(c);
  std::string out = "|";
  for (std::size_t c : shown) out += " " + table.columns[c] + " |";
  out += "\n|";
  for (std::size_t c : shown)
    out += table.rows.empty() || table.rows[0][c].kind != CompareCell::number ? "---|" : "---:|";
  out += "\n";
  for (std::size_t r = 0; r < table.rows.size(); ++r) {
    out += "|";
    for (std::size_t c : shown) {
      std::string text = human_cell(table.rows[r][c], table.columns[c]);
      if (text.empty()) text = "—";
      std::string escaped;
      for (char ch : text) escaped += ch == '|' ? std::string("\\|") : std::string(1, ch);
      if (best[r][c]) escaped = "**" + escaped + "**";
      out += " " + escaped + " |";
    }
    out += "\n";
  }
  return out;
}

std::string compare_markdown(const CompareTable& table, const SweepInputs& in,
                             const CompareOptions& options, const std::string& scene_name,
                             const std::vector<CompareResult>& results) {
  std::string md = "# Work-precision comparison: " + scene_name + "\n\n";
  md += "Scene `" + options.scene_path + "`";
  if (!options.overrides.empty()) {
    md += " with";
    for (const std::string& o : options.overrides) md += " `--set " + o + "`";
  }
  md += format(": %dD, %d particles, spacing s = %s m, end time %s s, output every %s s.\n",
               in.dimension, in.particles, g3(in.spacing).c_str(), g3(in.end_time).c_str(),
               g3(in.output_interval).c_str());
  std::string blas, threads;
  for (const CompareResult& r : results) {
    if (r.summary.contains("blas")) blas = r.summary.value("blas", std::string());
    if (r.summary.contains("threads")) threads = std::to_string(r.summary.value("threads", 0));
  }
  md += "Every run used " + (threads.empty() ? std::string("the same number of") : threads) +
        " OpenMP thread(s)" + (blas.empty() ? std::string() : ", BLAS `" + blas + "`") +
        (options.budget > 0 ? ", a wall-time budget of " + g3(options.budget) + " s per run"
                            : std::string()) +
        ".\n\n";
  md += "Sweep: the scene's bulk modulus κ = " + g3(in.bulk_modulus) +
        " Pa (c = √(κ/ρ0) = " + g3(in.sound_speed) + " m/s), v_max = " + g3(in.max_speed) +
        " m/s, WCSPH CFL step at the scene's stiffness " + g3(in.wcsph_cfl) +
        " r_s / (c + v_max) = " + g3(in.wcsph_cfl_dt) + " s. ";
  const CompareResult* reference = nullptr;
  for (const CompareResult& r : results)
    if (r.run.reference) reference = &r;
  if (reference)
    md += "Reference: `" + reference->run.name + "` (IP, h = " + g3(reference->run.dt) +
          " s, density tolerance " + g3(reference->run.density_tolerance) + ", status " +
          reference->summary.value("status", std::string("failed")) + ").";
  md += "\n\n";
  md += markdown_table(table);
  md +=
      "\n**Bold**: the lowest value of an error column among each solver's finished runs (the "
      "reference run left out of the reference columns). `dt` is the IP step, or WCSPH's mean "
      "step; `bulk_modulus` is ρ0 c², WCSPH's effective stiffness at an artificial sound speed. "
      "`reference_position_rms` is the RMS particle-position difference to the reference run at "
      "the end time (m, and per particle spacing), `reference_position_rms_frames` the same over "
      "every output frame after t = 0 (`reference_frames` of them). The scene metrics are those "
      "of docs/scenes.md. Every column is described in docs/results.md.\n\n";
  md += "![Work-precision diagram: error against wall time](compare.png)\n";
  std::string notes;
  for (const CompareResult& r : results) {
    const std::string status = r.summary.value("status", std::string("failed"));
    const std::string message = r.summary.value("message", std::string());
    if (status != "ok" || !message.empty())
      notes += "- `" + r.run.name + "` (" + (status == "over_budget" ? "over budget" : status) +
               "): " + (message.empty() ? "no message" : message) + "\n";
  }
  if (!notes.empty()) md += "\nRuns that did not finish:\n\n" + notes;
  return md;
}

std::string text_table(const CompareTable& table) {
  static const std::map<std::string, std::string> short_names = {
      {"wall_time_s", "wall_s"},
      {"newton_iterations_total", "newton"},
      {"front_rms_error", "front"},
      {"front_rms_error_shifted", "front_shifted"},
      {"height_rms_error", "height"},
      {"semi_axis_error", "semi_axes"},
      {"pressure_rms_error", "pressure"},
      {"residual_max_speed", "resid_speed"},
      {"max_density_error", "max_compr"},
      {"mean_density_error", "mean_compr"},
      {"reference_position_rms_per_spacing", "ref_end/s"},
      {"reference_position_rms_frames_per_spacing", "ref_frames/s"}};
  std::vector<std::size_t> shown;
  for (std::size_t c = 0; c < table.columns.size(); ++c) {
    const std::string& name = table.columns[c];
    const bool absolute_reference =
        name == "reference_position_rms" || name == "reference_position_rms_frames";
    if (name == "name" || name == "status" || name == "dt" || name == "wall_time_s" ||
        name == "steps" || name == "newton_iterations_total" ||
        (is_error_column(name) && !absolute_reference))
      shown.push_back(c);
  }
  const auto best = best_cells(table);
  std::vector<std::vector<std::string>> cells(table.rows.size() + 1);
  for (std::size_t c : shown) {
    const auto it = short_names.find(table.columns[c]);
    cells[0].push_back(it == short_names.end() ? table.columns[c] : it->second);
  }
  for (std::size_t r = 0; r < table.rows.size(); ++r)
    for (std::size_t c : shown) {
      std::string text = human_cell(table.rows[r][c], table.columns[c]);
      if (text.empty()) text = "-";
      cells[r + 1].push_back(best[r][c] ? text + "*" : text);
    }
  std::vector<std::size_t> width(shown.size(), 0);
  for (const auto& line : cells)
    for (std::size_t k = 0; k < line.size(); ++k) width[k] = std::max(width[k], line[k].size());
  std::string out;
  for (const auto& line : cells) {
    for (std::size_t k = 0; k < line.size(); ++k) {
      const std::string pad(width[k] - line[k].size(), ' ');
      out += k == 0 ? line[k] + pad : "  " + pad + line[k];  // names left, numbers right
    }
    out += '\n';
  }
  out +=
      "(* the lowest error of each solver; ref_*/s: position RMS against the reference run, per "
      "particle spacing)\n";
  return out;
}

std::string plot_compare(const fs::path& csv, const fs::path& png) {
  const std::string python = "/usr/bin/python3";
  const std::string script = std::string(IPSPH_SOURCE_DIR) + "/app/plot_compare.py";
  if (::access(python.c_str(), X_OK) != 0) return python + " is not available";
  if (!fs::exists(script)) return "the plotting script " + script + " is missing";
  std::error_code ignored;
  fs::remove(png, ignored);
  const std::string csv_arg = csv.string(), png_arg = png.string();
  std::vector<char*> argv = {const_cast<char*>(python.c_str()), const_cast<char*>(script.c_str()),
                             const_cast<char*>(csv_arg.c_str()), const_cast<char*>(png_arg.c_str()),
                             nullptr};
  pid_t pid;
  const int spawned = posix_spawn(&pid, python.c_str(), nullptr, nullptr, argv.data(), environ);
  if (spawned != 0) return "cannot start " + python + ": " + std::strerror(spawned);
  int wait_status = 0;
  if (waitpid(pid, &wait_status, 0) < 0) return "waiting for the plotting script failed";
  if (!WIFEXITED(wait_status) || WEXITSTATUS(wait_status) != 0)
    return python + " " + script + " failed (exit status " +
           std::to_string(WIFEXITED(wait_status) ? WEXITSTATUS(wait_status) : -1) +
           "; its message is above)";
  if (!fs::exists(png)) return "the plotting script wrote no " + png.string();
  return {};
}

// --- the command -------------------------------------------------------------------------

namespace {

using Clock = std::chrono::steady_clock;

/// The progress of the whole sweep on stderr: a bar (only on a terminal) and one line per
/// finished run.
class SweepProgress {
 public:
  SweepProgress(bool enabled, int runs)
      : enabled_(enabled),
        bar_(enabled && isatty(STDERR_FILENO)),
        runs_(runs),
        start_(Clock::now()) {}

  void start_run(int index, const std::string& name) {
    index_ = index;
    name_ = name;
    last_draw_ = -1;
    draw(0.0);
  }
  void step(double t, double end_time) { draw(end_time > 0 ? t / end_time : 0.0); }
  void finish_run(const std::string& text) {
    if (!enabled_) return;
    std::fprintf(stderr, "%s[%d/%d] %s\n", bar_ ? "\r\033[K" : "", index_ + 1, runs_, text.c_str());
    std::fflush(stderr);
  }
  void done() {
    if (bar_) std::fprintf(stderr, "\r\033[K");
  }

 private:
  double elapsed() const { return std::chrono::duration<double>(Clock::now() - start_).count(); }
  void draw(double run_fraction) {
    if (!bar_) return;
    const double now = elapsed();
    if (last_draw_ >= 0 && now - last_draw_ < 0.2) return;
    last_draw_ = now;
    const double fraction = (index_ + std::clamp(run_fraction, 0.0, 1.0)) / runs_;
    const int width = 30, filled = static_cast<int>(fraction * width);
    std::string bar(filled, '#');
    bar += std::string(width - filled, '-');
    std::fprintf(stderr, "\r\033[K[%s] %3.0f%%  run %d/%d %s (%.0f%%)  %.0f s", bar.c_str(),
                 100 * fraction, index_ + 1, runs_, name_.c_str(), 100 * run_fraction, now);
    std::fflush(stderr);
  }

  bool enabled_, bar_;
  int runs_, index_ = 0;
  std::string name_;
  Clock::time_point start_;
  double last_draw_ = -1;
};

}  // namespace

int run_compare(const CompareOptions& options, std::vector<CompareResult>* results_out) {
  const Scene scene = load_scene(options.scene_path, options.overrides);  // bad input throws here
  if (options.threads > 0) omp_set_num_threads(options.threads);
  const SweepInputs inputs = sweep_inputs(scene);
  const std::vector<PlannedRun> plan = plan_compare(inputs, options);

  const fs::path out(options.out_dir);
  fs::create_directories(out / "runs");
  SweepProgress progress(!options.quiet, static_cast<int>(plan.size()));
  std::vector<CompareResult> results;
  for (std::size_t k = 0; k < plan.size(); ++k) {
    const PlannedRun& planned = plan[k];
    CompareResult result;
    result.run = planned;
    RunOptions run;
    run.scene_path = options.scene_path;
    run.solver = planned.solver;
    run.out_dir = (out / "runs" / planned.name).string();
    run.dt = planned.solver == "ip" ? planned.dt : 0.0;
    run.overrides = options.overrides;
    run.overrides.insert(run.overrides.end(), planned.overrides.begin(), planned.overrides.end());
    run.threads = options.threads;
    run.quiet = true;
    run.write_frames = true;
    run.wall_time_budget = options.budget;
    run.on_step = [&](double t, double end_time) { progress.step(t, end_time); };
    std::error_code ignored;
    fs::remove_all(run.out_dir, ignored);  // frames of an earlier compare must not mix in
    progress.start_run(static_cast<int>(k), planned.name);
    try {
      result.summary = run_scene(run).summary;
    } catch (const std::exception& e) {
      result.summary = {{"status", "failed"}, {"message", e.what()}};
    }
    const std::string status = result.summary.value("status", std::string("failed"));
    progress.finish_run(planned.name + ": " + (status == "over_budget" ? "over budget" : status) +
                        format(", %.2f s wall, %ld steps", result.summary.value("wall_time_s", 0.0),
                               result.summary.value("steps", 0L)));
    results.push_back(std::move(result));
  }
  progress.done();

  // Errors against the reference run, frame by frame (particles matched by id).
  std::vector<std::string> warnings;
  const CompareResult* reference = nullptr;
  for (const CompareResult& r : results)
    if (r.run.reference) reference = &r;
  const std::string reference_status =
      reference ? reference->summary.value("status", std::string("failed"))
                : std::string("missing");
  if (reference && (reference_status == "ok" || reference_status == "over_budget")) {
    if (reference_status != "ok")
      warnings.push_back("the reference run " + reference->run.name +
                         " went over budget: the reference errors use the frames it reached, and "
                         "the end-time error is not available");
    try {
      const std::vector<ParticleFrame> reference_frames =
          read_frame_series(out / "runs" / reference->run.name);
      for (CompareResult& r : results) {
        if (r.summary.value("status", std::string()) != "ok") continue;
        try {
          r.reference = reference_error(
              read_frame_series(out / "runs" / r.run.name), reference_frames,
              r.summary.value("simulated_time", scene.end_time), 1e-6 * scene.output_interval);
        } catch (const std::exception& e) {
          warnings.push_back("no reference error for " + r.run.name + ": " + e.what());
        }
      }
    } catch (const std::exception& e) {
      warnings.push_back(std::string("cannot read the reference frames: ") + e.what());
    }
  } else {
    warnings.push_back("the reference run " + (reference ? reference->run.name : std::string()) +
                       " " + reference_status + ": no reference errors");
  }

  const CompareTable table = make_compare_table(results, inputs.spacing);
  write_file_atomic(out / "compare.csv", compare_csv(table));
  write_file_atomic(out / "compare.md",
                    compare_markdown(table, inputs, options, scene.name, results));
  if (options.plot) {
    const std::string problem = plot_compare(out / "compare.csv", out / "compare.png");
    if (!problem.empty())
      warnings.push_back("compare.png not written: " + problem +
                         " (compare.csv and compare.md are)");
  }
  if (!options.quiet) {
    std::printf("%s", text_table(table).c_str());
    std::printf(
        "results: %s, %s%s\n", (out / "compare.csv").c_str(), (out / "compare.md").c_str(),
        fs::exists(out / "compare.png") ? (", " + (out / "compare.png").string()).c_str() : "");
  }
  for (const std::string& w : warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
  if (results_out) *results_out = std::move(results);
  return exit_ok;
}

}  // namespace ipsph
