// Tests of app/output and app/vtu: atomic writes, the .vtu/.pvd frame series and steps.csv.

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "app/output.hpp"
#include "app/vtu.hpp"
#include "tests/test_support.hpp"

namespace ipsph {
namespace {

namespace fs = std::filesystem;

using testing_support::read_text;
using testing_support::TempFolder;

std::vector<std::string> file_names(const fs::path& folder) {
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(folder))
    names.push_back(entry.path().filename().string());
  return names;
}

bool any_temp_file(const fs::path& folder) {
  for (const auto& entry : fs::recursive_directory_iterator(folder))
    if (entry.path().filename().string().find(".tmp.") != std::string::npos) return true;
  return false;
}

/// The text of `attribute="..."` in the element starting at `from`.
std::string attribute(const std::string& xml, std::size_t from, const std::string& name) {
  return xml_attribute(xml_tag_at(xml, from), name);
}

/// The decoded payload of the DataArray named `name`: checks the UInt32 byte-count header
/// and returns the data bytes after it.
std::vector<unsigned char> data_array_payload(const std::string& xml, const std::string& name) {
  const std::optional<VtuDataArray> array = find_data_array(xml, name);
  if (!array) {
    ADD_FAILURE() << "no DataArray " << name;
    return {};
  }
  EXPECT_EQ(xml_attribute(array->tag, "format"), "binary");
  const std::vector<unsigned char> raw = base64_decode(array->content);
  if (raw.size() < 4) {
    ADD_FAILURE() << "DataArray " << name << " has no UInt32 header";
    return {};
  }
  uint32_t header = 0;
  std::memcpy(&header, raw.data(), 4);
  EXPECT_EQ(header, raw.size() - 4) << name;
  return std::vector<unsigned char>(raw.begin() + 4, raw.end());
}

template <class T>
std::vector<T> as_values(const std::vector<unsigned char>& bytes) {
  EXPECT_EQ(bytes.size() % sizeof(T), 0u);
  std::vector<T> values(bytes.size() / sizeof(T));
  if (!values.empty()) std::memcpy(values.data(), bytes.data(), values.size() * sizeof(T));
  return values;
}

int count_of(const std::string& text, const std::string& what) {
  int count = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1))
    ++count;
  return count;
}

TEST(OutputAtomic, WritesReplacesAndLeavesNoTempFile) {
  TempFolder folder;
  const fs::path file = folder.path() / "nested" / "deeper" / "result.txt";
  write_file_atomic(file, "first contents\n");
  EXPECT_EQ(read_text(file), "first contents\n");
  write_file_atomic(file, "second");
  EXPECT_EQ(read_text(file), "second");
  EXPECT_EQ(file_names(file.parent_path()), std::vector<std::string>{"result.txt"});
  EXPECT_FALSE(any_temp_file(folder.path()));
}

TEST(OutputAtomic, FailureNamesThePathAndLeavesNoTempFile) {
  TempFolder folder;
  write_file_atomic(folder.path() / "a_file", "x");
  const fs::path impossible = folder.path() / "a_file" / "child.txt";  // parent is a file
  try {
    write_file_atomic(impossible, "y");
    FAIL() << "expected std::runtime_error";
  } catch (const std::runtime_error& error) {
    EXPECT_NE(std::string(error.what()).find(impossible.string()), std::string::npos)
        << error.what();
  }
  // Renaming onto a folder fails after the temp file is written: it must be removed.
  fs::create_directories(folder.path() / "a_folder" / "inside");
  EXPECT_THROW(write_file_atomic(folder.path() / "a_folder", "z"), std::runtime_error);
  EXPECT_FALSE(any_temp_file(folder.path()));
}

TEST(OutputJson, PrettyPrintedAndNonFiniteAsNull) {
  TempFolder folder;
  nlohmann::json summary;
  summary["status"] = "ok";
  summary["error"] = finite_or_null(std::numeric_limits<double>::quiet_NaN());
  summary["rate"] = finite_or_null(-std::numeric_limits<double>::infinity());
  summary["value"] = finite_or_null(0.25);
  const fs::path file = folder.path() / "summary.json";
  write_json_atomic(file, summary);
  const std::string text = read_text(file);
  EXPECT_NE(text.find("\n  \"status\": \"ok\""), std::string::npos) << text;
  const nlohmann::json back = nlohmann::json::parse(text);
  EXPECT_TRUE(back["error"].is_null());
  EXPECT_TRUE(back["rate"].is_null());
  EXPECT_EQ(back["value"].get<double>(), 0.25);
}

