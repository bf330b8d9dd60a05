#pragma once
/// \file
/// Number <-> text for the ascii formats: std::from_chars / std::to_chars, never iostreams
/// (locale-free, exact shortest round trip, and an order of magnitude faster).
#include <charconv>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <system_error>

#include "dvs/core/linkage.hpp"

namespace dvs::detail {

/// Parses all of `token` as a double (a leading '+' is accepted); false when it is not a number.
inline bool parse_number(std::string_view token, double& value) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  if (token.empty()) return false;
  const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
  return ec == std::errc() && end == token.data() + token.size();
}

/// Parses all of `token` as a float, correctly rounded from the decimal text.
inline bool parse_number(std::string_view token, float& value) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  if (token.empty()) return false;
  const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
  return ec == std::errc() && end == token.data() + token.size();
}

/// Parses `token` as an integral label in int32 range ("3" or "3.0"); false otherwise.
DVS_INLINE bool parse_label(std::string_view token, std::int32_t& value);
#if DVS_BODIES
DVS_INLINE bool parse_label(std::string_view token, std::int32_t& value) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
  if (ec == std::errc() && end == token.data() + token.size()) return true;
  double d;
  if (!parse_number(token, d) || !std::isfinite(d) || d != std::trunc(d) || d < -2147483648.0 || d > 2147483647.0)
    return false;
  value = static_cast<std::int32_t>(d);
  return true;
}
#endif  // DVS_BODIES

/// Converts a label held as a floating-point value (PLY float fields); false when not integral.
inline bool label_from_double(double d, std::int32_t& value) {
  if (!std::isfinite(d) || d != std::trunc(d) || d < -2147483648.0 || d > 2147483647.0) return false;
  value = static_cast<std::int32_t>(d);
  return true;
}

/// Appends the shortest text that reads back as exactly `value`.
template <class T>
void append_number(std::string& out, T value) {
  char buffer[40];
  const auto [end, ec] = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out.append(buffer, ec == std::errc() ? end : buffer);
}

}  // namespace dvs::detail
