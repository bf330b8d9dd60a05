#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>

#include "data/helpers.hpp"
#include "dvs/data/class_balanced_sampler.hpp"
#include "dvs/data/class_map.hpp"
#include "dvs/data/subsample.hpp"
#include "dvs/data/voxelizer.hpp"
#include "support/skip.hpp"

namespace {

std::vector<std::array<float, 3>> mixed_centres(const dvs::SpatialIndex& index, int count, std::uint64_t seed, float extent) {
  dvs::Rng rng(seed);
  std::vector<std::array<float, 3>> centres;
  for (int i = 0; i < count; ++i) {
    if (i % 2 == 0) {
      centres.push_back(index.point(static_cast<dvs::index_t>(rng.below(static_cast<std::uint64_t>(index.size())))));
    } else {
      centres.push_back({static_cast<float>(rng.uniform(0, extent)), static_cast<float>(rng.uniform(0, extent)),
                         static_cast<float>(rng.uniform(0, extent / 4))});
    }
  }
  return centres;
}

dvs::index_t ones(std::span<const float> v) { return std::count(v.begin(), v.end(), 1.0f); }

}  // namespace

TEST_CASE("Voxelizer: the convention on hand-placed points, and the scale-major layout") {
  // d = 0.1, n = 4: the grid covers [-0.2, 0.2) around the centre.
  const std::vector<float> xyz{1.0f,  1.0f, 1.0f,   // offset 0: voxel (2,2,2)
                               0.85f, 1.0f, 1.15f,  // (-0.15, 0, 0.15): voxel (0,2,3)
                               1.25f, 1.0f, 1.0f,   // x offset +0.25: outside
                               0.7f,  1.0f, 1.0f};  // x offset -0.3: outside
  const dvs::SpatialIndex index(xyz, 0.3f);
  dvs::VoxelizerConfig config;
  config.voxel_sizes = {0.1f, 0.2f};
  config.grid = 4;
  config.threads = 1;
  const dvs::Voxelizer vox(index, config);
  CHECK(vox.half_size() == doctest::Approx(0.4f));
  const std::vector<std::array<float, 3>> centres{{1.0f, 1.0f, 1.0f}, {5.0f, 5.0f, 5.0f}};
  std::vector<float> out(static_cast<std::size_t>(vox.output_size(2)), 7.0f);  // stale values must be cleared
  vox.voxelize(std::span<const std::array<float, 3>>(centres), out);
  const auto at = [&](int k, int b, int ix, int iy, int iz) { return out[static_cast<std::size_t>((k * 2 + b) * 64 + (ix * 4 + iy) * 4 + iz)]; };
  CHECK(at(0, 0, 2, 2, 2) == 1.0f);
  CHECK(at(0, 0, 0, 2, 3) == 1.0f);
  CHECK(ones(std::span<const float>(out).subspan(0, 64)) == 2);
  CHECK(ones(std::span<const float>(out).subspan(64, 64)) == 0);  // sample 1 sees nothing
  // d = 0.2: offsets 0 -> 2; -0.15 -> floor(-0.75)+2 = 1; 0.15 -> 2; 0.25 -> 3; -0.3 -> floor(-1.5)+2 = 0.
  CHECK(at(1, 0, 2, 2, 2) == 1.0f);
  CHECK(at(1, 0, 1, 2, 2) == 1.0f);
  CHECK(at(1, 0, 3, 2, 2) == 1.0f);
  CHECK(at(1, 0, 0, 2, 2) == 1.0f);
  CHECK(ones(std::span<const float>(out).subspan(128, 64)) == 4);
  CHECK(ones(std::span<const float>(out).subspan(192, 64)) == 0);
}