TEST(OutputBase64, Rfc4648Vectors) {
  // RFC 4648 section 10, each way: the decoder is checked on its own, not only against the
  // encoder.
  const std::vector<std::pair<std::string, std::string>> vectors = {{"", ""},
                                                                    {"f", "Zg=="},
                                                                    {"fo", "Zm8="},
                                                                    {"foo", "Zm9v"},
                                                                    {"foob", "Zm9vYg=="},
                                                                    {"fooba", "Zm9vYmE="},
                                                                    {"foobar", "Zm9vYmFy"}};
  for (const auto& [plain, encoded] : vectors) {
    EXPECT_EQ(base64_encode(reinterpret_cast<const unsigned char*>(plain.data()), plain.size()),
              encoded);
    const std::vector<unsigned char> decoded = base64_decode(encoded);
    EXPECT_EQ(std::string(decoded.begin(), decoded.end()), plain) << encoded;
  }
  const unsigned char high[] = {0xfb, 0xff, 0xfe};
  EXPECT_EQ(base64_encode(high, 3), "+//+");
  EXPECT_EQ(base64_decode("+//+"), std::vector<unsigned char>(high, high + 3));
  const std::vector<unsigned char> wrapped = base64_decode("Zm9v\nYmFy");  // whitespace ignored
  EXPECT_EQ(std::string(wrapped.begin(), wrapped.end()), "foobar");
}

template <int Dim>
void check_vtu_round_trip() {
  const int n = 7;
  Points<Dim> x(Dim, n), v(Dim, n);
  std::vector<int> id(n);
  std::vector<double> density(n), pressure(n);
  for (int i = 0; i < n; ++i) {
    for (int d = 0; d < Dim; ++d) {
      x(d, i) = 0.1 * i + d + 1.0 / 3.0;
      v(d, i) = -2.5 * i + 0.01 * d;
    }
    id[i] = 100 + 3 * i;
    density[i] = 1000 + i / 7.0;
    pressure[i] = 12345.678 * i;
  }
  const double time = 0.123456789012345;
  const std::string xml = vtu_document<Dim>(x, v, id, density, pressure, time);

  EXPECT_EQ(xml.rfind("<?xml", 0), 0u);
  EXPECT_NE(xml.find("<VTKFile type=\"UnstructuredGrid\""), std::string::npos);
  EXPECT_NE(xml.find("header_type=\"UInt32\""), std::string::npos);
  EXPECT_NE(xml.find("byte_order=\"LittleEndian\""), std::string::npos);
  EXPECT_NE(xml.find("</VTKFile>"), std::string::npos);
  EXPECT_EQ(count_of(xml, "<DataArray "), count_of(xml, "</DataArray>"));
  const std::size_t piece = xml.find("<Piece ");
  ASSERT_NE(piece, std::string::npos);
  EXPECT_EQ(attribute(xml, piece, "NumberOfPoints"), std::to_string(n));
  EXPECT_EQ(attribute(xml, piece, "NumberOfCells"), std::to_string(n));

  const std::vector<double> points = as_values<double>(data_array_payload(xml, "Points"));
  ASSERT_EQ(points.size(), 3u * n);
  const std::vector<double> velocity = as_values<double>(data_array_payload(xml, "velocity"));
  ASSERT_EQ(velocity.size(), 3u * n);
  for (int i = 0; i < n; ++i) {
    for (int d = 0; d < 3; ++d) {
      EXPECT_EQ(points[3 * i + d], d < Dim ? x(d, i) : 0.0);
      EXPECT_EQ(velocity[3 * i + d], d < Dim ? v(d, i) : 0.0);
    }
  }
  EXPECT_EQ(as_values<double>(data_array_payload(xml, "density")), density);
  EXPECT_EQ(as_values<double>(data_array_payload(xml, "pressure")), pressure);
  const std::vector<int32_t> ids = as_values<int32_t>(data_array_payload(xml, "id"));
  EXPECT_EQ(std::vector<int>(ids.begin(), ids.end()), id);
  const std::vector<int32_t> connectivity =
      as_values<int32_t>(data_array_payload(xml, "connectivity"));
  const std::vector<int32_t> offsets = as_values<int32_t>(data_array_payload(xml, "offsets"));
  const std::vector<uint8_t> types = as_values<uint8_t>(data_array_payload(xml, "types"));
  ASSERT_EQ(connectivity.size(), static_cast<std::size_t>(n));
  ASSERT_EQ(offsets.size(), static_cast<std::size_t>(n));
  ASSERT_EQ(types.size(), static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    EXPECT_EQ(connectivity[i], i);
    EXPECT_EQ(offsets[i], i + 1);
    EXPECT_EQ(types[i], 1);  // VTK_VERTEX
  }

  const std::size_t time_array = xml.find("Name=\"TimeValue\"");
  ASSERT_NE(time_array, std::string::npos);
  EXPECT_LT(time_array, piece);  // FieldData of the grid, before the piece
  const std::size_t begin = xml.find('>', time_array) + 1;
  EXPECT_EQ(std::strtod(xml.substr(begin, xml.find('<', begin) - begin).c_str(), nullptr), time);
}

TEST(OutputVtu, RoundTrip2D) { check_vtu_round_trip<2>(); }
TEST(OutputVtu, RoundTrip3D) { check_vtu_round_trip<3>(); }

