#pragma once
/// \file
/// ThreadPool: a small fixed pool that runs `parallel_for` over [0, n) in static, contiguous
/// chunks, one per thread, so which thread computes what (and so every floating-point sum) depends
/// only on n and the thread count: a run is reproducible for a given thread count.
///
/// Why not OpenMP: dvs is header-only, and a pool of its own keeps consumers free of -fopenmp,
/// composes with the sanitizers, and lets the thread count be set per process at run time.
/// The count comes from set_num_threads(), else the DVS_THREADS environment variable, else the
/// hardware's concurrency.
///
/// Waits spin for up to 50 microseconds before sleeping (as OpenMP runtimes do): a network runs
/// hundreds of short parallel_for calls per batch, and a thread that sleeps between them gives
/// its core to any other runnable process and waits to be scheduled back. Measured beside a niced
/// training run on a 2-core machine: MS3 inference +7 %, training +11 % (quiet: +1-2 %).
/// The spin is bounded (spin_wait), so an idle pool costs nothing.
#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstdlib>
#include <exception>
#include <functional>
#include <mutex>
#include <charconv>
#include <chrono>
#include <string>
#include <string_view>
#include <system_error>
#include <thread>

#include "dvs/core/error.hpp"
#include <vector>

#include "dvs/core/index.hpp"

namespace dvs {

class ThreadPool {
 public:
  explicit ThreadPool(int threads) { start(std::max(1, threads)); }
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;
  ~ThreadPool() { stop(); }

  int size() const { return static_cast<int>(workers_.size()) + 1; }

  /// Calls f(begin, end, thread) on contiguous chunks covering [0, n); thread 0 is the caller.
  /// Chunk t is [n * t / T, n * (t + 1) / T) with T = min(size(), n). Exceptions propagate.
  void parallel_for(index_t n, const std::function<void(index_t, index_t, int)>& f) {
    if (n <= 0) return;
    const int used = static_cast<int>(std::min<index_t>(size(), n));
    if (used == 1 || busy_) {  // nested calls run inline
      f(0, n, 0);
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      job_ = &f;
      job_n_ = n;
      job_threads_ = used;
      pending_ = used - 1;
      error_ = nullptr;
      ++generation_;
      busy_ = true;
    }
    wake_.notify_all();
    try {
      f(0, n / used, 0);
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!error_) error_ = std::current_exception();
    }
    spin_wait([&] { return pending_.load(std::memory_order_acquire) == 0; });
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [&] { return pending_ == 0; });
    busy_ = false;
    job_ = nullptr;
    if (error_) std::rethrow_exception(error_);
  }

  /// The process-wide pool the kernels use.
  static ThreadPool& global() {
    static ThreadPool pool(default_threads());
    return pool;
  }

  /// Resizes the global pool (call it when no kernel is running).
  static void set_num_threads(int threads) {
    ThreadPool& pool = global();
    pool.stop();
    pool.start(std::max(1, threads));
  }

  /// DVS_THREADS when set (a whole number from 1 to 4096, else an error: a typo must not
  /// silently fall back to every core), else the hardware's thread count.
  static int default_threads() {
    if (const char* env = std::getenv("DVS_THREADS")) return parse_thread_count(env, "DVS_THREADS");
    return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  }

  /// `text` as a thread count 1..4096; an error naming `what` otherwise.
  static int parse_thread_count(std::string_view text, std::string_view what) {
    int value = 0;
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
    if (text.empty() || ec != std::errc{} || end != text.data() + text.size() || value < 1 || value > 4096)
      fail(what, "must be a whole number of threads from 1 to 4096, got '" + std::string(text) + "'");
    return value;
  }

 private:
  void start(int threads) {
    unsigned long current = 0;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      quit_ = false;
      current = generation_;
    }
    // New workers wait for the next job: a worker that compared against generation 0 after a
    // resize would take the finished job's (null) pointer for a new one.
    for (int t = 1; t < threads; ++t) workers_.emplace_back([this, t, current] { work(t, current); });
  }
  void stop() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      quit_ = true;
    }
    wake_.notify_all();
    for (auto& w : workers_) w.join();
    workers_.clear();
  }
  void work(int thread, unsigned long seen) {
    for (;;) {
      const std::function<void(index_t, index_t, int)>* job = nullptr;
      index_t n = 0;
      int used = 0;
      spin_wait([&] { return generation_.load(std::memory_order_acquire) != seen; });
      {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait(lock, [&] { return quit_ || generation_ != seen; });
        if (quit_) return;
        seen = generation_;
        job = job_;
        n = job_n_;
        used = job_threads_;
      }
      if (thread < used) {
        try {
          (*job)(n * thread / used, n * (thread + 1) / used, thread);
        } catch (...) {
          std::lock_guard<std::mutex> lock(mutex_);
          if (!error_) error_ = std::current_exception();
        }
        std::lock_guard<std::mutex> lock(mutex_);
        if (--pending_ == 0) done_.notify_one();
      }
    }
  }

  /// Polls `ready` for up to ~50 microseconds (a few times the gap between a network's parallel
  /// calls); the caller then waits on its condition variable as before, so the spin only decides
  /// how soon a thread notices, never what it sees.
  template <class Ready>
  static void spin_wait(const Ready& ready) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::microseconds(50);
    for (;;) {
      for (int i = 0; i < 64; ++i) {
        if (ready()) return;
#if defined(__x86_64__) || defined(__i386__)
        __builtin_ia32_pause();
#elif defined(__aarch64__)
        asm volatile("yield");
#endif
      }
      if (std::chrono::steady_clock::now() >= until) return;
    }
  }

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  const std::function<void(index_t, index_t, int)>* job_ = nullptr;
  index_t job_n_ = 0;
  int job_threads_ = 0;
  std::atomic<int> pending_{0};               // written under mutex_; read without it by spin_wait
  std::atomic<unsigned long> generation_{0};  // likewise
  bool quit_ = false;
  std::atomic<bool> busy_{false};  // a call from inside a job runs inline
  std::exception_ptr error_;
};

/// Shorthand for the global pool.
inline void parallel_for(index_t n, const std::function<void(index_t, index_t, int)>& f) {
  ThreadPool::global().parallel_for(n, f);
}

}  // namespace dvs
