#pragma once
// Sample clouds and exact comparison for the io round-trip tests.
#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "dvs/core/random.hpp"
#include "dvs/data/point_cloud.hpp"
#include "support/error_message.hpp"

namespace dvs::test {

/// Bitwise equality, so that -0.0 and NaN payloads count too.
template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

/// Checks that every column of `b` equals the same column of `a`, attribute order included.
inline void check_same_cloud(const PointCloud& a, const PointCloud& b) {
  REQUIRE(a.size() == b.size());
  CHECK(same_bits(a.x, b.x));
  CHECK(same_bits(a.y, b.y));
  CHECK(same_bits(a.z, b.z));
  CHECK(a.labels == b.labels);
  REQUIRE(a.attributes.size() == b.attributes.size());
  for (std::size_t i = 0; i < a.attributes.size(); ++i) {
    CHECK(a.attributes[i].name == b.attributes[i].name);
    CHECK(same_bits(a.attributes[i].values, b.attributes[i].values));
  }
}

/// Every point a chunked reader (LasPointReader, PlyPointReader) gives, in chunks of `chunk_points`,
/// joined; each chunk must have at most that many points and the first chunk's fields.
template <class Reader>
PointCloud read_in_chunks(Reader reader, index_t chunk_points) {
  PointCloud joined, chunk;
  bool first = true;
  while (reader.read(chunk, chunk_points) > 0) {
    CHECK(chunk.size() <= chunk_points);
    if (first) {
      joined.attributes = chunk.attributes;
      for (auto& a : joined.attributes) a.values.clear();
      first = false;
    }
    joined.x.insert(joined.x.end(), chunk.x.begin(), chunk.x.end());
    joined.y.insert(joined.y.end(), chunk.y.begin(), chunk.y.end());
    joined.z.insert(joined.z.end(), chunk.z.begin(), chunk.z.end());
    joined.labels.insert(joined.labels.end(), chunk.labels.begin(), chunk.labels.end());
    REQUIRE(chunk.attributes.size() == joined.attributes.size());
    for (std::size_t k = 0; k < chunk.attributes.size(); ++k) {
      CHECK(chunk.attributes[k].name == joined.attributes[k].name);
      auto& into = joined.attributes[k].values;
      into.insert(into.end(), chunk.attributes[k].values.begin(), chunk.attributes[k].values.end());
    }
  }
  if constexpr (requires { reader.size(); })
    CHECK(reader.position() == reader.size());
  else
    CHECK(reader.done());  // text: the count is known at the end
  return joined;
}

/// Random points at UTM magnitudes (x around 512345.678) with arbitrary doubles, two float
/// attributes and labels in -3..300; nothing here survives a trip through float.
inline PointCloud utm_cloud(std::size_t n, std::uint64_t seed) {
  Rng rng(seed);
  PointCloud c;
  std::vector<float> intensity, other;
  for (std::size_t i = 0; i < n; ++i) {
    c.push_back(512345.678 + rng.normal(0, 50), 5403210.123 + rng.normal(0, 50), 250.5 + rng.normal(0, 10));
    intensity.push_back(static_cast<float>(rng.uniform(0, 1000)));
    other.push_back(static_cast<float>(rng.normal()));
    c.labels.push_back(static_cast<std::int32_t>(rng.below(304)) - 3);
  }
  c.x[0] = 512345.678;
  c.attributes.push_back({"intensity", intensity});
  c.attributes.push_back({"curvature", other});
  return c;
}

/// Points on a millimetre grid at UTM magnitudes (what LAS at scale 0.001 stores exactly), with
/// integral intensity, colours and return numbers, labels 0..255.
inline PointCloud mm_grid_cloud(std::size_t n, std::uint64_t seed, bool colour) {
  Rng rng(seed);
  PointCloud c;
  std::vector<float> intensity, red, green, blue, ret, returns;
  for (std::size_t i = 0; i < n; ++i) {
    const double x = 512345.0 + static_cast<double>(rng.below(100000)) * 0.001;
    const double y = 5403210.0 + static_cast<double>(rng.below(100000)) * 0.001;
    const double z = 250.0 + static_cast<double>(rng.below(30000)) * 0.001;
    c.push_back(x, y, z);
    intensity.push_back(static_cast<float>(rng.below(65536)));
    red.push_back(static_cast<float>(rng.below(65536)));
    green.push_back(static_cast<float>(rng.below(65536)));
    blue.push_back(static_cast<float>(rng.below(65536)));
    const auto count = 1 + rng.below(15);
    returns.push_back(static_cast<float>(count));
    ret.push_back(static_cast<float>(1 + rng.below(count)));
    c.labels.push_back(static_cast<std::int32_t>(rng.below(256)));
  }
  c.x[0] = 512345.678;
  c.attributes.push_back({"intensity", intensity});
  c.attributes.push_back({"return_number", ret});
  c.attributes.push_back({"number_of_returns", returns});
  if (colour) {
    c.attributes.push_back({"red", red});
    c.attributes.push_back({"green", green});
    c.attributes.push_back({"blue", blue});
  }
  return c;
}


}  // namespace dvs::test
