// Fast kernels against their plain references.
#include <doctest/doctest.h>

#include <vector>

#include "dvs/core/random.hpp"
#include "dvs/kernels/matmul.hpp"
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

namespace {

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
  CHECK(test::max_relative_error(y, y_ref) <= 1e-4);

  std::vector<float> dx_ref(x.size(), 0.5f), dx(x.size(), 0.5f);  // both add into what is there
  kernels::conv3d_backward_data_ref(g, dy.data(), wt.data(), dx_ref.data(), batch);
  kernels::conv3d_backward_data<In, Out>(g, dy.data(), wt.data(), dx.data(), batch);
  // The reference sums each input gradient in double, the kernel in float in another order.
  CHECK(test::norm_relative_error(dx, dx_ref) <= 1e-5);
  CHECK(test::max_relative_error(dx, dx_ref) <= 1e-3);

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
    CHECK(test::max_relative_error(y, y_ref) <= 1e-4);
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
  }
}
