// Fast kernels against their plain references.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "dvs/core/random.hpp"
#include "dvs/kernels/matmul.hpp"
#include "dvs/layers/max_pool.hpp"
#include "dvs/layers/se.hpp"
#include "support/fixture.hpp"

using namespace dvs;

TEST_CASE("matmul (Eigen) equals matmul_ref: forward, backward data, backward weights") {
  Rng rng(3);
  for (auto [batch, in, out] : {std::array<index_t, 3>{1, 7, 5}, {16, 64, 33}, {5, 250, 17}}) {
    CAPTURE(batch);
    CAPTURE(in);
    const auto random = [&](index_t n, double zero_fraction) {
      std::vector<float> v(static_cast<std::size_t>(n));
      for (auto& e : v) e = rng.bernoulli(zero_fraction) ? 0.0f : static_cast<float>(rng.normal());
      return v;
    };
    const auto x = random(batch * in, 0.5), w = random(in * out, 0.0), b = random(out, 0.0), dy = random(batch * out, 0.0);
    std::vector<float> y_ref(static_cast<std::size_t>(batch * out)), y(y_ref.size());
    kernels::matmul_forward_ref(x.data(), w.data(), b.data(), y_ref.data(), batch, in, out);
    kernels::matmul_forward(x.data(), w.data(), b.data(), y.data(), batch, in, out);
    CHECK(test::max_relative_error(y, y_ref) <= 1e-4);

    std::vector<float> dx_ref(x.size(), 1.0f), dx(x.size(), 1.0f);
    kernels::matmul_backward_data_ref(dy.data(), w.data(), dx_ref.data(), batch, in, out);
    kernels::matmul_backward_data(dy.data(), w.data(), dx.data(), batch, in, out);
    CHECK(test::max_relative_error(dx, dx_ref) <= 1e-4);

    std::vector<float> dw_ref(w.size()), dw(w.size()), db_ref(b.size()), db(b.size());
    kernels::matmul_backward_weights_ref(x.data(), dy.data(), dw_ref.data(), db_ref.data(), batch, in, out);
    kernels::matmul_backward_weights(x.data(), dy.data(), dw.data(), db.data(), batch, in, out);
    CHECK(test::max_relative_error(dw, dw_ref) <= 1e-4);
    CHECK(test::max_relative_error(db, db_ref) <= 1e-4);
  }
}

#include "dvs/kernels/conv3d.hpp"
#include "dvs/kernels/winograd.hpp"

namespace {

/// max_i |a_i - b_i| / max_j |b_j|: the worst error against the tensor's scale.
double max_error_over_scale(const std::vector<float>& a, const std::vector<float>& b) {
  REQUIRE(a.size() == b.size());
  double scale = 0.0, worst = 0.0;
  for (float v : b) scale = std::max(scale, static_cast<double>(std::fabs(v)));
  for (std::size_t i = 0; i < b.size(); ++i) worst = std::max(worst, std::fabs(static_cast<double>(a[i]) - b[i]));
  return worst / std::max(scale, 1e-30);
}

template <index_t In, index_t Out>
void compare_conv(index_t batch, index_t d, index_t h, index_t w, index_t k, index_t s, index_t p, double zeros) {
  CAPTURE(In);
  CAPTURE(Out);
  CAPTURE(k);
  CAPTURE(s);
  CAPTURE(p);
  const auto extent = [&](index_t e) { return (e + 2 * p - k) / s + 1; };
  const kernels::ConvGeometry g{In, Out, d, h, w, extent(d), extent(h), extent(w), k, s, p};
  Rng rng(static_cast<std::uint64_t>(In * 131 + Out * 7 + k + s * 3 + p));
  const auto random = [&](index_t n, double zero_fraction) {
    std::vector<float> v(static_cast<std::size_t>(n));
    for (auto& e : v) e = rng.bernoulli(zero_fraction) ? 0.0f : static_cast<float>(rng.normal());
    return v;
  };
  const auto x = random(batch * g.in_size(), zeros), wt = random(k * k * k * In * Out, 0.0), b = random(Out, 0.0);
  const auto dy = random(batch * g.out_size(), 0.0);
  std::vector<float> y_ref(static_cast<std::size_t>(batch * g.out_size())), y(y_ref.size(), 9.0f);
  kernels::conv3d_forward_ref(g, x.data(), wt.data(), b.data(), y_ref.data(), batch);
  kernels::conv3d_forward<Out>(g, x.data(), wt.data(), b.data(), y.data(), batch);
  // Sums of up to 27 x 64 products, added in another order by the SIMD kernel (8 or 16 lanes,
  // FMA or not with the compiler's -O level): bounded in norm, and loosely element by element
  // (outputs near cancellation), as the backward checks below. Seen: 1.5e-4 max-relative with
  // AVX2 at -O1.
  CHECK(test::norm_relative_error(y, y_ref) <= 1e-5);
  CHECK(test::max_relative_error(y, y_ref) <= 1e-3);

  std::vector<float> dx_ref(x.size(), 0.5f), dx(x.size(), 0.5f);  // both add into what is there
  kernels::conv3d_backward_data_ref(g, dy.data(), wt.data(), dx_ref.data(), batch);
  kernels::conv3d_backward_data<In, Out>(g, dy.data(), wt.data(), dx.data(), batch);
  // The reference sums each input gradient in double, the kernel in float in another order.
  CHECK(test::norm_relative_error(dx, dx_ref) <= 1e-5);
  CHECK(test::max_relative_error(dx, dx_ref) <= 1e-3);
  // Overwriting (Sequential's replacement for zeroing dx first): every element written.
  std::vector<float> dx_written(x.size(), std::numeric_limits<float>::quiet_NaN());
  kernels::conv3d_backward_data<In, Out>(g, dy.data(), wt.data(), dx_written.data(), batch, true);
  for (auto& v : dx_ref) v -= 0.5f;
  CHECK(test::norm_relative_error(dx_written, dx_ref) <= 1e-5);

  std::vector<float> dw_ref(wt.size()), dw(wt.size(), 3.0f), db_ref(b.size()), db(b.size(), 3.0f);
  kernels::conv3d_backward_weights_ref(g, x.data(), dy.data(), dw_ref.data(), db_ref.data(), batch);
  kernels::conv3d_backward_weights<In, Out>(g, x.data(), dy.data(), dw.data(), db.data(), batch);
  // Weight gradients sum batch x positions products in another order: a few elements that
  // cancel to almost nothing differ by more than 1e-4 of themselves; the tensor agrees to 1e-5.
  CHECK(test::norm_relative_error(dw, dw_ref) <= 1e-5);
  CHECK(test::max_relative_error(dw, dw_ref) <= 1e-3);
  CHECK(test::norm_relative_error(db, db_ref) <= 1e-5);
  CHECK(test::max_relative_error(db, db_ref) <= 1e-3);
}

}  // namespace

