#include "app/vtu.hpp"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <system_error>

#include "app/output.hpp"

namespace ipsph {

namespace fs = std::filesystem;

namespace {

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__
constexpr const char* host_byte_order = "BigEndian";
#else
constexpr const char* host_byte_order = "LittleEndian";
#endif

}  // namespace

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

// --- writing -------------------------------------------------------------------------------

namespace {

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

// --- reading -------------------------------------------------------------------------------

std::string xml_tag_at(const std::string& document, std::size_t at) {
  return document.substr(at, document.find('>', at) - at);
}

std::string xml_attribute(const std::string& tag, const std::string& name) {
  const std::string key = " " + name + "=\"";
  const auto at = tag.find(key);
  if (at == std::string::npos) return {};
  const auto start = at + key.size();
  const auto end = tag.find('"', start);
  return end == std::string::npos ? std::string() : tag.substr(start, end - start);
}

std::optional<VtuDataArray> find_data_array(const std::string& document, const std::string& name) {
  std::size_t pos = 0;
  while ((pos = document.find("<DataArray", pos)) != std::string::npos) {
    const auto close = document.find('>', pos);
    if (close == std::string::npos) return std::nullopt;
    std::string tag = document.substr(pos, close - pos);
    if (xml_attribute(tag, "Name") == name) {
      const auto end = document.find("</DataArray>", close);
      if (end == std::string::npos) return std::nullopt;
      return VtuDataArray{std::move(tag), document.substr(close + 1, end - close - 1)};
    }
    pos = close;
  }
  return std::nullopt;
}

namespace {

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

/// The size of the binary arrays' byte-count header (UInt32 unless the file says UInt64), after
/// checking that the file is VTK XML in this machine's byte order.
int header_bytes_of(const std::string& doc, const std::string& what) {
  const auto file_tag_at = doc.find("<VTKFile");
  if (file_tag_at == std::string::npos) throw std::runtime_error(what + ": not a VTK XML file");
  const std::string file_tag = xml_tag_at(doc, file_tag_at);
  const std::string order = xml_attribute(file_tag, "byte_order");
  if (!order.empty() && order != host_byte_order)
    throw std::runtime_error(what + ": byte order " + order + " differs from this machine's");
  return xml_attribute(file_tag, "header_type") == "UInt64" ? 8 : 4;
}

}  // namespace

ParticleFrame parse_vtu_frame(const std::string& doc, const std::string& what) {
  const int header_bytes = header_bytes_of(doc, what);
  ParticleFrame frame;
  if (const auto time = find_data_array(doc, "TimeValue")) {
    try {
      frame.time = std::stod(time->content);
    } catch (const std::exception&) {
      throw std::runtime_error(what + ": malformed TimeValue '" + time->content + "'");
    }
  }
  const auto points_array = find_data_array(doc, "Points");
  if (!points_array) throw std::runtime_error(what + ": no Points array");
  const std::string& points_tag = points_array->tag;
  if (xml_attribute(points_tag, "type") != "Float64" ||
      xml_attribute(points_tag, "format") != "binary" ||
      xml_attribute(points_tag, "NumberOfComponents") != "3")
    throw std::runtime_error(what + ": Points must be binary Float64 with 3 components");
  const std::vector<unsigned char> points =
      binary_payload(points_array->content, header_bytes, what + " Points");
  if (points.size() % (3 * sizeof(double)) != 0)
    throw std::runtime_error(what + ": malformed Points");
  frame.position.resize(points.size() / sizeof(double));
  if (!points.empty()) std::memcpy(frame.position.data(), points.data(), points.size());

  const auto id_array = find_data_array(doc, "id");
  if (!id_array) throw std::runtime_error(what + ": no id array");
  if (xml_attribute(id_array->tag, "type") != "Int32" ||
      xml_attribute(id_array->tag, "format") != "binary")
    throw std::runtime_error(what + ": id must be binary Int32");
  const std::vector<unsigned char> ids =
      binary_payload(id_array->content, header_bytes, what + " id");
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
    const std::string tag = xml_tag_at(doc, pos);
    pos = doc.find('>', pos);
    const std::string file = xml_attribute(tag, "file");
    if (file.empty()) throw std::runtime_error(pvd.string() + ": a DataSet without a file");
    ParticleFrame frame = read_vtu_frame(run_folder / file);
    const std::string timestep = xml_attribute(tag, "timestep");
    if (!timestep.empty()) frame.time = std::stod(timestep);
    frames.push_back(std::move(frame));
  }
  std::stable_sort(frames.begin(), frames.end(),
                   [](const ParticleFrame& a, const ParticleFrame& b) { return a.time < b.time; });
  return frames;
}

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
