#pragma once
// Particle frames as VTK XML files (docs/design.md §5): a .vtu document per frame and a .pvd
// collection listing them, readable by ParaView, and the reader `ipsph compare` measures runs
// with. Arrays use VTK's inline binary format: base64 of [byte-count header][data in the
// host byte order]. Files are written atomically (write_file_atomic).

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "sph/types.hpp"

namespace ipsph {

/// Standard base64 (RFC 4648, with '=' padding) of `size` bytes.
std::string base64_encode(const unsigned char* data, std::size_t size);

/// Decodes standard base64 (RFC 4648, '=' padding, whitespace ignored). Throws
/// std::runtime_error on a character outside the alphabet.
std::vector<unsigned char> base64_decode(const std::string& text);

// --- writing -------------------------------------------------------------------------------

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

// --- reading -------------------------------------------------------------------------------

/// The opening tag starting at `at` in `document`, without its closing '>' (e.g.
/// `<Piece NumberOfPoints="7" NumberOfCells="7"`).
std::string xml_tag_at(const std::string& document, std::size_t at);

/// The value of attribute `name` in the tag text `tag` (empty if absent).
std::string xml_attribute(const std::string& tag, const std::string& name);

/// A DataArray element of a VTK XML document: its opening tag and its text content.
struct VtuDataArray {
  std::string tag;
  std::string content;
};

/// The first DataArray whose Name is `name`, if any.
std::optional<VtuDataArray> find_data_array(const std::string& document, const std::string& name);

/// One output frame read back from a .vtu file: positions (3 per particle, z = 0 in 2D) and
/// the persistent particle ids.
struct ParticleFrame {
  double time = 0;
  std::vector<int> id;
  std::vector<double> position;  // 3 * N
  int size() const { return static_cast<int>(id.size()); }
};

/// Parses a .vtu document as vtu_document writes it (inline binary arrays, UInt32 or UInt64
/// header): the "Points" and "id" arrays and the "TimeValue" field. Throws
/// std::runtime_error naming `what` (the file) if an array is missing or malformed.
ParticleFrame parse_vtu_frame(const std::string& document, const std::string& what = "vtu");
ParticleFrame read_vtu_frame(const std::filesystem::path& file);

/// Every frame of a run folder, in time order, as listed by its particles.pvd. Empty if the
/// folder has no particles.pvd.
std::vector<ParticleFrame> read_frame_series(const std::filesystem::path& run_folder);

}  // namespace ipsph