TEST_CASE("conv3d fast kernels equal the reference: paper shapes, strides, padding, odd sizes") {
  compare_conv<1, 32>(3, 10, 9, 11, 3, 1, 0, 0.97);   // first layer: binary-like sparse input
  compare_conv<32, 32>(2, 8, 7, 9, 3, 1, 0, 0.0);
  compare_conv<32, 64>(2, 7, 6, 8, 3, 1, 0, 0.3);
  compare_conv<64, 64>(2, 6, 6, 6, 3, 1, 0, 0.0);
  compare_conv<16, 32>(2, 7, 8, 6, 3, 1, 1, 0.0);     // padded
  compare_conv<1, 32>(2, 13, 12, 11, 5, 2, 0, 0.9);   // VoxNet's first layer
  compare_conv<32, 16>(2, 9, 8, 9, 3, 2, 1, 0.0);     // strided and padded
  compare_conv<3, 5>(2, 6, 5, 7, 3, 1, 0, 0.0);       // channel counts the fast path does not cover
}

TEST_CASE("conv3d weight gradients are reproducible run to run") {
  const kernels::ConvGeometry g{32, 32, 8, 8, 8, 6, 6, 6, 3, 1, 0};
  Rng rng(5);
  std::vector<float> x(static_cast<std::size_t>(4 * g.in_size())), dy(static_cast<std::size_t>(4 * g.out_size()));
  std::vector<float> wt(27 * 32 * 32);
  for (auto* v : {&x, &dy, &wt})
    for (auto& e : *v) e = static_cast<float>(rng.normal());
  std::vector<float> dw1(wt.size()), db1(32), dw2(wt.size()), db2(32);
  kernels::conv3d_backward_weights<32, 32>(g, x.data(), dy.data(), dw1.data(), db1.data(), 4);
  kernels::conv3d_backward_weights<32, 32>(g, x.data(), dy.data(), dw2.data(), db2.data(), 4);
  CHECK(dw1 == dw2);
  CHECK(db1 == db2);
}