TEST_CASE("Voxelizer: dense grids equal the brute-force reference; threads change nothing") {
  const auto cloud = dvs_test::clustered_cloud(30000, 6.0, 21, 0.6);
  const auto xyz = cloud.local_positions();
  const dvs::SpatialIndex index(xyz, 0.4f);
  const auto centres = mixed_centres(index, 9, 22, 6.0f);
  for (const dvs::index_t n : {8, 32}) {
    dvs::VoxelizerConfig config;
    config.grid = n;
    config.threads = 1;
    const dvs::Voxelizer one(index, config);
    config.threads = 3;
    const dvs::Voxelizer three(index, config);
    const auto size = static_cast<std::size_t>(one.output_size(9));
    std::vector<float> a(size), b(size), want(size);
    one.voxelize(std::span<const std::array<float, 3>>(centres), a);
    three.voxelize(std::span<const std::array<float, 3>>(centres), b);
    dvs::voxelize_ref(xyz, centres, config.voxel_sizes, n, want);
    CHECK(a == want);
    CHECK(b == want);
    CHECK(ones(want) > 0);
    // The sparse form lists exactly the ones, sorted.
    const auto lists = three.occupied(std::span<const std::array<float, 3>>(centres));
    REQUIRE(lists.size() == 3 * 9);
    for (std::size_t g = 0; g < lists.size(); ++g) {
      std::vector<std::int32_t> dense_ones;
      for (dvs::index_t v = 0; v < n * n * n; ++v)
        if (want[g * static_cast<std::size_t>(n * n * n) + static_cast<std::size_t>(v)] == 1.0f)
          dense_ones.push_back(static_cast<std::int32_t>(v));
      CHECK(lists[g] == dense_ones);
    }
  }
}

TEST_CASE("Voxelizer: augmentation is seeded per sample, independent of threads") {
  const auto cloud = dvs_test::clustered_cloud(20000, 6.0, 31, 0.6);
  const auto xyz = cloud.local_positions();
  const dvs::SpatialIndex index(xyz, 0.4f);
  const auto centres = mixed_centres(index, 8, 32, 6.0f);
  dvs::VoxelizerConfig config;
  config.augment = true;
  config.seed = 99;
  config.threads = 1;
  const dvs::Voxelizer one(index, config);
  config.threads = 4;
  const dvs::Voxelizer four(index, config);
  CHECK(four.gather_half_size() > four.half_size() * 1.45f);
  const auto size = static_cast<std::size_t>(one.output_size(8));
  std::vector<float> a(size), b(size), c(size), plain(size);
  one.voxelize(std::span<const std::array<float, 3>>(centres), a, 100);
  four.voxelize(std::span<const std::array<float, 3>>(centres), b, 100);
  four.voxelize(std::span<const std::array<float, 3>>(centres), c, 200);
  dvs::voxelize_ref(xyz, centres, config.voxel_sizes, 32, plain);
  CHECK(a == b);
  CHECK(a != c);
  CHECK(a != plain);
  // Sample b of a batch starting at 100 is sample 0 of a batch starting at 100 + b.
  std::vector<float> single(static_cast<std::size_t>(one.output_size(1)));
  one.voxelize(std::span<const std::array<float, 3>>(centres).subspan(3, 1), single, 103);
  const auto n3 = static_cast<std::size_t>(one.grid_voxels());
  CHECK(std::equal(single.begin(), single.begin() + static_cast<std::ptrdiff_t>(n3), a.begin() + static_cast<std::ptrdiff_t>(3 * n3)));
  // The perturbations keep the occupancy of the same order.
  const double ratio = static_cast<double>(ones(a)) / static_cast<double>(ones(plain));
  CHECK(ratio > 0.7);
  CHECK(ratio < 1.5);
}

