#pragma once
// What the fuzz targets share: an invariant check that aborts (libFuzzer and the
// corpus replay test both report an abort as a failure and keep the input), and
// the line splitting that the daemon's sessions do.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

namespace hexapod::fuzz {

[[noreturn]] inline void fail(const char* file, int line, const char* condition, const std::string& why) {
  std::fprintf(stderr, "%s:%d: invariant violated: %s\n  %s\n", file, line, condition, why.c_str());
  std::fflush(stderr);
  std::abort();
}

// The input as text, for the targets whose input is what a client or a file holds.
inline std::string_view as_text(const std::uint8_t* data, std::size_t size) {
  return size == 0 ? std::string_view{} : std::string_view(reinterpret_cast<const char*>(data), size);
}

// Lines as the server splits a connection's bytes: at '\n', the '\n' dropped.
inline std::vector<std::string_view> split_lines(std::string_view text) {
  std::vector<std::string_view> lines;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos) {
      lines.push_back(text.substr(start));
      break;
    }
    lines.push_back(text.substr(start, end - start));
    start = end + 1;
  }
  return lines;
}

// True when every number in `value` (nested arrays and objects included) is finite.
inline bool all_numbers_finite(const nlohmann::json& value) {
  if (value.is_number_float()) return std::isfinite(value.get<double>());
  if (value.is_array() || value.is_object()) {
    for (const auto& item : value)
      if (!all_numbers_finite(item)) return false;
  }
  return true;
}

inline std::size_t count_char(std::string_view text, char c) {
  std::size_t n = 0;
  for (char x : text) n += x == c ? 1 : 0;
  return n;
}

}  // namespace hexapod::fuzz

#define FUZZ_CHECK(condition, why)                                              \
  do {                                                                          \
    if (!(condition)) ::hexapod::fuzz::fail(__FILE__, __LINE__, #condition, (why)); \
  } while (0)