TEST_CASE("sparse backward kernels: masked input gradient and inactive sums, weight gradients from active dy") {
  constexpr index_t In = 32, Out = 32, batch = 2;
  const kernels::ConvGeometry g{In, Out, 9, 8, 10, 7, 6, 8, 3, 1, 0};
  Rng rng(5);
  std::vector<float> dy(static_cast<std::size_t>(batch * g.out_size())), wt(static_cast<std::size_t>(27 * In * Out));
  for (auto& v : dy) v = static_cast<float>(rng.normal());
  for (auto& v : wt) v = static_cast<float>(rng.normal());
  const index_t in_voxels = g.in_d * g.in_h * g.in_w;
  std::vector<kernels::mask_t> in_mask(static_cast<std::size_t>(batch * in_voxels));
  for (auto& m : in_mask) m = rng.bernoulli(0.3) ? 1 : 0;
  std::vector<float> dx_ref(static_cast<std::size_t>(batch * g.in_size()), 0.0f);
  kernels::conv3d_backward_data_ref(g, dy.data(), wt.data(), dx_ref.data(), batch);
  for (const bool winograd : {false, true}) {
  CAPTURE(winograd);
  std::vector<float> dx(dx_ref.size(), std::numeric_limits<float>::quiet_NaN());
  std::vector<double> inactive(static_cast<std::size_t>(batch * In));
  if (winograd)
    kernels::winograd::backward_data_masked<In, Out>(g, dy.data(), wt.data(), dx.data(), batch, in_mask.data(),
                                                     inactive.data());
  else
    kernels::conv3d_backward_data_masked<In, Out>(g, dy.data(), wt.data(), dx.data(), batch, in_mask.data(),
                                                  inactive.data());
  double worst = 0.0, scale = 0.0;
  index_t written_inactive = 0;
  std::vector<double> inactive_ref(inactive.size(), 0.0);
  for (index_t n = 0; n < batch; ++n)
    for (index_t v = 0; v < in_voxels; ++v)
      for (index_t c = 0; c < In; ++c) {
        const auto i = static_cast<std::size_t>((n * in_voxels + v) * In + c);
        scale = std::max(scale, double{std::fabs(dx_ref[i])});
        if (in_mask[static_cast<std::size_t>(n * in_voxels + v)] != 0) {
          worst = std::max(worst, double{std::fabs(dx[i] - dx_ref[i])});
        } else {
          inactive_ref[static_cast<std::size_t>(n * In + c)] += dx_ref[i];
          written_inactive += dx[i] != 0.0f;
        }
      }
  CHECK(worst <= 1e-5 * scale);
  CHECK(written_inactive == 0);  // 0 at the inactive voxels: their gradient travels as the sums
  for (std::size_t i = 0; i < inactive.size(); ++i)
    CHECK(std::fabs(inactive[i] - inactive_ref[i]) <= 1e-5 * scale * static_cast<double>(in_voxels));
  }

  // Weight gradients of a first layer (binary input, zero background) from dy known only at the
  // active outputs plus the inactive sums equal those from the full dy.
  constexpr index_t C1 = 32;
  const kernels::ConvGeometry g1{1, C1, 9, 8, 10, 7, 6, 8, 3, 1, 0};
  std::vector<float> x(static_cast<std::size_t>(batch * g1.in_size()), 0.0f);
  std::vector<kernels::mask_t> x_mask(x.size()), y_mask(static_cast<std::size_t>(batch * g1.out_d * g1.out_h * g1.out_w));
  for (std::size_t i = 0; i < x.size(); ++i)
    if (rng.bernoulli(0.03)) x[i] = 1.0f;
  for (index_t n = 0; n < batch; ++n) {
    kernels::input_activity(x.data() + n * g1.in_size(), in_voxels, 1, x_mask.data() + n * in_voxels);
    kernels::conv_activity(x_mask.data() + n * in_voxels, g1.in_d, g1.in_h, g1.in_w, 3, 1, 0,
                           y_mask.data() + n * g1.out_d * g1.out_h * g1.out_w, g1.out_d, g1.out_h, g1.out_w);
  }
  std::vector<float> dy1(static_cast<std::size_t>(batch * g1.out_size()));
  for (auto& v : dy1) v = static_cast<float>(rng.normal());
  std::vector<float> dy1_sparse = dy1;
  std::vector<double> dy1_inactive(static_cast<std::size_t>(batch * C1), 0.0);
  const index_t out_voxels = g1.out_d * g1.out_h * g1.out_w;
  for (index_t n = 0; n < batch; ++n)
    for (index_t v = 0; v < out_voxels; ++v)
      if (y_mask[static_cast<std::size_t>(n * out_voxels + v)] == 0)
        for (index_t c = 0; c < C1; ++c) {
          const auto i = static_cast<std::size_t>((n * out_voxels + v) * C1 + c);
          dy1_inactive[static_cast<std::size_t>(n * C1 + c)] += dy1[i];
          dy1_sparse[i] = std::numeric_limits<float>::quiet_NaN();  // must not be read
        }
  std::vector<float> dw_ref(static_cast<std::size_t>(27 * C1)), db_ref(C1), dw(dw_ref.size()), db(C1);
  kernels::conv3d_backward_weights_ref(g1, x.data(), dy1.data(), dw_ref.data(), db_ref.data(), batch);
  kernels::conv3d_backward_weights<1, C1>(g1, x.data(), dy1_sparse.data(), dw.data(), db.data(), batch, x_mask.data(),
                                          y_mask.data(), dy1_inactive.data());
  CHECK(test::norm_relative_error(dw, dw_ref) <= 1e-5);
  CHECK(test::norm_relative_error(db, db_ref) <= 1e-5);
}

