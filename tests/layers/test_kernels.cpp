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
