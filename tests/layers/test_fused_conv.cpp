// The convolution kernels' store epilogue (Sequential's Conv -> BatchNorm -> PReLU fusion): a
// convolution with the PReLU epilogue gives exactly the convolution followed by the reference
// PReLU, dense and masked, on the fast kernels and on the reference fallback.
#include <doctest/doctest.h>

#include <vector>

#include "dvs/core/random.hpp"
#include "dvs/kernels/conv3d.hpp"
#include "dvs/kernels/voxel_ops.hpp"
#include "support/fixture.hpp"

using namespace dvs;

namespace {

std::vector<float> normal(Rng& rng, index_t count, double scale = 1.0) {
  std::vector<float> v(static_cast<std::size_t>(count));
  for (auto& e : v) e = static_cast<float>(scale * rng.normal());
  return v;
}

index_t negatives(const std::vector<float>& v) {
  index_t count = 0;
  for (float e : v) count += e < 0.0f;
  return count;
}

/// Slopes of both signs and above 1, so that a wrong channel or a skipped epilogue shows.
std::vector<float> random_slopes(Rng& rng, index_t channels) {
  std::vector<float> s(static_cast<std::size_t>(channels));
  for (auto& e : s) e = static_cast<float>(rng.uniform(-0.5, 1.5));
  return s;
}

template <index_t In, index_t Out>
void check_dense(index_t batch, index_t d, index_t h, index_t w, index_t k, index_t s, index_t p) {
  CAPTURE(In);
  CAPTURE(Out);
  CAPTURE(s);
  CAPTURE(p);
  const kernels::ConvGeometry g{In, Out, d, h, w, (d + 2 * p - k) / s + 1, (h + 2 * p - k) / s + 1,
                                (w + 2 * p - k) / s + 1, k, s, p};
  Rng rng(static_cast<std::uint64_t>(In * 131 + Out * 7 + s + p));
  const auto x = normal(rng, batch * g.in_size()), wt = normal(rng, k * k * k * In * Out, 0.3),
             b = normal(rng, Out), slopes = random_slopes(rng, Out);
  const index_t voxels = batch * g.out_d * g.out_h * g.out_w;

  std::vector<float> conv(static_cast<std::size_t>(batch * g.out_size())), expected(conv.size());
  kernels::conv3d_forward<Out>(g, x.data(), wt.data(), b.data(), conv.data(), batch);
  REQUIRE(negatives(conv) > 0);  // PReLU has something to do
  kernels::prelu_ref<Out>(conv.data(), expected.data(), voxels, slopes.data());

  std::vector<float> fused(conv.size(), 7.0f);
  kernels::conv3d_forward<Out>(g, x.data(), wt.data(), b.data(), fused.data(), batch,
                               kernels::PReLUEpilogue{slopes.data()});
  // The epilogue applies the same select to the same accumulators: no rounding difference.
  CHECK(fused == expected);

  // And against the reference convolution, for the same numbers independently of the kernels.
  std::vector<float> reference(conv.size()), reference_activated(conv.size());
  kernels::conv3d_forward_ref(g, x.data(), wt.data(), b.data(), reference.data(), batch);
  kernels::prelu_ref<Out>(reference.data(), reference_activated.data(), voxels, slopes.data());
  CHECK(test::max_relative_error(fused, reference_activated) <= 1e-4);
}

template <index_t In, index_t Out>
void check_masked(index_t pad) {
  CAPTURE(In);
  CAPTURE(Out);
  CAPTURE(pad);
  const index_t side = 10, out_side = side + 2 * pad - 2, batch = 3, in_voxels = side * side * side;
  const index_t out_voxels = out_side * out_side * out_side;
  const kernels::ConvGeometry g{In, Out, side, side, side, out_side, out_side, out_side, 3, 1, pad};
  Rng rng(static_cast<std::uint64_t>(29 + pad));
  const auto wt = normal(rng, 27 * In * Out, 0.3), b = normal(rng, Out), slopes = random_slopes(rng, Out);
  std::vector<float> x(static_cast<std::size_t>(batch * g.in_size()));
  std::vector<kernels::mask_t> in_mask(static_cast<std::size_t>(batch * in_voxels)),
      out_mask(static_cast<std::size_t>(batch * out_voxels));
  for (index_t n = 0; n < batch; ++n) {
    // A constant background of both signs per channel; sample 2 fully active (no background).
    const auto background = normal(rng, In);
    for (index_t v = 0; v < in_voxels; ++v) {
      const bool active = n == 2 || (v / (side * side) >= 3 && v / (side * side) < 5);
      in_mask[static_cast<std::size_t>(n * in_voxels + v)] = active;
      for (index_t c = 0; c < In; ++c)
        x[static_cast<std::size_t>((n * in_voxels + v) * In + c)] =
            active ? static_cast<float>(rng.normal()) : background[static_cast<std::size_t>(c)];
    }
    kernels::conv_activity(in_mask.data() + n * in_voxels, side, side, side, 3, 1, pad,
                           out_mask.data() + n * out_voxels, out_side, out_side, out_side);
  }
  index_t inactive = 0;
  for (auto m : out_mask) inactive += m == 0;
  REQUIRE(inactive > 0);  // the background path is exercised

  std::vector<float> conv(static_cast<std::size_t>(batch * g.out_size())), expected(conv.size());
  kernels::conv3d_forward_masked<Out>(g, x.data(), wt.data(), b.data(), conv.data(), batch, in_mask.data(),
                                      out_mask.data());
  REQUIRE(negatives(conv) > 0);
  kernels::prelu_ref<Out>(conv.data(), expected.data(), batch * out_voxels, slopes.data());

  std::vector<float> fused(conv.size(), 7.0f);
  kernels::conv3d_forward_masked<Out>(g, x.data(), wt.data(), b.data(), fused.data(), batch, in_mask.data(),
                                      out_mask.data(), kernels::PReLUEpilogue{slopes.data()});
  CHECK(fused == expected);
}

}  // namespace

TEST_CASE("conv3d with the PReLU epilogue equals conv3d then the reference PReLU") {
  check_dense<1, 32>(2, 9, 8, 10, 3, 1, 0);   // the first layer
  check_dense<32, 32>(2, 7, 6, 8, 3, 1, 0);
  check_dense<32, 64>(1, 6, 6, 7, 3, 1, 0);
  check_dense<16, 32>(2, 6, 7, 6, 3, 1, 1);   // padded: the bounds-checked voxels
  check_dense<32, 16>(2, 9, 8, 9, 3, 2, 1);   // strided and padded
  check_dense<4, 8>(2, 7, 7, 7, 3, 1, 0);     // narrower instruction sets
  check_dense<8, 4>(2, 7, 7, 7, 3, 1, 0);
  check_dense<3, 5>(2, 6, 5, 7, 3, 1, 0);     // the reference fallback applies it in a second pass
}

TEST_CASE("masked conv3d with the PReLU epilogue: active outputs and backgrounds both activated") {
  check_masked<16, 32>(0);
  check_masked<16, 32>(1);
  check_masked<8, 16>(0);
  check_masked<3, 5>(0);  // the reference fallback
}