TEST_CASE("conv_activity (separable passes) equals conv_activity_ref: kernels, strides, padding, odd sizes") {
  Rng rng(23);
  struct Case {
    index_t d, h, w, k, s, p;
  };
  // The paper's layers (32 -> 30, 14 -> 12), padded and strided ones, non-cubic and tiny inputs,
  // windows wider than the input with padding, padding wider than the window.
  const Case cases[] = {{32, 32, 32, 3, 1, 0}, {14, 14, 14, 3, 1, 0}, {12, 12, 12, 3, 1, 1}, {9, 7, 11, 3, 2, 1},
                        {8, 10, 6, 5, 1, 2},   {10, 9, 8, 4, 3, 0},   {5, 6, 7, 1, 1, 0},   {3, 3, 3, 5, 1, 2},
                        {6, 6, 6, 2, 2, 3},    {1, 4, 2, 3, 1, 1}};
  for (const Case& c : cases)
    for (double density : {0.0, 0.01, 0.2, 1.0}) {
      CAPTURE(c.d);
      CAPTURE(c.h);
      CAPTURE(c.w);
      CAPTURE(c.k);
      CAPTURE(c.s);
      CAPTURE(c.p);
      CAPTURE(density);
      const index_t od = (c.d + 2 * c.p - c.k) / c.s + 1, oh = (c.h + 2 * c.p - c.k) / c.s + 1,
                    ow = (c.w + 2 * c.p - c.k) / c.s + 1;
      std::vector<kernels::mask_t> in(static_cast<std::size_t>(c.d * c.h * c.w));
      for (auto& m : in) m = rng.bernoulli(density) ? 1 : 0;
      std::vector<kernels::mask_t> ref(static_cast<std::size_t>(od * oh * ow), 7), fast(ref.size(), 9);
      kernels::conv_activity_ref(in.data(), c.d, c.h, c.w, c.k, c.s, c.p, ref.data(), od, oh, ow);
      kernels::conv_activity(in.data(), c.d, c.h, c.w, c.k, c.s, c.p, fast.data(), od, oh, ow);
      CHECK(fast == ref);
      // An empty input with no padding reached stays empty; padding makes the border active.
      if (density == 0.0 && c.p == 0) CHECK(std::count(ref.begin(), ref.end(), kernels::mask_t{1}) == 0);
      if (c.p > 0) CHECK(ref.front() == 1);
    }
}

TEST_CASE("MaxPool under an output mask gives the dense scan's outputs and argmax, bit for bit") {
  using In = Shape<8, 9, 8, 10>;  // odd depth: the last input plane is never pooled
  using Pool = MaxPoolLayer<In, 0, 2>;
  using Out = Pool::out_shape;
  constexpr index_t batch = 3;
  Rng rng(29);
  std::vector<float> x(static_cast<std::size_t>(batch * In::size));
  std::vector<kernels::mask_t> in_mask(static_cast<std::size_t>(batch * In::voxels)),
      out_mask(static_cast<std::size_t>(batch * Out::voxels));
  for (index_t n = 0; n < batch; ++n) {
    std::vector<float> background(In::channels);
    for (auto& e : background) e = static_cast<float>(rng.normal());
    for (index_t v = 0; v < In::voxels; ++v) {
      // Sample 1 is empty (all background); the others hold scattered active voxels.
      const bool active = n != 1 && rng.bernoulli(0.05);
      in_mask[static_cast<std::size_t>(n * In::voxels + v)] = active ? 1 : 0;
      for (index_t c = 0; c < In::channels; ++c)
        x[static_cast<std::size_t>((n * In::voxels + v) * In::channels + c)] =
            active ? static_cast<float>(rng.normal()) : background[static_cast<std::size_t>(c)];
    }
    kernels::pool_activity(in_mask.data() + n * In::voxels, In::depth, In::height, In::width, 2,
                           out_mask.data() + n * Out::voxels, Out::depth, Out::height, Out::width);
  }
  REQUIRE(std::count(out_mask.begin(), out_mask.end(), kernels::mask_t{0}) > Out::voxels);  // the skip is exercised
  REQUIRE(std::count(out_mask.begin(), out_mask.end(), kernels::mask_t{1}) > 0);
  std::vector<float> y_dense(static_cast<std::size_t>(batch * Out::size)), y_masked(y_dense.size(), 5.0f);
  std::vector<std::byte> work_dense(static_cast<std::size_t>(batch * Pool::workspace_per_sample)),
      work_masked(work_dense.size());
  LayerContext ctx;
  ctx.batch = batch;
  ctx.workspace = work_dense.data();
  Pool::forward(x.data(), y_dense.data(), nullptr, nullptr, ctx);
  ctx.workspace = work_masked.data();
  ctx.in_mask = in_mask.data();
  ctx.out_mask = out_mask.data();
  Pool::forward(x.data(), y_masked.data(), nullptr, nullptr, ctx);
  CHECK(y_masked == y_dense);
  CHECK(work_masked == work_dense);  // the argmax MaxUnPool and backward read
}

