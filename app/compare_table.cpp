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
  const std::string status = summary.value("status", std::string("failed"));
  // A run whose steps hit the iteration cap finished: the sweep measures it as before the
  // "degraded" status existed (its cap hits are in the iteration_cap_hits column).
  return status == "degraded" ? "ok" : status;
}

std::string status_for_people(const std::string& status) {
  return status == "over_budget" ? "over budget" : status;
}

const CompareResult* reference_result(const std::vector<CompareResult>& results) {
  const CompareResult* reference = nullptr;
  for (const CompareResult& r : results)
    if (r.run.reference) reference = &r;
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

/// The row of one run, in the order of table_columns.
std::vector<CompareCell> table_row(const CompareResult& r, const std::vector<std::string>& metrics,
                                   double spacing) {
  using Cell = CompareCell;
  const nlohmann::json& s = r.summary;
  const std::string status = run_status(s);
  const bool ip = r.run.solver == "ip";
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
  if (status == "ok") {
    row.push_back(num(r.reference.end));
    row.push_back(num(r.reference.end / spacing));
    row.push_back(num(r.reference.frames));
    row.push_back(num(r.reference.frames / spacing));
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
      return column == "status" ? status_for_people(cell.value) : cell.value;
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
  const CompareResult* reference = reference_result(results);
  if (reference)
    md += "Reference: `" + reference->run.name + "` (IP, h = " + g3(reference->run.dt) +
          " s, density tolerance " + g3(reference->run.density_tolerance) + ", status " +
          run_status(reference->summary) + ").";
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
    const std::string status = run_status(r.summary);
    const std::string message = r.summary.value("message", std::string());
    if (status != "ok" || !message.empty())
      notes += "- `" + r.run.name + "` (" + status_for_people(status) +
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

}  // namespace ipsph
