#pragma once
// Helpers shared by the io tests: file images and the real-data location.
#include <doctest/doctest.h>

#include <cstdio>
#include <cstddef>
#include <cstdlib>
#include <fstream>
#include <stdexcept>
#include <iterator>
#include <span>
#include <string>
#include <vector>

#include "dvs/io/byte_order.hpp"
#include "support/skip.hpp"
#include "support/temp_dir.hpp"

namespace dvs::test {

/// The bytes of a file image held in a string.
inline std::span<const std::byte> bytes_of(const std::string& s) {
  return {reinterpret_cast<const std::byte*>(s.data()), s.size()};
}

/// Writes `v` little-endian at byte `at` of a file image.
template <class T>
void put(std::string& s, std::size_t at, T v) {
  store_le(s.data() + at, v);
}

inline std::size_t file_count(const TempDir& dir) { return dir.files().size(); }

inline void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  REQUIRE(out.good());
}

inline std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

}  // namespace dvs::test