TEST_CASE("masked conv3d (activity masks) equals the reference on inputs with a constant background") {
  for (index_t pad : {0, 1}) {
    CAPTURE(pad);
    const index_t side = 12, out_side = side + 2 * pad - 2, batch = 3;
    const kernels::ConvGeometry g{16, 32, side, side, side, out_side, out_side, out_side, 3, 1, pad};
    Rng rng(17);
    std::vector<float> x(static_cast<std::size_t>(batch * g.in_size())), wt(27 * 16 * 32), b(32);
    std::vector<kernels::mask_t> in_mask(static_cast<std::size_t>(batch * side * side * side)),
        out_mask(static_cast<std::size_t>(batch * out_side * out_side * out_side));
    for (auto* v : {&wt, &b})
      for (auto& e : *v) e = static_cast<float>(rng.normal());
    for (index_t n = 0; n < batch; ++n) {
      std::vector<float> background(16);
      for (auto& e : background) e = static_cast<float>(rng.normal());
      for (index_t v = 0; v < side * side * side; ++v) {
        // Sample 2 is fully active; the others hold a slab of activity in a constant background.
        const bool active = n == 2 || (v / (side * side) >= 4 && v / (side * side) < 6);
        in_mask[static_cast<std::size_t>(n * side * side * side + v)] = active;
        for (index_t c = 0; c < 16; ++c)
          x[static_cast<std::size_t>((n * side * side * side + v) * 16 + c)] =
              active ? static_cast<float>(rng.normal()) : background[static_cast<std::size_t>(c)];
      }
      kernels::conv_activity(in_mask.data() + n * side * side * side, side, side, side, 3, 1, pad,
                             out_mask.data() + n * out_side * out_side * out_side, out_side, out_side, out_side);
    }
    std::vector<float> y_ref(static_cast<std::size_t>(batch * g.out_size())), y(y_ref.size(), 5.0f);
    kernels::conv3d_forward_ref(g, x.data(), wt.data(), b.data(), y_ref.data(), batch);
    kernels::conv3d_forward_masked<32>(g, x.data(), wt.data(), b.data(), y.data(), batch, in_mask.data(), out_mask.data());
    CHECK(test::norm_relative_error(y, y_ref) <= 1e-5);  // summation order, as in the dense test above
    CHECK(test::max_relative_error(y, y_ref) <= 1e-3);
    // Winograd on the tiles with an active output; inactive outputs take the same background.
    std::vector<float> y_winograd(y.size(), 5.0f);
    kernels::winograd::forward_masked<16, 32>(g, x.data(), wt.data(), b.data(), y_winograd.data(), batch,
                                              in_mask.data(), out_mask.data());
    CHECK(max_error_over_scale(y_winograd, y_ref) <= 1e-5);
    index_t background_differs = 0;
    for (std::size_t i = 0; i < y.size(); ++i)
      background_differs += out_mask[i / 32] == 0 && y_winograd[i] != y[i];
    CHECK(background_differs == 0);
    index_t inactive = 0;
    for (auto m : out_mask) inactive += m == 0;
    CHECK(inactive > 0);  // the masked path really skipped something

    std::vector<float> dy(y.size());
    for (auto& e : dy) e = static_cast<float>(rng.normal());
    std::vector<float> dw_ref(wt.size()), dw(wt.size()), db_ref(32), db(32);
    kernels::conv3d_backward_weights_ref(g, x.data(), dy.data(), dw_ref.data(), db_ref.data(), batch);
    kernels::conv3d_backward_weights<16, 32>(g, x.data(), dy.data(), dw.data(), db.data(), batch, in_mask.data());
    CHECK(test::norm_relative_error(dw, dw_ref) <= 1e-5);
    CHECK(test::norm_relative_error(db, db_ref) <= 1e-5);
    // Winograd: windows without an active input skipped, x - background elsewhere, and the
    // background term at every tap.
    std::vector<float> dw_winograd(wt.size()), db_winograd(32);
    kernels::winograd::backward_weights<16, 32>(g, x.data(), dy.data(), dw_winograd.data(), db_winograd.data(), batch,
                                                in_mask.data());
    CHECK(max_error_over_scale(dw_winograd, dw_ref) <= 1e-5);
    CHECK(test::norm_relative_error(dw_winograd, dw_ref) <= 1e-5);
    CHECK(test::norm_relative_error(db_winograd, db_ref) <= 1e-5);
  }
}

#include "dvs/kernels/voxel_ops.hpp"