TEST_CASE("Voxelizer: mixing adds another point's surroundings, beyond the clear radius, with its probability") {
  // A line (a wire, 5 m up) and, 20 m away, out of the line's reach, a ball of 2,000 points (a crown).
  std::vector<float> xyz;
  for (int i = 0; i <= 200; ++i) xyz.insert(xyz.end(), {-3.0f + 0.03f * static_cast<float>(i), 0.0f, 5.0f});
  dvs::Rng draw(5);
  while (xyz.size() < 3 * 2201) {
    const auto x = static_cast<float>(draw.uniform(-1, 1)), y = static_cast<float>(draw.uniform(-1, 1)),
               z = static_cast<float>(draw.uniform(-1, 1));
    if (x * x + y * y + z * z <= 1.0f) xyz.insert(xyz.end(), {20.0f + x, y, 5.0f + z});
  }
  const dvs::SpatialIndex index(xyz, 0.4f);
  const std::vector<std::array<float, 3>> centres(400, {0.015f, 0.0f, 5.0f});
  dvs::VoxelizerConfig config;
  config.voxel_sizes = {0.1f};
  config.augment = true;
  config.augmentation = dvs::AugmentConfig::none();
  config.augmentation.mix_probability = 1.0;
  config.augmentation.mix_clear_radius = 0.25;
  config.threads = 1;
  const auto mixed = dvs::Voxelizer(index, config).occupied(std::span<const std::array<float, 3>>(centres));
  config.threads = 3;
  CHECK(dvs::Voxelizer(index, config).occupied(std::span<const std::array<float, 3>>(centres)) == mixed);
  config.augment = false;
  const auto plain = dvs::Voxelizer(index, config).occupied(std::span<const std::array<float, 3>>(centres)).front();
  REQUIRE(plain.size() == 32);  // the line crosses the grid
  // Voxels wholly inside the clear ball (centre nearer than 0.25 - half the diagonal) keep the
  // sample's own occupancy.
  const auto inside_clear_ball = [](std::int32_t v) {
    const auto c = [](int i) { return (static_cast<float>(i - 16) + 0.5f) * 0.1f; };  // relative to the centre
    const float x = c(v / 1024), y = c(v / 32 % 32), z = c(v % 32);
    return std::sqrt(x * x + y * y + z * z) < 0.25f - 0.0867f;
  };
  int differing = 0;
  for (const auto& grid : mixed) {
    CHECK(std::includes(grid.begin(), grid.end(), plain.begin(), plain.end()));  // its own points all kept
    std::vector<std::int32_t> added;
    std::set_difference(grid.begin(), grid.end(), plain.begin(), plain.end(), std::back_inserter(added));
    CHECK(std::none_of(added.begin(), added.end(), inside_clear_ball));
    differing += !added.empty();
  }
  CHECK(differing >= 380);  // a turned line or a ball beside the line: new voxels nearly always
  config.augment = true;
  config.augmentation.mix_probability = 0.5;
  differing = 0;
  for (const auto& grid : dvs::Voxelizer(index, config).occupied(std::span<const std::array<float, 3>>(centres)))
    differing += grid != plain;
  CHECK(differing / 400.0 == doctest::Approx(0.5).epsilon(0.16));  // about 3 standard deviations
  config.augmentation.mix_probability = 1.5;
  CHECK_THROWS_WITH_AS(dvs::Voxelizer(index, config), doctest::Contains("mix_probability"), dvs::error);
  config.augmentation.mix_probability = 0.5;
  config.augmentation.mix_clear_radius = -1.0;
  CHECK_THROWS_WITH_AS(dvs::Voxelizer(index, config), doctest::Contains("mix_clear_radius"), dvs::error);
}

