#pragma once
// Run output (DESIGN §5): frames readable by ParaView (.vtu per frame plus a .pvd series),
// steps.csv and summary.json. Every file is written atomically (temp file + rename), so a
// crash or Ctrl-C leaves either the previous complete file or the new complete file.

#include <cstddef>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sph/types.hpp"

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

/// Standard base64 (RFC 4648, with '=' padding) of `size` bytes.
std::string base64_encode(const unsigned char* data, std::size_t size);

/// A VTK XML UnstructuredGrid document (.vtu) of N particles as VTK_VERTEX cells.
/// position, velocity: Dim by N (written as 3 components, z = 0 in 2D); id, density,
/// pressure: N values each. Arrays use VTK's inline binary format (header_type UInt32: each
/// array is base64 of [UInt32 byte count][little-endian data]); `time` is written as the
/// FieldData array "TimeValue". Throws std::invalid_argument if the array sizes differ.
template <int Dim>
std::string vtu_document(const Points<Dim>& position, const Points<Dim>& velocity,
                         const std::vector<int>& id, const std::vector<double>& density,
                         const std::vector<double>& pressure, double time);

/// A frame series in an output folder: frames/frame_%06d.vtu plus particles.pvd, a VTK
/// Collection listing every frame so far (rewritten after each frame, atomically).
class FrameSeries {
 public:
  struct Frame {
    double time;
    std::string file;  // relative to the output folder, e.g. "frames/frame_000003.vtu"
  };

  /// Creates `folder` and `folder`/frames if missing.
  explicit FrameSeries(std::filesystem::path folder);

  /// Writes the next frame (see vtu_document for the arrays), then rewrites particles.pvd.
  /// Returns the path of the frame written.
  template <int Dim>
  std::filesystem::path write_frame(double time, const Points<Dim>& position,
                                    const Points<Dim>& velocity, const std::vector<int>& id,
                                    const std::vector<double>& density,
                                    const std::vector<double>& pressure);

  /// Replaces the list of frames written so far (used when resuming from a checkpoint, so
  /// that the series goes on numbering and listing from there). Does not write anything.
  void restore(std::vector<Frame> frames) { frames_ = std::move(frames); }

  const std::vector<Frame>& frames() const { return frames_; }
  int frame_count() const { return static_cast<int>(frames_.size()); }
  std::filesystem::path pvd_path() const { return folder_ / "particles.pvd"; }

 private:
  void write_pvd() const;

  std::filesystem::path folder_;
  std::vector<Frame> frames_;
};

/// Document text of a VTK Collection (.pvd) listing `frames` (DataSet timestep= file=).
std::string pvd_document(const std::vector<FrameSeries::Frame>& frames);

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
