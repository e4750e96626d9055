#pragma once
// Run output (docs/design.md §5): steps.csv, summary.json and the atomic file writing every
// output file goes through (the ParaView frames are in app/vtu.hpp). Every file is written
// atomically (temp file + rename), so a crash or Ctrl-C leaves either the previous complete
// file or the new complete file.

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace ipsph {

/// Writes `contents` to `path.tmp.<pid>` in the folder of `path` (created if missing),
/// flushes and closes it, then renames it onto `path` (atomic on POSIX within one file
/// system). Throws std::runtime_error naming the path on any failure; the temp file is
/// removed then.
void write_file_atomic(const std::filesystem::path& path, const std::string& contents);

/// Writes `value` pretty-printed with 2-space indentation (and a final newline) atomically.
void write_json_atomic(const std::filesystem::path& path, const nlohmann::json& value);

/// `value` as a JSON number, or null when it is NaN or infinite (JSON has no such numbers).
nlohmann::json finite_or_null(double value);

/// steps.csv in an output folder: one header line of column names, then one line per
/// add_row. Rows are buffered (formatted once) and flush() rewrites the whole file
/// atomically, so a crash leaves a complete, valid file with the rows of the last flush.
/// Values are written at full precision (shortest text that reads back to the same double);
/// integral values are written without exponent; NaN and infinities as nan, inf, -inf.
class StepsCsv {
 public:
  /// Throws std::invalid_argument if there are no columns or a name contains ',', '"' or
  /// a line break.
  StepsCsv(std::filesystem::path folder, std::vector<std::string> columns);

  /// Appends a row; throws std::invalid_argument unless it has one value per column.
  void add_row(const std::vector<double>& values);
  /// Rewrites steps.csv with the header and every row so far.
  void flush() const;

  /// The header and rows as flush() writes them, and their restoration (a checkpoint holds
  /// them; restore throws std::invalid_argument unless `text` starts with this header).
  const std::string& text() const { return text_; }
  void restore(const std::string& text, int rows);

  const std::vector<std::string>& columns() const { return columns_; }
  int row_count() const { return rows_; }
  std::filesystem::path path() const { return folder_ / "steps.csv"; }

 private:
  std::filesystem::path folder_;
  std::vector<std::string> columns_;
  std::string text_;  // header and formatted rows
  int rows_ = 0;
};

/// `value` as CSV text, as StepsCsv writes it.
std::string format_csv_number(double value);

}  // namespace ipsph
