#include "app/output.hpp"

#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <system_error>

namespace ipsph {

namespace fs = std::filesystem;

void write_file_atomic(const fs::path& path, const std::string& contents) {
  auto fail = [&](const std::string& what) {
    throw std::runtime_error("cannot write '" + path.string() + "': " + what);
  };
  if (path.empty() || !path.has_filename()) fail("not a file path");
  std::error_code ec;
  const fs::path folder = path.parent_path();
  if (!folder.empty()) {
    fs::create_directories(folder, ec);
    if (ec) fail("cannot create the folder '" + folder.string() + "': " + ec.message());
  }
  // The temp file is in the same folder (so the rename does not cross file systems) and
  // named by the process id (so two processes writing one path do not share it). No fsync:
  // the rename protects against a crash or Ctrl-C of the process, which is what we need.
  fs::path temp = path;
  temp += ".tmp." + std::to_string(::getpid());
  auto fail_removing_temp = [&](const std::string& what) {
    std::error_code ignored;
    fs::remove(temp, ignored);
    fail(what);
  };
  {
    errno = 0;
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    if (!out) {
      fail("cannot open the temp file '" + temp.string() + "'" +
           (errno != 0 ? std::string(": ") + std::strerror(errno) : std::string()));
    }
    out.write(contents.data(), static_cast<std::streamsize>(contents.size()));
    out.flush();
    const bool written = static_cast<bool>(out);
    const int write_errno = errno;
    out.close();
    if (!written || out.fail()) {
      fail_removing_temp(
          "error writing the temp file '" + temp.string() + "'" +
          (write_errno != 0 ? std::string(": ") + std::strerror(write_errno) : std::string()));
    }
  }
  fs::rename(temp, path, ec);
  if (ec) fail_removing_temp("cannot rename '" + temp.string() + "' onto it: " + ec.message());
}

void write_json_atomic(const fs::path& path, const nlohmann::json& value) {
  write_file_atomic(path, value.dump(2) + "\n");
}

nlohmann::json finite_or_null(double value) {
  if (std::isfinite(value)) return value;
  return nullptr;
}

std::string base64_encode(const unsigned char* data, std::size_t size) {
  static constexpr char alphabet[] =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((size + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 3 <= size; i += 3) {
    const uint32_t triple = (uint32_t{data[i]} << 16) | (uint32_t{data[i + 1]} << 8) | data[i + 2];
    out += alphabet[(triple >> 18) & 63];
    out += alphabet[(triple >> 12) & 63];
    out += alphabet[(triple >> 6) & 63];
    out += alphabet[triple & 63];
  }
  const std::size_t rest = size - i;
  if (rest > 0) {
    uint32_t triple = uint32_t{data[i]} << 16;
    if (rest == 2) triple |= uint32_t{data[i + 1]} << 8;
    out += alphabet[(triple >> 18) & 63];
    out += alphabet[(triple >> 12) & 63];
    out += rest == 2 ? alphabet[(triple >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::string format_csv_number(double value) {
  if (std::isnan(value)) return "nan";
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  char buffer[64];
  std::to_chars_result result;
  // Integral values (step counts, iteration counts) without exponent: 1000000, not 1e+06.
  if (value == std::floor(value) && std::fabs(value) < 1e17) {
    result = std::to_chars(buffer, buffer + sizeof buffer, value, std::chars_format::fixed);
  } else {
    result = std::to_chars(buffer, buffer + sizeof buffer, value);  // shortest round trip
  }
  return std::string(buffer, result.ptr);
}

namespace {

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__
constexpr const char* host_byte_order = "BigEndian";
#else
constexpr const char* host_byte_order = "LittleEndian";
#endif

/// VTK inline binary: base64 of [UInt32 byte count][raw data in host byte order], one stream.
template <class T>
std::string vtk_binary(const std::vector<T>& values) {
  const std::size_t bytes = values.size() * sizeof(T);
  if (bytes > std::numeric_limits<uint32_t>::max())
    throw std::invalid_argument("vtu_document: array too large for a UInt32 header");
  const uint32_t header = static_cast<uint32_t>(bytes);
  std::vector<unsigned char> raw(sizeof header + bytes);
  std::memcpy(raw.data(), &header, sizeof header);
  if (bytes > 0) std::memcpy(raw.data() + sizeof header, values.data(), bytes);
  return base64_encode(raw.data(), raw.size());
}

template <class T>
void append_data_array(std::string& xml, const char* type, const char* name, int components,
                       const std::vector<T>& values) {
  xml += "        <DataArray type=\"";
  xml += type;
  xml += "\" Name=\"";
  xml += name;
  xml += "\"";
  if (components > 1) xml += " NumberOfComponents=\"" + std::to_string(components) + "\"";
  xml += " format=\"binary\">";
  xml += vtk_binary(values);
  xml += "</DataArray>\n";
}

/// Dim by N points as N 3-component tuples (z = 0 in 2D).
template <int Dim>
std::vector<double> three_components(const Points<Dim>& points) {
  const Eigen::Index n = points.cols();
  std::vector<double> out(3 * static_cast<std::size_t>(n), 0.0);
  for (Eigen::Index i = 0; i < n; ++i)
    for (int d = 0; d < Dim; ++d) out[3 * i + d] = points(d, i);
  return out;
}

}  // namespace

template <int Dim>
std::string vtu_document(const Points<Dim>& position, const Points<Dim>& velocity,
                         const std::vector<int>& id, const std::vector<double>& density,
                         const std::vector<double>& pressure, double time) {
  const std::size_t n = static_cast<std::size_t>(position.cols());
  if (static_cast<std::size_t>(velocity.cols()) != n || id.size() != n || density.size() != n ||
      pressure.size() != n) {
    throw std::invalid_argument(
        "vtu_document: position, velocity, id, density and pressure must have one entry per "
        "particle (" +
        std::to_string(n) + " positions, " + std::to_string(velocity.cols()) + " velocities, " +
        std::to_string(id.size()) + " ids, " + std::to_string(density.size()) + " densities, " +
        std::to_string(pressure.size()) + " pressures)");
  }
  if (n > static_cast<std::size_t>(std::numeric_limits<int32_t>::max()))
    throw std::invalid_argument("vtu_document: too many particles for Int32 connectivity");
  std::vector<int32_t> connectivity(n), offsets(n), ids(n);
  for (std::size_t i = 0; i < n; ++i) {
    connectivity[i] = static_cast<int32_t>(i);
    offsets[i] = static_cast<int32_t>(i + 1);
    ids[i] = static_cast<int32_t>(id[i]);
  }
  const std::vector<uint8_t> types(n, 1);  // VTK_VERTEX
  const std::string count = std::to_string(n);

  std::string xml;
  xml.reserve(200 + n * 100);
  xml += "<?xml version=\"1.0\"?>\n";
  xml += "<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"";
  xml += host_byte_order;
  xml += "\" header_type=\"UInt32\">\n";
  xml += "  <UnstructuredGrid>\n";
  xml += "    <FieldData>\n";
  xml +=
      "      <DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" "
      "format=\"ascii\">" +
      format_csv_number(time) + "</DataArray>\n";
  xml += "    </FieldData>\n";
  xml += "    <Piece NumberOfPoints=\"" + count + "\" NumberOfCells=\"" + count + "\">\n";
  xml += "      <PointData Scalars=\"density\" Vectors=\"velocity\">\n";
  append_data_array(xml, "Float64", "velocity", 3, three_components<Dim>(velocity));
  append_data_array(xml, "Float64", "density", 1, density);
  append_data_array(xml, "Float64", "pressure", 1, pressure);
  append_data_array(xml, "Int32", "id", 1, ids);
  xml += "      </PointData>\n";
  xml += "      <Points>\n";
  append_data_array(xml, "Float64", "Points", 3, three_components<Dim>(position));
  xml += "      </Points>\n";
  xml += "      <Cells>\n";
  append_data_array(xml, "Int32", "connectivity", 1, connectivity);
  append_data_array(xml, "Int32", "offsets", 1, offsets);
  append_data_array(xml, "UInt8", "types", 1, types);
  xml += "      </Cells>\n";
  xml += "    </Piece>\n";
  xml += "  </UnstructuredGrid>\n";
  xml += "</VTKFile>\n";
  return xml;
}

namespace {

std::string xml_attribute_escape(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

}  // namespace

std::string pvd_document(const std::vector<FrameSeries::Frame>& frames) {
  std::string xml = "<?xml version=\"1.0\"?>\n";
  xml += "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"";
  xml += host_byte_order;
  xml += "\">\n  <Collection>\n";
  for (const FrameSeries::Frame& frame : frames) {
    xml += "    <DataSet timestep=\"" + format_csv_number(frame.time) +
           "\" group=\"\" part=\"0\" file=\"" + xml_attribute_escape(frame.file) + "\"/>\n";
  }
  xml += "  </Collection>\n</VTKFile>\n";
  return xml;
}

FrameSeries::FrameSeries(fs::path folder) : folder_(std::move(folder)) {
  std::error_code ec;
  fs::create_directories(folder_ / "frames", ec);
  if (ec) {
    throw std::runtime_error("cannot create the output folder '" + (folder_ / "frames").string() +
                             "': " + ec.message());
  }
}

template <int Dim>
fs::path FrameSeries::write_frame(double time, const Points<Dim>& position,
                                  const Points<Dim>& velocity, const std::vector<int>& id,
                                  const std::vector<double>& density,
                                  const std::vector<double>& pressure) {
  char name[64];
  std::snprintf(name, sizeof name, "frame_%06d.vtu", frame_count());
  const std::string relative = std::string("frames/") + name;
  const fs::path file = folder_ / "frames" / name;
  write_file_atomic(file, vtu_document<Dim>(position, velocity, id, density, pressure, time));
  frames_.push_back({time, relative});
  write_pvd();
  return file;
}

void FrameSeries::write_pvd() const { write_file_atomic(pvd_path(), pvd_document(frames_)); }

StepsCsv::StepsCsv(fs::path folder, std::vector<std::string> columns)
    : folder_(std::move(folder)), columns_(std::move(columns)) {
  if (columns_.empty()) throw std::invalid_argument("StepsCsv: no columns");
  for (std::size_t c = 0; c < columns_.size(); ++c) {
    if (columns_[c].find_first_of(",\"\r\n") != std::string::npos)
      throw std::invalid_argument("StepsCsv: column name '" + columns_[c] +
                                  "' contains a comma, a quote or a line break");
    if (c > 0) text_ += ',';
    text_ += columns_[c];
  }
  text_ += '\n';
}

void StepsCsv::add_row(const std::vector<double>& values) {
  if (values.size() != columns_.size()) {
    throw std::invalid_argument("StepsCsv: a row has " + std::to_string(values.size()) +
                                " values for " + std::to_string(columns_.size()) + " columns");
  }
  for (std::size_t c = 0; c < values.size(); ++c) {
    if (c > 0) text_ += ',';
    text_ += format_csv_number(values[c]);
  }
  text_ += '\n';
  ++rows_;
}

void StepsCsv::flush() const { write_file_atomic(path(), text_); }

template std::string vtu_document<2>(const Points<2>&, const Points<2>&, const std::vector<int>&,
                                     const std::vector<double>&, const std::vector<double>&,
                                     double);
template std::string vtu_document<3>(const Points<3>&, const Points<3>&, const std::vector<int>&,
                                     const std::vector<double>&, const std::vector<double>&,
                                     double);
template fs::path FrameSeries::write_frame<2>(double, const Points<2>&, const Points<2>&,
                                              const std::vector<int>&, const std::vector<double>&,
                                              const std::vector<double>&);
template fs::path FrameSeries::write_frame<3>(double, const Points<3>&, const Points<3>&,
                                              const std::vector<int>&, const std::vector<double>&,
                                              const std::vector<double>&);

}  // namespace ipsph
