#pragma once
// Skips that ctest sees. A test case that cannot run its checks (no $DVS_DATA_DIR, a program
// not installed) calls skip(), which says why and marks the run; tests/doctest_main.cpp then
// exits with skip_exit_code, which tests/CMakeLists.txt gives ctest as SKIP_RETURN_CODE, so the
// run is reported "Skipped", never "Passed". With DVS_REQUIRE_DATA=1 in the environment (CI
// sets it when it has the data), a skip for want of data fails the run instead.
#include <doctest/doctest.h>

#include <cstdio>
#include <cstdlib>
#include <string>

namespace dvs::test {

inline constexpr int skip_exit_code = 77;

enum class SkipKind { data, tool };

struct SkipRecord {
  int skipped = 0;
  int data_skips_refused = 0;
};

inline SkipRecord& skip_record() {
  static SkipRecord record;
  return record;
}

/// Records that the current test case skipped its checks; the caller returns right after.
inline void skip(SkipKind kind, const std::string& reason, const char* file, int line) {
  const char* required = std::getenv("DVS_REQUIRE_DATA");
  if (kind == SkipKind::data && required != nullptr && std::string(required) == "1") {
    ++skip_record().data_skips_refused;
    FAIL_CHECK(std::string(file) << ":" << line << ": DVS_REQUIRE_DATA=1 but this test would skip: " << reason);
    return;
  }
  ++skip_record().skipped;
  MESSAGE("SKIPPED: " << reason);
  std::fprintf(stderr, "SKIPPED %s:%d: %s\n", file, line, reason.c_str());
}

/// $DVS_DATA_DIR, or empty when unset.
inline std::string data_dir() {
  const char* d = std::getenv("DVS_DATA_DIR");
  return d != nullptr ? std::string(d) : std::string();
}

}  // namespace dvs::test

/// Declares `dir` = $DVS_DATA_DIR, or skips the rest of the test case when it is unset.
#define DVS_REQUIRE_DATA(dir)                                                                       \
  [[maybe_unused]] const std::string dir = ::dvs::test::data_dir();                                 \
  if (dir.empty()) {                                                                                \
    ::dvs::test::skip(::dvs::test::SkipKind::data, "DVS_DATA_DIR is not set; the real-data checks of " \
                      "this test did not run", __FILE__, __LINE__);                                 \
    return;                                                                                         \
  }

/// Skips the rest of the test case: a program it needs is not installed.
#define DVS_SKIP_WITHOUT_TOOL(reason)                                                 \
  do {                                                                                \
    ::dvs::test::skip(::dvs::test::SkipKind::tool, reason, __FILE__, __LINE__);       \
    return;                                                                           \
  } while (false)
