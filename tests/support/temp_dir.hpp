#pragma once
// The one scratch-folder helper of the tests: a fresh folder of a unique name (mkdtemp) under
// $TMPDIR or /tmp, so two runs of the suite on one machine never share files, removed with
// everything in it when the object goes out of scope.
#include <stdlib.h>

#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

namespace dvs::test {

class TempDir {
 public:
  /// `tag` goes into the folder's name (dvs-TAG-XXXXXX) to tell whose it is.
  explicit TempDir(const std::string& tag = "test") {
    const char* base = std::getenv("TMPDIR");
    const std::string pattern = std::string(base != nullptr && *base != '\0' ? base : "/tmp") + "/dvs-" + tag + "-XXXXXX";
    std::vector<char> buffer(pattern.begin(), pattern.end());
    buffer.push_back('\0');
    if (::mkdtemp(buffer.data()) == nullptr) throw std::runtime_error("cannot create a folder " + pattern);
    path_ = buffer.data();
  }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::string& path() const { return path_; }
  /// The path of `name` inside the folder.
  std::string file(const std::string& name) const { return path_ + "/" + name; }
  std::string operator/(const std::string& name) const { return file(name); }
  /// Names of the entries in the folder (to check that failed writes leave nothing).
  std::vector<std::string> files() const {
    std::vector<std::string> names;
    for (const auto& e : std::filesystem::directory_iterator(path_)) names.push_back(e.path().filename().string());
    return names;
  }

 private:
  std::string path_;
};

}  // namespace dvs::test