TEST(OutputVtu, EmptyAndMismatchedArrays) {
  const std::string empty = vtu_document<2>(Points<2>(2, 0), Points<2>(2, 0), {}, {}, {}, 0.0);
  EXPECT_EQ(attribute(empty, empty.find("<Piece "), "NumberOfPoints"), "0");
  EXPECT_TRUE(data_array_payload(empty, "Points").empty());
  EXPECT_THROW(
      vtu_document<2>(Points<2>::Zero(2, 2), Points<2>::Zero(2, 2), {1}, {1, 2}, {1, 2}, 0.0),
      std::invalid_argument);
}

TEST(OutputFrameSeries, PvdListsEveryFrame) {
  TempFolder folder;
  FrameSeries series(folder.path() / "run");
  Points<2> x = Points<2>::Random(2, 4), v = Points<2>::Zero(2, 4);
  const std::vector<int> id{0, 1, 2, 3};
  const std::vector<double> density(4, 1000.0), pressure(4, 0.0);
  const std::vector<double> times{0.0, 0.05, 0.1};
  for (double t : times) series.write_frame<2>(t, x, v, id, density, pressure);

  EXPECT_EQ(series.frame_count(), 3);
  for (int k = 0; k < 3; ++k) {
    char name[64];
    std::snprintf(name, sizeof name, "frames/frame_%06d.vtu", k);
    EXPECT_TRUE(fs::is_regular_file(folder.path() / "run" / name)) << name;
    EXPECT_EQ(series.frames()[k].file, name);
  }
  const std::string pvd = read_text(series.pvd_path());
  EXPECT_NE(pvd.find("<VTKFile type=\"Collection\""), std::string::npos);
  EXPECT_EQ(count_of(pvd, "<DataSet "), 3);
  std::size_t at = 0;
  for (int k = 0; k < 3; ++k) {
    at = pvd.find("<DataSet ", at + 1);
    ASSERT_NE(at, std::string::npos);
    EXPECT_EQ(std::strtod(attribute(pvd, at, "timestep").c_str(), nullptr), times[k]);
    EXPECT_EQ(attribute(pvd, at, "file"), series.frames()[k].file);
  }
  EXPECT_FALSE(any_temp_file(folder.path()));

  // Resuming: the series goes on numbering and listing after the restored frames.
  FrameSeries resumed(folder.path() / "run");
  resumed.restore({series.frames()[0], series.frames()[1]});
  resumed.write_frame<2>(0.07, x, v, id, density, pressure);
  EXPECT_EQ(resumed.frames().back().file, "frames/frame_000002.vtu");
  EXPECT_EQ(count_of(read_text(resumed.pvd_path()), "<DataSet "), 3);
}

TEST(OutputStepsCsv, RoundTripAtFullPrecision) {
  TempFolder folder;
  StepsCsv csv(folder.path(), {"step", "t", "dt", "energy"});
  const std::vector<std::vector<double>> rows{
      {0, 0.0, 1e-4, 1.0 / 3.0},
      {1, 1e-4, 2.5e-5, -3.141592653589793},
      {1000000, 0.1 + 0.2, 1e-300, std::numeric_limits<double>::quiet_NaN()},
      {123456789012, 1e20, 6.02214076e23, -std::numeric_limits<double>::infinity()}};
  csv.add_row(rows[0]);
  csv.add_row(rows[1]);
  csv.flush();
  EXPECT_EQ(read_text(csv.path()),
            "step,t,dt,energy\n0,0,1e-04,0.3333333333333333\n"
            "1,1e-04,2.5e-05,-3.141592653589793\n");
  csv.add_row(rows[2]);
  csv.add_row(rows[3]);
  csv.flush();
  EXPECT_FALSE(any_temp_file(folder.path()));

  std::ifstream in(csv.path());
  std::string line;
  ASSERT_TRUE(std::getline(in, line));
  EXPECT_EQ(line, "step,t,dt,energy");
  for (const auto& row : rows) {
    ASSERT_TRUE(std::getline(in, line));
    std::stringstream fields(line);
    std::string field;
    for (double expected : row) {
      ASSERT_TRUE(std::getline(fields, field, ','));
      const double value = std::strtod(field.c_str(), nullptr);
      if (std::isnan(expected)) {
        EXPECT_TRUE(std::isnan(value)) << field;
      } else {
        EXPECT_EQ(value, expected) << field;
      }
      if (expected == std::floor(expected) && std::fabs(expected) < 1e17) {
        EXPECT_EQ(field.find_first_of("eE."), std::string::npos) << field;
      }
    }
  }
  EXPECT_FALSE(std::getline(in, line));
  EXPECT_EQ(csv.row_count(), 4);
  EXPECT_THROW(csv.add_row({1.0, 2.0}), std::invalid_argument);
  EXPECT_THROW(StepsCsv(folder.path(), {"a,b"}), std::invalid_argument);
}

}  // namespace
}  // namespace ipsph
