#pragma once
// Number formatting shared by the compare planning and tables: the run names, the tables
// and the --set values the sweep passes to each run must agree digit for digit.

#include <cstdio>
#include <string>

namespace ipsph::text {

/// printf-style formatting into a std::string (at most 255 characters).
template <class... Args>
std::string format(const char* pattern, Args... args) {
  char buffer[256];
  std::snprintf(buffer, sizeof buffer, pattern, args...);
  return buffer;
}

/// 3 significant digits, as in run names and tables: 0.000138, 0.4, 1e+06.
inline std::string g3(double x) { return format("%.3g", x); }

/// Full precision for --set values (read back as JSON numbers).
inline std::string exact(double x) { return format("%.17g", x); }

}  // namespace ipsph::text
