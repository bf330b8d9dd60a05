#pragma once
/// \file
/// MappedFile: a whole file mapped read-only into memory (POSIX mmap).
/// Readers decode straight from the mapping, so a file is never copied into a second buffer and
/// the kernel pages it in as the decoder walks through it; every reader also has an entry point
/// over a plain byte span (tests and fuzzers use that one).
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstddef>
#include <cstring>
#include <span>
#include <string>
#include <utility>

#include "dvs/core/error.hpp"
#include "dvs/core/linkage.hpp"

namespace dvs {

class MappedFile {
 public:
  /// Maps `path`; throws dvs::error naming the file when it cannot be opened or is a folder.
  explicit MappedFile(std::string path);
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  ~MappedFile() {
    if (data_ != nullptr) ::munmap(const_cast<std::byte*>(data_), size_);
  }

  std::span<const std::byte> bytes() const { return {data_, size_}; }
  /// Gives the pages wholly inside bytes [0, end) from `begin`'s page on back to the kernel (a
  /// reader that has passed them; reading them again pages them in again).
  void release(std::size_t begin, std::size_t end) const {
    const auto page = static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
    const std::size_t from = begin / page * page, to = std::min(end, size_) / page * page;
    if (data_ != nullptr && to > from) ::madvise(const_cast<std::byte*>(data_) + from, to - from, MADV_DONTNEED);
  }
  std::size_t size() const { return size_; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  const std::byte* data_ = nullptr;
  std::size_t size_ = 0;
};

#if DVS_BODIES
DVS_INLINE MappedFile::MappedFile(std::string path) : path_(std::move(path)) {
  const int fd = ::open(path_.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) fail(path_, std::string("cannot open for reading: ") + std::strerror(errno));
  struct stat info {};
  if (::fstat(fd, &info) != 0 || !S_ISREG(info.st_mode)) {
    ::close(fd);
    fail(path_, "not a regular file");
  }
  size_ = static_cast<std::size_t>(info.st_size);
  if (size_ > 0) {
    void* p = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE, fd, 0);
    if (p == MAP_FAILED) {
      const int e = errno;
      ::close(fd);
      fail(path_, std::string("cannot map file: ") + std::strerror(e));
    }
    // Decoders read front to back.
    ::madvise(p, size_, MADV_SEQUENTIAL);
    data_ = static_cast<const std::byte*>(p);
  }
  ::close(fd);
}
#endif  // DVS_BODIES

/// True when `path` names an existing regular file.
inline bool file_exists(const std::string& path) {
  struct stat info {};
  return ::stat(path.c_str(), &info) == 0 && S_ISREG(info.st_mode);
}

}  // namespace dvs
