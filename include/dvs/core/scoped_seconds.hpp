#pragma once
/// \file
/// ScopedSeconds: adds the wall time of its scope to a counter of seconds (how classify_cloud and
/// dvs classify report where their time goes).
#include <chrono>

namespace dvs {

class ScopedSeconds {
 public:
  explicit ScopedSeconds(double& into) : into_(into), start_(Clock::now()) {}
  ~ScopedSeconds() { into_ += std::chrono::duration<double>(Clock::now() - start_).count(); }
  ScopedSeconds(const ScopedSeconds&) = delete;
  ScopedSeconds& operator=(const ScopedSeconds&) = delete;

 private:
  using Clock = std::chrono::steady_clock;
  double& into_;
  Clock::time_point start_;
};

}  // namespace dvs