namespace {

template <index_t C>
void compare_voxel_ops(index_t count) {
  CAPTURE(C);
  CAPTURE(count);
  Rng rng(static_cast<std::uint64_t>(C * 1000 + count));
  const auto random = [&](index_t n, double offset) {
    std::vector<float> v(static_cast<std::size_t>(n));
    for (auto& e : v) e = static_cast<float>(offset + rng.normal());
    return v;
  };
  // A large common offset, as BatchNorm's moments see after a convolution with a big bias.
  const auto x = random(count * C, 20.0), dy = random(count * C, 0.0);
  const auto centred = random(count * C, 0.0);  // half positive, for PReLU
  const auto p1 = random(C, 0.0), p2 = random(C, 0.0), p3 = random(C, 0.0);
  // A float block sum errs by at most ~sum_block * 2^-24 of the sum of the terms' magnitudes
  // (sums that cancel are not relatively exact, in any order): judge against that bound.
  const double bound = static_cast<double>(kernels::sum_block) * 0x1p-24;
  const auto within = [&](const std::vector<double>& fast_sums, const std::vector<double>& ref_sums, index_t sums,
                          auto term) {
    for (index_t s = 0; s < sums; ++s)
      for (index_t c = 0; c < C; ++c) {
        double magnitude = 0.0;
        for (index_t v = 0; v < count; ++v) magnitude += std::fabs(term(s, v * C + c, c));
        const auto i = static_cast<std::size_t>(s * C + c);
        if (std::fabs(fast_sums[i] - ref_sums[i]) > bound * magnitude + 1e-30) return false;
      }
    return true;
  };
  std::vector<double> fast(2 * C), ref(2 * C);
  kernels::moments<C>(x.data(), count, p1.data(), fast.data());
  kernels::moments_ref<C>(x.data(), count, p1.data(), ref.data());
  CHECK(within(fast, ref, 2, [&](index_t s, index_t i, index_t c) {
    const double d = x[i] - p1[c];
    return s == 0 ? d : d * d;
  }));
  // Under a mask (every third voxel inactive): the active voxels' moments, against the reference
  // and against the unmasked reference of the same values with the inactive ones zeroed out.
  std::vector<kernels::mask_t> mask(static_cast<std::size_t>(count));
  for (index_t v = 0; v < count; ++v) mask[static_cast<std::size_t>(v)] = v % 3 == 1 ? 0 : 1;
  kernels::moments<C>(x.data(), count, p1.data(), fast.data(), mask.data());
  kernels::moments_ref<C>(x.data(), count, p1.data(), ref.data(), mask.data());
  const auto masked_term = [&](index_t s, index_t i, index_t c) {
    const double d = mask[static_cast<std::size_t>(i / C)] != 0 ? x[i] - p1[c] : 0.0;
    return s == 0 ? d : d * d;
  };
  CHECK(within(fast, ref, 2, masked_term));
  std::vector<double> by_hand(2 * C, 0.0);
  for (index_t i = 0; i < count * C; ++i)
    for (index_t s = 0; s < 2; ++s) by_hand[static_cast<std::size_t>(s * C + i % C)] += masked_term(s, i, i % C);
  CHECK(within(fast, by_hand, 2, masked_term));
  kernels::dy_moments<C>(x.data(), dy.data(), count, p1.data(), fast.data());
  kernels::dy_moments_ref<C>(x.data(), dy.data(), count, p1.data(), ref.data());
  CHECK(within(fast, ref, 2, [&](index_t s, index_t i, index_t c) { return s == 0 ? dy[i] : dy[i] * (x[i] - p1[c]); }));
  kernels::prelu_backward<C>(centred.data(), dy.data(), nullptr, count, p1.data(), fast.data(), false);
  kernels::prelu_backward_ref<C>(centred.data(), dy.data(), nullptr, count, p1.data(), ref.data(), false);
  CHECK(within(fast, ref, 1, [&](index_t, index_t i, index_t) { return dy[i] * centred[i]; }));
  kernels::sample_sums<C>(x.data(), nullptr, count, fast.data());
  kernels::sample_sums_ref<C>(x.data(), nullptr, count, ref.data());
  CHECK(within(fast, ref, 1, [&](index_t, index_t i, index_t) { return x[i]; }));
  kernels::sample_sums<C>(dy.data(), x.data(), count, fast.data());
  kernels::sample_sums_ref<C>(dy.data(), x.data(), count, ref.data());
  CHECK(within(fast, ref, 1, [&](index_t, index_t i, index_t) { return dy[i] * x[i]; }));

  // Element-wise passes, adding into a prefilled output and overwriting a NaN-filled one.
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (const bool overwrite : {false, true}) {
    CAPTURE(overwrite);
    std::vector<float> out(x.size(), overwrite ? nan : 0.5f), out_ref(x.size(), 0.5f);
    const auto expect_equal = [&] {
      if (overwrite)
        for (auto& v : out_ref) v -= 0.5f;
      // The reference went through 0.5 + v - 0.5: an ulp of 0.5 (6e-8) against the error's floor
      // of 1e-3 x the largest value makes ~1e-5 of rounding by itself (seen: 1.1e-5 with AVX2).
      CHECK(test::max_relative_error(out, out_ref) <= 3e-5);
      std::fill(out.begin(), out.end(), overwrite ? nan : 0.5f);
      std::fill(out_ref.begin(), out_ref.end(), 0.5f);
    };
    kernels::bn_input_gradient<C>(x.data(), dy.data(), out.data(), count, p1.data(), p2.data(), p3.data(), overwrite);
    kernels::bn_input_gradient_ref<C>(x.data(), dy.data(), out_ref.data(), count, p1.data(), p2.data(), p3.data(), false);
    expect_equal();
    kernels::prelu_backward<C>(centred.data(), dy.data(), out.data(), count, p1.data(), fast.data(), overwrite);
    kernels::prelu_backward_ref<C>(centred.data(), dy.data(), out_ref.data(), count, p1.data(), ref.data(), false);
    expect_equal();
    kernels::sample_scale<C>(x.data(), out.data(), count, p1.data(), p2.data(), overwrite);
    kernels::sample_scale_ref<C>(x.data(), out_ref.data(), count, p1.data(), p2.data(), false);
    expect_equal();
  }
  std::vector<float> y(x.size(), nan), y_ref(x.size());
  kernels::affine<C>(x.data(), y.data(), count, p1.data(), p2.data());
  kernels::channel_affine(x.data(), y_ref.data(), count, C, p1.data(), p2.data());
  CHECK(test::max_relative_error(y, y_ref) <= 1e-5);
  kernels::prelu<C>(centred.data(), y.data(), count, p1.data());
  kernels::prelu_ref<C>(centred.data(), y_ref.data(), count, p1.data());
  CHECK(test::max_relative_error(y, y_ref) <= 1e-6);
}

}  // namespace

