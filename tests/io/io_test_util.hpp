#pragma once
// Helpers shared by the io tests: a scratch folder and the real-data location.
#include <dirent.h>
#include <doctest/doctest.h>
#include <stdlib.h>
#include <unistd.h>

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

/// A fresh folder under $TMPDIR (or /tmp), removed with its files at scope exit.
class TempDir {
 public:
  TempDir() {
    const char* base = std::getenv("TMPDIR");
    std::string pattern = std::string(base != nullptr && *base != '\0' ? base : "/tmp") + "/dvs-io-XXXXXX";
    std::vector<char> buffer(pattern.begin(), pattern.end());
    buffer.push_back('\0');
    REQUIRE(::mkdtemp(buffer.data()) != nullptr);
    path_ = buffer.data();
  }
  ~TempDir() {
    for (const auto& name : files()) ::unlink((path_ + "/" + name).c_str());
    ::rmdir(path_.c_str());
  }
  std::string file(const std::string& name) const { return path_ + "/" + name; }
  /// Names of the entries in the folder (to check that failed writes leave nothing).
  std::vector<std::string> files() const {
    std::vector<std::string> names;
    if (DIR* d = ::opendir(path_.c_str())) {
      while (const dirent* e = ::readdir(d)) {
        const std::string n = e->d_name;
        if (n != "." && n != "..") names.push_back(n);
      }
      ::closedir(d);
    }
    return names;
  }

 private:
  std::string path_;
};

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

/// $DVS_DATA_DIR, or empty when unset (tests then report that they skip).
inline std::string data_dir() {
  const char* d = std::getenv("DVS_DATA_DIR");
  return d != nullptr ? std::string(d) : std::string();
}

}  // namespace dvs::test

/// Skips the rest of a test case, visibly, when the real data are not available.
#define DVS_REQUIRE_DATA(dir)                                                                  \
  const std::string dir = ::dvs::test::data_dir();                                             \
  if (dir.empty()) {                                                                           \
    MESSAGE("SKIPPED: DVS_DATA_DIR is not set; the real-data checks of this test did not run"); \
    std::fprintf(stderr, "SKIPPED %s:%d: DVS_DATA_DIR is not set\n", __FILE__, __LINE__);      \
    return;                                                                                    \
  }
