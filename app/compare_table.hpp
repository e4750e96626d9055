#pragma once
// The tables of an `ipsph compare` sweep: one row per run, written as compare.csv, compare.md
// and the final text table (the columns are described in docs/results.md).

#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "app/compare_plan.hpp"

namespace ipsph {

/// The error of a run against the reference run.
struct ReferenceError {
  double end = std::numeric_limits<double>::quiet_NaN();     // position RMS at end_time, m
  double frames = std::numeric_limits<double>::quiet_NaN();  // over all frames with t > 0, m
  int frames_used = 0;
};

/// A finished run: the plan, its summary.json (empty object if the run threw before writing
/// one; then status "failed" with the exception's message is set in it) and its reference
/// error.
struct CompareResult {
  PlannedRun run;
  nlohmann::json summary = nlohmann::json::object();
  ReferenceError reference;
};

/// The status of a run from its summary: "ok" (also for "degraded"), "over_budget" or
/// "failed" (also when the summary has none).
std::string run_status(const nlohmann::json& summary);

/// A status as people read it: "over budget" for "over_budget".
std::string status_for_people(const std::string& status);

/// The reference run among the results (the last one marked), or nullptr.
const CompareResult* reference_result(const std::vector<CompareResult>& results);

/// A table cell: text, or a number (NaN printed as nan), or empty.
struct CompareCell {
  enum Kind { empty, text, number } kind = empty;
  std::string value;
  double number_value = 0;
  static CompareCell of_text(std::string s) { return {text, std::move(s), 0}; }
  static CompareCell of_number(double x) { return {number, {}, x}; }
};

/// One row per run; columns as docs/results.md lists them (fixed ones, every scene metric
/// found in any summary, the reference errors, message).
struct CompareTable {
  std::vector<std::string> columns;
  std::vector<std::vector<CompareCell>> rows;
  int column(const std::string& name) const;  // index, or -1
};

CompareTable make_compare_table(const std::vector<CompareResult>& results, double spacing);

/// Whether lower is better in this column (errors, compression): the columns where the best
/// run of each solver is marked.
bool is_error_column(const std::string& name);

/// For each cell, whether it is the best (lowest finite) value of an error column among the
/// status-"ok" rows of its solver (the reference row excluded from the reference_* columns).
std::vector<std::vector<bool>> best_cells(const CompareTable& table);

/// compare.csv: a header line, then one line per run; numbers at full precision, text quoted
/// when it holds a comma, a quote or a line break.
std::string compare_csv(const CompareTable& table);

/// The table in Markdown (numbers to 3 significant digits, the best of each solver in bold,
/// the message column left out).
std::string markdown_table(const CompareTable& table);

/// compare.md: a header describing the scene and the sweep, the table, the legend, the figure
/// and the messages of the runs that did not finish.
std::string compare_markdown(const CompareTable& table, const SweepInputs& inputs,
                             const CompareOptions& options, const std::string& scene_name,
                             const std::vector<CompareResult>& results);

/// The final table on stdout: name, status, step, wall time, steps, Newton iterations and the
/// error columns, aligned as plain text.
std::string text_table(const CompareTable& table);

}  // namespace ipsph