TEST_CASE("per-voxel SIMD passes (BatchNorm, PReLU, SE) equal their references") {
  // Counts below, at and across the float block, and long enough to need the double total; a
  // count over kernels::parallel_grain runs threaded.
  for (const index_t count : {index_t{1}, index_t{63}, kernels::sum_block, index_t{1000}, index_t{100001}}) {
    compare_voxel_ops<32>(count);
    compare_voxel_ops<64>(count);
  }
  compare_voxel_ops<8>(777);     // narrower vectors
  compare_voxel_ops<1024>(16);   // the FC block's feature vectors
  compare_voxel_ops<5>(300);     // channels no vector tiles: the reference itself
}

namespace {

// Winograd F(2x2x2, 3x3x3) against the direct reference: y = b + conv, and y += conv.
// How it is judged: the transforms add and subtract up to 8 inputs and 27 products, so its
// rounding error is ~1e-6 of the tensor's scale (measured 4e-7 - 1.7e-6 on these shapes) where the
// direct sums reach ~1e-7. Outputs that cancel to under 1e-3 of the scale then differ by up to
// 4.5e-4 of themselves, so the element-wise test with a 1e-3 floor (max_relative_error) would
// need 1e-3; the checks are 1e-5 of the scale per element and 1e-5 in norm instead.
template <index_t In, index_t Out>
void compare_winograd(index_t batch, index_t d, index_t h, index_t w, index_t p) {
  CAPTURE(In);
  CAPTURE(Out);
  CAPTURE(p);
  CAPTURE(d);
  const kernels::ConvGeometry g{In, Out, d, h, w, d + 2 * p - 2, h + 2 * p - 2, w + 2 * p - 2, 3, 1, p};
  Rng rng(static_cast<std::uint64_t>(In * 17 + Out + d * 5 + p));
  const auto random = [&](index_t n) {
    std::vector<float> v(static_cast<std::size_t>(n));
    for (auto& e : v) e = static_cast<float>(rng.normal());
    return v;
  };
  const auto x = random(batch * g.in_size()), wt = random(27 * In * Out), b = random(Out);
  std::vector<float> y_ref(static_cast<std::size_t>(batch * g.out_size())), y(y_ref.size(), 9.0f);
  kernels::conv3d_forward_ref(g, x.data(), wt.data(), b.data(), y_ref.data(), batch);
  std::vector<float> u(static_cast<std::size_t>(kernels::winograd::points * In * Out));
  kernels::winograd::transform_kernel<In, Out>(wt.data(), u.data());
  kernels::winograd::conv3d<In, Out>(g, x.data(), u.data(), b.data(), y.data(), batch);
  CHECK(max_error_over_scale(y, y_ref) <= 1e-5);
  CHECK(test::norm_relative_error(y, y_ref) <= 1e-5);
  // accumulate: y += conv (no bias), onto what is there
  std::vector<float> y_acc(y_ref.size(), 0.25f);
  kernels::winograd::conv3d<In, Out>(g, x.data(), u.data(), b.data(), y_acc.data(), batch, true);
  for (std::size_t i = 0; i < y_acc.size(); ++i) y_acc[i] += b[i % static_cast<std::size_t>(Out)] - 0.25f;
  CHECK(max_error_over_scale(y_acc, y_ref) <= 1e-5);
  const auto dy = random(batch * g.out_size());
  // Weight and bias gradients, overwritten (both start as garbage).
  std::vector<float> dw_ref(wt.size()), db_ref(b.size()), dw(wt.size(), std::numeric_limits<float>::quiet_NaN()),
      db(b.size(), std::numeric_limits<float>::quiet_NaN());
  kernels::conv3d_backward_weights_ref(g, x.data(), dy.data(), dw_ref.data(), db_ref.data(), batch);
  kernels::winograd::backward_weights<In, Out>(g, x.data(), dy.data(), dw.data(), db.data(), batch);
  CHECK(max_error_over_scale(dw, dw_ref) <= 1e-5);
  CHECK(test::norm_relative_error(dw, dw_ref) <= 1e-5);
  // db: sums of batch x positions terms in float blocks, in another order than the reference.
  CHECK(test::norm_relative_error(db, db_ref) <= 1e-5);
  CHECK(test::max_relative_error(db, db_ref) <= 1e-4);
  if (p <= 2) {
    // The input gradient: dx += conv^T(dy, w), and dx = conv^T(dy, w) over garbage.
    std::vector<float> dx_ref(x.size(), 0.5f), dx(x.size(), 0.5f);
    kernels::conv3d_backward_data_ref(g, dy.data(), wt.data(), dx_ref.data(), batch);
    kernels::winograd::backward_data<In, Out>(g, dy.data(), wt.data(), dx.data(), batch);
    CHECK(max_error_over_scale(dx, dx_ref) <= 1e-5);
    std::vector<float> dx_written(x.size(), std::numeric_limits<float>::quiet_NaN());
    kernels::winograd::backward_data<In, Out>(g, dy.data(), wt.data(), dx_written.data(), batch, true);
    for (auto& v : dx_ref) v -= 0.5f;
    CHECK(max_error_over_scale(dx_written, dx_ref) <= 1e-5);
  }
}

}  // namespace

