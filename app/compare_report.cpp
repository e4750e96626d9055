#include "app/compare_report.hpp"

#include <algorithm>
#include <cmath>
#include <map>

#include "app/text_format.hpp"

namespace ipsph {

namespace {

using text::format;
using text::g3;

/// The finite number in a row's cell, or NaN.
double number_at(const std::vector<CompareCell>& row, int column) {
  if (column < 0 || row[column].kind != CompareCell::number) return std::nan("");
  return row[column].number_value;
}

std::string text_at(const std::vector<CompareCell>& row, int column) {
  return column < 0 ? std::string() : row[column].value;
}

/// Whether a row stands in the fronts and the headline of `error_column`: finished, with a
/// finite wall time and error, and not the reference row of a reference_* column (its own 0).
bool counts_for(const CompareTable& table, const std::vector<CompareCell>& row,
                const std::string& error_column) {
  if (!is_finished(text_at(row, table.column("status")))) return false;
  if (error_column.rfind("reference_", 0) == 0 &&
      text_at(row, table.column("is_reference")) == "yes")
    return false;
  return std::isfinite(number_at(row, table.column("wall_time_s"))) &&
         std::isfinite(number_at(row, table.column(error_column)));
}

/// The solvers of the table, in the order they first appear.
std::vector<std::string> solvers_of(const CompareTable& table) {
  std::vector<std::string> solvers;
  const int solver = table.column("solver");
  for (const auto& row : table.rows)
    if (std::find(solvers.begin(), solvers.end(), text_at(row, solver)) == solvers.end())
      solvers.push_back(text_at(row, solver));
  return solvers;
}

}  // namespace

std::string headline_metric(const std::string& validation_type) {
  if (validation_type == "martin_moyce") return "front_rms_error";
  if (validation_type == "elliptical_drop") return "semi_axis_error";
  if (validation_type == "hydrostatic") return "pressure_rms_error";
  return "reference_position_rms_frames_per_spacing";
}

ErrorTarget error_target(const Scene& scene, const CompareOptions& options) {
  ErrorTarget target;
  target.metric = headline_metric(scene.validation.type);
  if (options.error_target > 0) {
    target.value = options.error_target;
    target.source = "--error-target";
  } else if (scene.validation.error_target > 0) {
    target.value = scene.validation.error_target;
    target.source = "the scene's validation.error_target";
  }
  return target;
}

std::vector<bool> pareto_front(const CompareTable& table, const std::string& error_column) {
  const int wall = table.column("wall_time_s"), error = table.column(error_column),
            solver = table.column("solver");
  std::vector<bool> front(table.rows.size(), false);
  if (error < 0) return front;
  for (std::size_t i = 0; i < table.rows.size(); ++i) {
    const auto& a = table.rows[i];
    if (!counts_for(table, a, error_column)) continue;
    bool dominated = false;
    for (std::size_t j = 0; j < table.rows.size() && !dominated; ++j) {
      const auto& b = table.rows[j];
      if (j == i || text_at(b, solver) != text_at(a, solver) || !counts_for(table, b, error_column))
        continue;
      const double wa = number_at(a, wall), wb = number_at(b, wall);
      const double ea = number_at(a, error), eb = number_at(b, error);
      dominated = wb <= wa && eb <= ea && (wb < wa || eb < ea);
    }
    front[i] = !dominated;
  }
  return front;
}

namespace {

/// The fastest row of a solver within the target, and its lowest error.
struct SolverBest {
  std::string solver;
  int fastest = -1;  // row with error <= target, least wall time
  int lowest = -1;   // row with the least error
};

std::vector<SolverBest> best_of_each_solver(const CompareTable& table, const ErrorTarget& target) {
  const int wall = table.column("wall_time_s"), error = table.column(target.metric),
            solver = table.column("solver");
  std::vector<SolverBest> best;
  for (const std::string& s : solvers_of(table)) {
    SolverBest b{s};
    for (int r = 0; r < static_cast<int>(table.rows.size()); ++r) {
      const auto& row = table.rows[r];
      if (text_at(row, solver) != s || !counts_for(table, row, target.metric)) continue;
      const double e = number_at(row, error);
      if (b.lowest < 0 || e < number_at(table.rows[b.lowest], error)) b.lowest = r;
      if (e <= target.value &&
          (b.fastest < 0 || number_at(row, wall) < number_at(table.rows[b.fastest], wall)))
        b.fastest = r;
    }
    best.push_back(b);
  }
  return best;
}

/// "`name` (n = 20, h = 0.002 s, tol 0.001; degraded) in 1.23 s, error 0.0456".
std::string describe_run(const CompareTable& table, int r, const std::string& metric) {
  const auto& row = table.rows[r];
  std::string about = text_at(row, table.column("setting"));
  const double across = number_at(row, table.column("particles_across"));
  if (std::isfinite(across)) about = "n = " + g3(across) + (about.empty() ? "" : ", ") + about;
  if (text_at(row, table.column("status")) == "degraded")
    about += (about.empty() ? "" : "; ") + std::string("degraded");
  return "`" + text_at(row, table.column("name")) + "`" +
         (about.empty() ? "" : " (" + about + ")") + " in " +
         g3(number_at(row, table.column("wall_time_s"))) + " s, error " +
         g3(number_at(row, table.column(metric)));
}

}  // namespace

std::string headline(const CompareTable& table, const ErrorTarget& target) {
  if (!(target.value > 0))
    return "No error target is set (the scene's `validation.error_target` or `--error-target`): "
           "each solver's Pareto front of wall time against " +
           target.metric + " is marked in the table and the figure.";
  const std::string within =
      "`" + target.metric + "` ≤ " + g3(target.value) + " (" + target.source + ")";
  if (table.column(target.metric) < 0) return "No run reports `" + target.metric + "`.";
  std::vector<SolverBest> best = best_of_each_solver(table, target);
  const int wall = table.column("wall_time_s"), error = table.column(target.metric);
  std::vector<SolverBest> reaching, missing;
  for (const SolverBest& b : best) (b.fastest >= 0 ? reaching : missing).push_back(b);
  std::sort(reaching.begin(), reaching.end(), [&](const SolverBest& a, const SolverBest& b) {
    return number_at(table.rows[a.fastest], wall) < number_at(table.rows[b.fastest], wall);
  });
  auto lowest_of = [&](const SolverBest& b) {
    return b.lowest < 0 ? b.solver + " has no finished run with it"
                        : b.solver + "'s lowest is " + g3(number_at(table.rows[b.lowest], error)) +
                              " (`" + text_at(table.rows[b.lowest], table.column("name")) + "`)";
  };
  std::string out;
  if (reaching.empty()) {
    out = "No run reaches " + within + ":";
    for (std::size_t k = 0; k < missing.size(); ++k)
      out += (k ? "; " : " ") + lowest_of(missing[k]);
    return out + ".";
  }
  const SolverBest& first = reaching.front();
  if (best.size() == 1)
    return "At " + within + ", the fastest " + first.solver + " run within it is " +
           describe_run(table, first.fastest, target.metric) + ".";
  out = "At " + within + ", " + (reaching.size() == 1 ? "only " : "") + "**" + first.solver +
        "** is " + (reaching.size() == 1 ? "within it" : "the fastest") + ": " +
        describe_run(table, first.fastest, target.metric);
  const double fastest = number_at(table.rows[first.fastest], wall);
  for (std::size_t k = 1; k < reaching.size(); ++k)
    out +=
        std::string("; ") +
        format("%.3g× faster than ", number_at(table.rows[reaching[k].fastest], wall) / fastest) +
        reaching[k].solver + ", whose fastest run within it is " +
        describe_run(table, reaching[k].fastest, target.metric);
  out += ".";
  if (!missing.empty()) {
    out += " Not within it:";
    for (std::size_t k = 0; k < missing.size(); ++k)
      out += (k ? "; " : " ") + lowest_of(missing[k]);
    out += ".";
  }
  return out;
}

namespace {

/// The columns of the short table after solver, n, particles and setting: (table column,
/// heading), those present in the table.
std::vector<std::pair<int, std::string>> short_columns(const CompareTable& table) {
  static const std::vector<std::pair<std::string, std::string>> wanted = {
      {"status", "status"},
      {"wall_time_s", "wall s"},
      {"steps", "steps"},
      {"front_rms_error", "front (a)"},
      {"front_rms_error_shifted", "front, shifted (a)"},
      {"height_rms_error", "height (H)"},
      {"semi_axis_error", "semi-axes (rel.)"},
      {"pressure_rms_error", "pressure (ρ0 g H)"},
      {"residual_max_speed", "residual speed (m/s)"},
      {"reference_position_rms_frames_per_spacing", "vs reference (s)"},
      {"mean_density_error", "mean compression"},
      {"max_density_error", "max compression"},
      {"penetrations", "penetrations"}};
  const bool scene_metrics = table.column("front_rms_error") >= 0 ||
                             table.column("semi_axis_error") >= 0 ||
                             table.column("pressure_rms_error") >= 0;
  std::vector<std::pair<int, std::string>> columns;
  for (const auto& [name, heading] : wanted) {
    if (scene_metrics && name.rfind("reference_", 0) == 0) continue;
    if (table.column(name) >= 0) columns.push_back({table.column(name), heading});
  }
  return columns;
}

}  // namespace

std::string short_table(const CompareTable& table, const std::string& front_metric) {
  const std::vector<bool> front = pareto_front(table, front_metric);
  const std::vector<std::pair<int, std::string>> columns = short_columns(table);
  std::string out = "| solver | n | particles | setting |";
  for (const auto& c : columns) out += " " + c.second + " |";
  out += " Pareto |\n|---|---:|---:|---|";
  for (const auto& c : columns) out += c.second == "status" ? "---|" : "---:|";
  out += "---|\n";
  const int solver = table.column("solver");
  for (const std::string& s : solvers_of(table)) {
    for (std::size_t r = 0; r < table.rows.size(); ++r) {
      const auto& row = table.rows[r];
      if (text_at(row, solver) != s) continue;
      auto cell = [&](const std::string& column) {
        const int c = table.column(column);
        const std::string text = c < 0 ? "" : human_cell(row[c], column);
        return text.empty() ? std::string("—") : text;
      };
      const bool reference = text_at(row, table.column("is_reference")) == "yes";
      out += "| " + s + " | " + cell("particles_across") + " | " + cell("particles") + " | " +
             cell("setting") + (reference ? " (reference)" : "") + " |";
      for (const auto& c : columns) out += " " + cell(table.columns[c.first]) + " |";
      out += front[r] ? " ◆ |\n" : " |\n";
    }
  }
  return out;
}

namespace {

/// The scene, the resolutions and the machine the runs shared.
std::string scene_paragraph(const std::vector<ResolutionLevel>& levels,
                            const CompareOptions& options,
                            const std::vector<CompareResult>& results) {
  const SweepInputs& first = levels.front().inputs;
  std::string md = "Scene `" + options.scene_path + "`";
  if (!options.overrides.empty()) {
    md += " with";
    for (const std::string& o : options.overrides) md += " `--set " + o + "`";
  }
  md += format(": %dD, end time %s s, output every %s s; ", first.dimension,
               g3(first.end_time).c_str(), g3(first.output_interval).c_str());
  for (std::size_t k = 0; k < levels.size(); ++k) {
    const SweepInputs& in = levels[k].inputs;
    md += (k ? "; " : "") +
          format("%s%d particles, spacing s = %s m (%s particles across the validation length)",
                 levels[k].label.empty() ? "" : (levels[k].label + ": ").c_str(), in.particles,
                 g3(in.spacing).c_str(), g3(levels[k].particles_across).c_str());
  }
  md += ".\n";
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
  return md;
}

/// What each resolution's sweep was derived from, and its reference run.
std::string sweep_paragraph(const std::vector<ResolutionLevel>& levels,
                            const std::vector<CompareResult>& results) {
  std::string md;
  for (const ResolutionLevel& level : levels) {
    const SweepInputs& in = level.inputs;
    md += "Sweep" + (level.label.empty() ? std::string() : " at " + level.label) +
          ": the scene's bulk modulus κ = " + g3(in.bulk_modulus) +
          " Pa (c = √(κ/ρ0) = " + g3(in.sound_speed) + " m/s), v_max = " + g3(in.max_speed) +
          " m/s, WCSPH CFL step at the scene's stiffness " + g3(in.wcsph_cfl) +
          " r_s / (c + v_max) = " + g3(in.wcsph_cfl_dt) + " s. ";
    if (const CompareResult* reference = reference_result(results, level.tag))
      md += "Reference: `" + reference->run.name + "` (IP, h = " + g3(reference->run.dt) +
            " s, density tolerance " + g3(reference->run.density_tolerance) + ", status " +
            run_status(reference->summary) + ").";
    md += "\n\n";
  }
  return md;
}

std::string notes_of(const std::vector<CompareResult>& results) {
  std::string notes;
  for (const CompareResult& r : results) {
    const std::string status = run_status(r.summary);
    const std::string message = r.summary.value("message", std::string());
    if (status != "ok" || !message.empty())
      notes += "- `" + r.run.name + "` (" + status_for_people(status) +
               "): " + (message.empty() ? "no message" : message) + "\n";
  }
  return notes.empty() ? notes : "\nRuns that did not finish cleanly:\n\n" + notes;
}

}  // namespace

std::string compare_markdown(const CompareTable& table, const std::vector<ResolutionLevel>& levels,
                             const CompareOptions& options, const Scene& scene,
                             const std::vector<CompareResult>& results) {
  const ErrorTarget target = error_target(scene, options);
  std::string md = "# Work-precision comparison: " + scene.name + "\n\n";
  md += headline(table, target) + "\n\n";
  md += scene_paragraph(levels, options, results);
  md += sweep_paragraph(levels, results);
  md += short_table(table, target.metric);
  md +=
      "\nOne row per run, grouped by solver. n: particles across the scene's validation length "
      "(scenes/refine.hpp); errors in the units of docs/scenes.md (\"Validation metrics\"); "
      "compression is ρ/ρ0 − 1. ◆: on the solver's Pareto front of wall time against `" +
      target.metric +
      "` over all its runs at every resolution (no faster run of it has a lower error). "
      "\"degraded\": the run finished but some Newton step hit the iteration cap; it stays in "
      "the tables, the fronts and the figure (hollow marker).\n\n";
  md += "All columns:\n\n" + markdown_table(table);
  md +=
      "\n**Bold**: the lowest value of an error column among each solver's finished runs (the "
      "reference run left out of the reference columns). `dt` is the fixed step, or a CFL "
      "solver's mean step; `bulk_modulus` is ρ0 c², WCSPH's effective stiffness at an artificial "
      "sound speed. `reference_position_rms` is the RMS particle-position difference to the "
      "reference run of the same resolution at the end time (m, and per particle spacing), "
      "`reference_position_rms_frames` the same over every output frame after t = 0 "
      "(`reference_frames` of them). The scene metrics are those of docs/scenes.md. Every "
      "column is described in docs/results.md.\n\n";
  md += "![Work-precision diagram: error against wall time](compare.png)\n";
  return md + notes_of(results);
}

}  // namespace ipsph
