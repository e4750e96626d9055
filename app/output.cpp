#include "app/output.hpp"

#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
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

void StepsCsv::restore(const std::string& text, int rows) {
  const std::string header = text_.substr(0, text_.find('\n') + 1);
  if (text.compare(0, header.size(), header) != 0)
    throw std::invalid_argument("StepsCsv: the restored rows have other columns");
  text_ = text;
  rows_ = rows;
}

void StepsCsv::flush() const { write_file_atomic(path(), text_); }

}  // namespace ipsph