TEST_CASE("Winograd F(2x2x2, 3x3x3) equals the direct reference: paper shapes, padding, odd sizes") {
  compare_winograd<32, 32>(2, 8, 8, 8, 0);
  compare_winograd<32, 64>(2, 14, 14, 14, 0);  // conv3 of the paper
  compare_winograd<64, 64>(2, 12, 12, 12, 0);  // conv4
  compare_winograd<64, 32>(2, 10, 10, 10, 2);  // backward-data of conv3 as a forward (padding K - 1)
  compare_winograd<32, 32>(3, 7, 9, 6, 0);     // odd output sizes: partial tiles
  compare_winograd<16, 32>(2, 7, 8, 5, 1);     // padding 1, odd sizes
  compare_winograd<8, 16>(1, 5, 5, 5, 2);      // narrow channels (AVX2 / SSE widths)
}

TEST_CASE("SE's interleaved dot product in double equals the one-sum definition") {
  using SE = dvs::SELayer<dvs::Shape<1024, 1, 1, 1>, 0, 16>;
  dvs::Rng rng(31);
  for (const dvs::index_t n : {1, 7, 8, 9, 64, 1024, 1031}) {
    CAPTURE(n);
    std::vector<float> a(static_cast<std::size_t>(n)), b(a.size()), ints_a(a.size()), ints_b(a.size());
    for (std::size_t i = 0; i < a.size(); ++i) {
      a[i] = static_cast<float>(rng.normal());
      b[i] = static_cast<float>(rng.uniform(0.0, 3.0));
      ints_a[i] = static_cast<float>(static_cast<int>(i % 17) - 8);
      ints_b[i] = static_cast<float>(static_cast<int>(i % 5));
    }
    const double fast = SE::dot_in_double(a.data(), b.data(), n), ref = SE::dot_in_double_ref(a.data(), b.data(), n);
    double magnitude = 0.0;
    for (std::size_t i = 0; i < a.size(); ++i) magnitude += std::fabs(double{a[i]} * b[i]);
    CHECK(std::fabs(fast - ref) <= 1e-14 * magnitude);
    // Small integers: every partial sum is exact, so the two agree to the last bit.
    CHECK(SE::dot_in_double(ints_a.data(), ints_b.data(), n) == SE::dot_in_double_ref(ints_a.data(), ints_b.data(), n));
  }
}