TEST_CASE("Voxelizer: a sure x and y flip mirrors the grid") {
  const auto cloud = dvs_test::clustered_cloud(20000, 6.0, 41, 0.6);
  const auto xyz = cloud.local_positions();
  const dvs::SpatialIndex index(xyz, 0.4f);
  // Centres off the points, so no point sits exactly on a voxel face (a face maps to itself).
  std::vector<std::array<float, 3>> centres;
  for (int i = 1; i <= 4; ++i) centres.push_back({1.2345f * static_cast<float>(i), 1.1111f * static_cast<float>(i), 0.777f});
  dvs::VoxelizerConfig config;
  config.augment = true;
  config.augmentation = dvs::AugmentConfig::none();
  config.augmentation.flip = true;
  config.augmentation.flip_probability = 1.0;
  const dvs::Voxelizer flipped(index, config);
  const auto size = static_cast<std::size_t>(flipped.output_size(4));
  std::vector<float> got(size), plain(size);
  flipped.voxelize(std::span<const std::array<float, 3>>(centres), got);
  dvs::voxelize_ref(xyz, centres, config.voxel_sizes, 32, plain);
  const dvs::index_t n = 32;
  bool mirrored = true;
  for (std::size_t g = 0; g < 12; ++g)
    for (dvs::index_t ix = 0; ix < n; ++ix)
      for (dvs::index_t iy = 0; iy < n; ++iy)
        for (dvs::index_t iz = 0; iz < n; ++iz)
          mirrored &= got[g * 32768 + static_cast<std::size_t>((ix * n + iy) * n + iz)] ==
                      plain[g * 32768 + static_cast<std::size_t>(((n - 1 - ix) * n + (n - 1 - iy)) * n + iz)];
  CHECK(mirrored);
  CHECK(ones(got) == ones(plain));
  CHECK(ones(got) > 0);
}

TEST_CASE("Voxelizer: errors") {
  const dvs::SpatialIndex index(std::vector<float>{0, 0, 0});
  dvs::VoxelizerConfig c;
  c.grid = 31;
  CHECK_THROWS_AS(dvs::Voxelizer(index, c), dvs::error);
  c.grid = 32;
  c.voxel_sizes = {};
  CHECK_THROWS_AS(dvs::Voxelizer(index, c), dvs::error);
  c.voxel_sizes = {0.1f, -0.1f};
  CHECK_THROWS_AS(dvs::Voxelizer(index, c), dvs::error);
  const dvs::Voxelizer v(index, dvs::VoxelizerConfig{});
  std::vector<float> small(10);
  const std::vector<dvs::index_t> centre{0};
  CHECK_THROWS_AS(v.voxelize(std::span<const dvs::index_t>(centre), small), dvs::error);
  const std::vector<dvs::index_t> outside{3};
  std::vector<float> out(static_cast<std::size_t>(v.output_size(1)));
  CHECK_THROWS_AS(v.voxelize(std::span<const dvs::index_t>(outside), out), dvs::error);
}

TEST_CASE("Voxelizer: MS3 grids of a real Oakland segment at 2 cm equal the reference" * doctest::test_suite("real_data")) {
  DVS_REQUIRE_DATA(data);
  const auto cloud = dvs::subsample_cloud(dvs_test::read_oakland_ascii(dvs_test::oakland_file("ae")), 0.02);
  const auto xyz = cloud.local_positions();
  const dvs::SpatialIndex index(xyz);
  const auto map = dvs::ClassMap::builtin("oakland3d-5");
  const auto classes = map.apply(cloud.labels);
  const dvs::ClassBalancedSampler sampler(classes, map.num_classes(), 4, 5);
  const auto centre_points = sampler.epoch(0);
  const dvs::Voxelizer vox(index, dvs::VoxelizerConfig{});
  const auto b = static_cast<dvs::index_t>(centre_points.size());
  std::vector<float> got(static_cast<std::size_t>(vox.output_size(b))), want(got.size());
  vox.voxelize(std::span<const dvs::index_t>(centre_points), got);
  const auto centres = vox.centres_of(centre_points);
  dvs::voxelize_ref(xyz, centres, vox.config().voxel_sizes, 32, want);
  CHECK(got == want);
  const double occupancy = static_cast<double>(ones(want)) / static_cast<double>(want.size());
  CHECK(occupancy > 0.0);
  MESSAGE("oakland_part2_ae, " << b << " centres: MS3 occupancy " << 100.0 * occupancy << " %");
}
