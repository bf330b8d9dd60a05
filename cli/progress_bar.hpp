#pragma once
// ProgressBar: progress of a long step on stderr. On a terminal (isatty) one line redrawn in place
// with a bar, the rate and the time left; otherwise (logs, pipes) a plain line at every tenth, so
// log files stay readable.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <string>

namespace dvs_cli {

inline std::string format_duration(double seconds) {
  if (!(seconds >= 0.0) || seconds > 1e7) return "--:--";
  const long s = static_cast<long>(seconds + 0.5);
  char buf[32];
  if (s >= 3600)
    std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", s / 3600, (s / 60) % 60, s % 60);
  else
    std::snprintf(buf, sizeof buf, "%ld:%02ld", s / 60, s % 60);
  return buf;
}

class ProgressBar {
 public:
  /// `unit` names what is counted ("samples", "centres").
  ProgressBar(std::string label, std::string unit)
      : label_(std::move(label)), unit_(std::move(unit)), tty_(::isatty(STDERR_FILENO) == 1), start_(Clock::now()) {}

  /// Starts timing a new stretch (e.g. the next epoch) under a new label.
  void restart(std::string label) {
    label_ = std::move(label);
    start_ = Clock::now();
    next_tenth_ = 1;
  }

  /// `extra` is appended (e.g. the running loss).
  void update(long long done, long long total, const std::string& extra = {}) {
    const double elapsed = std::chrono::duration<double>(Clock::now() - start_).count();
    const double rate = elapsed > 0.0 ? static_cast<double>(done) / elapsed : 0.0;
    const double left = rate > 0.0 ? static_cast<double>(total - done) / rate : -1.0;
    const double fraction = total > 0 ? static_cast<double>(done) / static_cast<double>(total) : 1.0;
    char line[320];
    if (tty_) {
      constexpr int width = 24;
      std::string bar(static_cast<std::size_t>(fraction * width + 0.5), '#');
      bar.resize(width, '.');
      std::snprintf(line, sizeof line, "\r%s [%s] %3.0f%% %lld/%lld %.2f %s/s ETA %s%s\x1b[K", label_.c_str(),
                    bar.c_str(), 100.0 * fraction, done, total, rate, unit_.c_str(), format_duration(left).c_str(),
                    extra.c_str());
      std::fputs(line, stderr);
      if (done >= total) std::fputs("\n", stderr);
    } else if (fraction * 10.0 >= static_cast<double>(next_tenth_) || done >= total) {
      while (fraction * 10.0 >= static_cast<double>(next_tenth_)) ++next_tenth_;
      std::snprintf(line, sizeof line, "%s %3.0f%% %lld/%lld %.2f %s/s ETA %s%s\n", label_.c_str(), 100.0 * fraction,
                    done, total, rate, unit_.c_str(), format_duration(left).c_str(), extra.c_str());
      std::fputs(line, stderr);
    }
    std::fflush(stderr);
  }

 private:
  using Clock = std::chrono::steady_clock;
  std::string label_, unit_;
  bool tty_;
  Clock::time_point start_;
  int next_tenth_ = 1;
};

}  // namespace dvs_cli
