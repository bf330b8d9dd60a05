#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>
#include <algorithm>
#include <chrono>
#include <set>
#include <thread>
#include <vector>

#include "dvs/core/aligned_buffer.hpp"
#include "dvs/core/random.hpp"
#include "dvs/core/shape.hpp"
#include "dvs/core/error.hpp"
#include "dvs/core/thread_pool.hpp"

using namespace dvs;

TEST_CASE("Shape: sizes and the NDHWC / PyTorch offsets") {
  using S = Shape<3, 4, 5, 6>;
  static_assert(S::size == 360 && S::voxels == 120 && !S::is_vector && Shape<7, 1, 1, 1>::is_vector);
  std::set<index_t> ours, torch;
  for (index_t d = 0; d < 4; ++d)
    for (index_t h = 0; h < 5; ++h)
      for (index_t w = 0; w < 6; ++w)
        for (index_t c = 0; c < 3; ++c) {
          ours.insert(S::offset(d, h, w, c));
          torch.insert(S::torch_offset(d, h, w, c));
        }
  CHECK(ours.size() == 360);
  CHECK(torch.size() == 360);
  CHECK(*ours.rbegin() == 359);
  CHECK(S::offset(0, 0, 1, 0) == 3);        // channels innermost
  CHECK(S::torch_offset(0, 0, 0, 1) == 120);  // channels outermost in PyTorch
}

TEST_CASE("AlignedBuffer: aligned, zeroed, copyable, movable") {
  AlignedBuffer<float> a(1000);
  CHECK(reinterpret_cast<std::uintptr_t>(a.data()) % simd_alignment == 0);
  CHECK(std::all_of(a.begin(), a.end(), [](float v) { return v == 0.0f; }));
  a[10] = 3.0f;
  AlignedBuffer<float> b = a;
  CHECK(b[10] == 3.0f);
  CHECK(b.data() != a.data());
  AlignedBuffer<float> c = std::move(a);
  CHECK(c[10] == 3.0f);
  CHECK(a.size() == 0);
  c.resize(5);
  CHECK(c.size() == 5);
  CHECK(c[0] == 0.0f);
}

TEST_CASE("Rng: reproducible, independent streams, sane distributions") {
  Rng a(42), b(42), c(43);
  std::vector<std::uint64_t> va, vb, vc;
  for (int i = 0; i < 100; ++i) {
    va.push_back(a.next());
    vb.push_back(b.next());
    vc.push_back(c.next());
  }
  CHECK(va == vb);
  CHECK(va != vc);
  Rng r(7);
  double sum = 0.0, sum_sq = 0.0, usum = 0.0;
  index_t below_counts[5] = {};
  bool in_range = true;
  constexpr int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double x = r.normal();
    sum += x;
    sum_sq += x * x;
    const double u = r.uniform();
    in_range = in_range && u >= 0.0 && u < 1.0;
    usum += u;
    ++below_counts[r.below(5)];
  }
  CHECK(in_range);
  CHECK(std::fabs(sum / n) < 0.01);
  CHECK(std::fabs(sum_sq / n - 1.0) < 0.02);
  CHECK(std::fabs(usum / n - 0.5) < 0.005);
  for (index_t count : below_counts) CHECK(std::fabs(count / double(n) - 0.2) < 0.005);
}

TEST_CASE("ThreadPool: resizing after a job leaves the new workers waiting for the next one") {
  // Regression: workers created by a resize compared against generation 0 and took the finished
  // job's null pointer as a new job as soon as they started.
  std::vector<int> hits(64, 0);
  dvs::ThreadPool::set_num_threads(2);
  dvs::parallel_for(64, [&](dvs::index_t b, dvs::index_t e, int) {
    for (dvs::index_t i = b; i < e; ++i) ++hits[static_cast<std::size_t>(i)];
  });
  dvs::ThreadPool::set_num_threads(3);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));  // let the new workers reach their wait
  dvs::parallel_for(64, [&](dvs::index_t b, dvs::index_t e, int) {
    for (dvs::index_t i = b; i < e; ++i) ++hits[static_cast<std::size_t>(i)];
  });
  dvs::ThreadPool::set_num_threads(dvs::ThreadPool::default_threads());
  for (int h : hits) CHECK(h == 2);
}

TEST_CASE("ThreadPool: a thread count (DVS_THREADS) is a whole number from 1 to 4096, else an error") {
  CHECK(dvs::ThreadPool::parse_thread_count("3", "DVS_THREADS") == 3);
  CHECK(dvs::ThreadPool::parse_thread_count("4096", "DVS_THREADS") == 4096);
  for (const char* bad : {"", "0", "-2", "two", "2x", " 2", "1.5", "4097", "99999999999"}) {
    CAPTURE(bad);
    CHECK_THROWS_WITH_AS(dvs::ThreadPool::parse_thread_count(bad, "DVS_THREADS"),
                         doctest::Contains("DVS_THREADS: must be a whole number of threads from 1 to 4096"), dvs::error);
  }
}
