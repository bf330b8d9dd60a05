#pragma once
/// \file
/// AtomicFile: a buffered output file that appears under its final name only when complete.
/// Bytes go to a temporary file in the same folder (so the final rename stays on one file
/// system and is atomic); commit() flushes and renames it; destruction without commit() (an
/// exception while writing) deletes the temporary, so a failed write leaves nothing behind and
/// never clobbers an existing file with a half-written one.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstddef>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/linkage.hpp"

namespace dvs {

class AtomicFile {
 public:
  /// Creates the temporary file next to `path`; throws dvs::error when the folder is not writable.
  explicit AtomicFile(std::string path);
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  ~AtomicFile() {
    if (fd_ >= 0) {
      ::close(fd_);
      ::unlink(temp_path_.c_str());
    }
  }

  /// Appends n bytes.
  void write(const void* data, std::size_t n) {
    const auto* p = static_cast<const char*>(data);
    if (buffer_.size() + n > buffer_capacity) flush();
    if (n >= buffer_capacity) {
      write_all(p, n);
    } else {
      buffer_.insert(buffer_.end(), p, p + n);
    }
  }
  void write(std::string_view text) { write(text.data(), text.size()); }

  /// Flushes, closes and renames the temporary file to the final path.
  void commit();

  const std::string& path() const { return path_; }

 private:
  static constexpr std::size_t buffer_capacity = std::size_t{1} << 20;

  void flush() {
    if (!buffer_.empty()) write_all(buffer_.data(), buffer_.size());
    buffer_.clear();
  }
  void write_all(const char* p, std::size_t n);

  std::string path_;
  std::string temp_path_;
  int fd_ = -1;
  std::vector<char> buffer_;
};

#if DVS_BODIES
DVS_INLINE AtomicFile::AtomicFile(std::string path) : path_(std::move(path)) {
  const auto slash = path_.find_last_of('/');
  const std::string folder = slash == std::string::npos ? std::string() : path_.substr(0, slash + 1);
  const std::string base = slash == std::string::npos ? path_ : path_.substr(slash + 1);
  static std::atomic<unsigned> counter{0};
  for (int attempt = 0; attempt < 100; ++attempt) {
    temp_path_ = folder + "." + base + ".tmp" + std::to_string(::getpid()) + "." + std::to_string(counter++);
    // 0666 so that the finished file gets the usual permissions under the caller's umask.
    fd_ = ::open(temp_path_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd_ >= 0 || errno != EEXIST) break;
  }
  if (fd_ < 0) fail(path_, std::string("cannot create a temporary file beside it: ") + std::strerror(errno));
  buffer_.reserve(buffer_capacity);
}

DVS_INLINE void AtomicFile::commit() {
  flush();
  const int fd = std::exchange(fd_, -1);
  if (::close(fd) != 0) {
    ::unlink(temp_path_.c_str());
    fail(path_, std::string("cannot finish writing: ") + std::strerror(errno));
  }
  if (::rename(temp_path_.c_str(), path_.c_str()) != 0) {
    const int e = errno;
    ::unlink(temp_path_.c_str());
    fail(path_, std::string("cannot rename the finished temporary file into place: ") + std::strerror(e));
  }
}

DVS_INLINE void AtomicFile::write_all(const char* p, std::size_t n) {
  while (n > 0) {
    const auto written = ::write(fd_, p, n);
    if (written < 0) {
      if (errno == EINTR) continue;
      fail(path_, std::string("write failed: ") + std::strerror(errno));
    }
    p += written;
    n -= static_cast<std::size_t>(written);
  }
}
#endif  // DVS_BODIES

}  // namespace dvs
