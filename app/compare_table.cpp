#include "app/compare_table.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "app/output.hpp"
#include "app/text_format.hpp"

namespace ipsph {

namespace {

using text::format;
using text::g3;

const double nan_value = std::numeric_limits<double>::quiet_NaN();

}  // namespace

std::string run_status(const nlohmann::json& summary) {
  return summary.value("status", std::string("failed"));
}

bool is_finished(const std::string& status) { return status == "ok" || status == "degraded"; }

std::string status_for_people(const std::string& status) {
  return status == "over_budget" ? "over budget" : status;
}

const CompareResult* reference_result(const std::vector<CompareResult>& results,
                                      const std::string& resolution) {
  const CompareResult* reference = nullptr;
  for (const CompareResult& r : results)
    if (r.run.reference && r.run.resolution == resolution) reference = &r;
  return reference;
}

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

namespace {

/// Every numeric metric that appears in any summary: the known ones in their order, then the
/// others by name.
std::vector<std::string> metric_columns(const std::vector<CompareResult>& results) {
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
  return metrics;
}

std::vector<std::string> table_columns(const std::vector<std::string>& metrics) {
  std::vector<std::string> columns = {"name",
                                      "solver",
                                      "series",
                                      "setting",
                                      "registry_solver",
                                      "resolution",
                                      "particles_across",
                                      "spacing",
                                      "particles",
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
  columns.insert(columns.end(), metrics.begin(), metrics.end());
  for (const char* c : {"max_density_error", "mean_density_error", "penetrations"})
    columns.push_back(c);
  columns.insert(columns.end(), reference_columns.begin(), reference_columns.end());
  columns.push_back("reference_frames");
  columns.push_back("message");
  return columns;
}

/// The cells from the name to the tolerance, in the order of table_columns.
void add_run_cells(std::vector<CompareCell>& row, const CompareResult& r, long steps) {
  using Cell = CompareCell;
  auto num = [](double x) { return Cell::of_number(x); };
  auto optional = [&](double x) { return std::isnan(x) ? Cell{} : num(x); };
  row.push_back(Cell::of_text(r.run.name));
  row.push_back(Cell::of_text(r.run.solver));
  row.push_back(Cell::of_text(r.run.series));
  row.push_back(Cell::of_text(r.run.setting));
  row.push_back(Cell::of_text(r.run.registry_solver));
  row.push_back(Cell::of_text(r.run.resolution));
  row.push_back(r.run.particles_across > 0 ? num(r.run.particles_across) : Cell{});
  row.push_back(r.run.spacing > 0 ? num(r.run.spacing) : Cell{});
  row.push_back(r.run.particles > 0 ? num(r.run.particles) : Cell{});
  row.push_back(Cell::of_text(r.run.stiffness));
  row.push_back(Cell::of_text(r.run.reference ? "yes" : "no"));
  // A CFL-stepped run's step is adaptive: its column is the mean step taken.
  if (r.run.dt > 0)
    row.push_back(num(r.run.dt));
  else if (steps > 0)
    row.push_back(num(r.summary.value("simulated_time", 0.0) / steps));
  else
    row.push_back(Cell{});
  row.push_back(num(r.run.bulk_modulus));
  row.push_back(num(r.run.sound_speed));
  row.push_back(optional(r.run.cfl));
  row.push_back(optional(r.run.density_tolerance));
}

/// The row of one run, in the order of table_columns; the reference errors per spacing use
/// the run's own spacing (else `spacing`).
std::vector<CompareCell> table_row(const CompareResult& r, const std::vector<std::string>& metrics,
                                   double spacing) {
  using Cell = CompareCell;
  const nlohmann::json& s = r.summary;
  const std::string status = run_status(s);
  const bool newton = r.run.registry_solver == "ip";
  auto num = [](double x) { return Cell::of_number(x); };
  auto from_summary = [&](const std::string& key) {
    return s.contains(key) ? num(number_or_nan(s, key)) : Cell{};
  };
  std::vector<Cell> row;
  add_run_cells(row, r, s.value("steps", 0L));
  row.push_back(Cell::of_text(status));
  row.push_back(from_summary("wall_time_s"));
  row.push_back(from_summary("steps"));
  row.push_back(from_summary("simulated_time"));
  row.push_back(newton ? from_summary("newton_iterations_total") : Cell{});
  row.push_back(newton ? from_summary("newton_iterations_mean") : Cell{});
  const nlohmann::json& ms = s.value("metrics", nlohmann::json::object());
  for (const std::string& m : metrics)
    row.push_back(ms.contains(m) ? num(number_or_nan(ms, m)) : Cell{});
  row.push_back(from_summary("max_density_error"));
  row.push_back(from_summary("mean_density_error"));
  row.push_back(from_summary("penetrations"));
  const double s_run = r.run.spacing > 0 ? r.run.spacing : spacing;
  if (is_finished(status)) {
    row.push_back(num(r.reference.end));
    row.push_back(num(r.reference.end / s_run));
    row.push_back(num(r.reference.frames));
    row.push_back(num(r.reference.frames / s_run));
    row.push_back(num(r.reference.frames_used));
  } else {
    for (int k = 0; k < 5; ++k) row.push_back(Cell{});
  }
  row.push_back(Cell::of_text(s.value("message", std::string())));
  return row;
}

}  // namespace

CompareTable make_compare_table(const std::vector<CompareResult>& results, double spacing) {
  const std::vector<std::string> metrics = metric_columns(results);
  CompareTable table;
  table.columns = table_columns(metrics);
  for (const CompareResult& r : results) table.rows.push_back(table_row(r, metrics, spacing));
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
      if (status >= 0 && !is_finished(row[status].value)) return false;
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

/// The columns of the full table shown to people: everything but the curve label, the short
/// table's setting, the registry name, the level tag (in the name) and the message (all in
/// the CSV).
bool shown_in_markdown(const std::string& column) {
  return column != "series" && column != "message" && column != "setting" &&
         column != "registry_solver" && column != "resolution";
}

}  // namespace

std::string human_cell(const CompareCell& cell, const std::string& column) {
  switch (cell.kind) {
    case CompareCell::empty:
      return "";
    case CompareCell::number:
      // Physical quantities to 3 digits (1e+06 Pa, not 1000000); counts in full.
      if (column == "dt" || column == "bulk_modulus" || column == "sound_speed" ||
          column == "cfl" || column == "density_tolerance" || column == "spacing" ||
          column == "particles_across")
        return std::isfinite(cell.number_value) ? g3(cell.number_value)
                                                : human_number(cell.number_value);
      return human_number(cell.number_value);
    case CompareCell::text:
      return column == "status" ? status_for_people(cell.value) : cell.value;
  }
  return "";
}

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

}  // namespace ipsph
