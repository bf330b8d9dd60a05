#pragma once
/// \file
/// dvs::error: what callers and files get wrong (tier 2 of the error design).
/// The message always says where: the function, and for files the path and line or byte offset.
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>

namespace dvs {

class error : public std::runtime_error {
 public:
  explicit error(const std::string& what) : std::runtime_error(what) {}
};

/// Builds "where: what" messages.
[[noreturn]] inline void fail(std::string_view where, std::string_view what) {
  std::string message(where);
  message += ": ";
  message += what;
  throw error(message);
}

/// For file errors: "path:line: what" (line counts from 1).
[[noreturn]] inline void fail_at_line(std::string_view path, std::int64_t line, std::string_view what) {
  std::string message(path);
  message += ":" + std::to_string(line) + ": ";
  message += what;
  throw error(message);
}

/// For binary file errors: "path: byte N: what".
[[noreturn]] inline void fail_at_byte(std::string_view path, std::int64_t byte, std::string_view what) {
  std::string message(path);
  message += ": byte " + std::to_string(byte) + ": ";
  message += what;
  throw error(message);
}

}  // namespace dvs
