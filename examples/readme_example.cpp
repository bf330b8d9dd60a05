// The README's example: a network is a type, its shapes are checked by the compiler.
#include <cstdio>
#include <vector>

#include <dvs/dvs.hpp>

// A small one-scale network; Sequential binds every layer to its input shape at compile time.
using Small = dvs::Sequential<dvs::Input<1, 16, 16, 16>,            // one occupancy channel, 16^3
                              dvs::Conv<8, 3>, dvs::BatchNorm, dvs::PReLU, dvs::SE<4>,  // -> 8 x 14^3
                              dvs::MaxPool<2>,                      // -> 8 x 7^3
                              dvs::FC<4>>;                          // -> 4 logits
static_assert(std::is_same_v<Small::layer<4>::out_shape, dvs::Shape<8, 7, 7, 7>>);
static_assert(std::is_same_v<Small::out_shape, dvs::Shape<4, 1, 1, 1>>);

// The paper's network: three scales of 32^3 grids at 5, 10 and 15 cm; the class count is a
// run-time value (dvs::Network<dvs::MS3_DVS> net(/*classes=*/9, /*seed=*/1)).
static_assert(dvs::MS3_DVS::num_scales == 3);
static_assert(dvs::MS3_DVS::extractor::layer<17>::out_shape::size == 8000);  // 64 x 5^3 before FC(1024)

int main() {
  dvs::Network<Small> net(/*seed=*/1);
  dvs::Trainer<Small> trainer(net);  // Adam, lr 1e-3, cross-entropy
  const dvs::index_t batch = 8;
  std::vector<float> grids(batch * Small::in_shape::size, 0.0f);  // [scale][sample][x][y][z]
  std::vector<std::int32_t> labels(batch);
  for (dvs::index_t n = 0; n < batch; ++n) {
    labels[n] = static_cast<std::int32_t>(n % 4);
    for (dvs::index_t z = 0; z < 16; z += 4 - labels[n]) grids[n * 4096 + (8 * 16 + 8) * 16 + z] = 1.0f;
  }
  float loss = 0.0f;
  for (int step = 0; step < 20; ++step) loss = trainer.train_step(grids.data(), labels.data(), batch);
  const std::vector<float> probabilities = net.predict(grids.data(), batch);
  std::printf("loss after 20 steps %.3f, P(class 0 | sample 0) = %.3f\n", loss, probabilities[0]);
  return loss < 1.0f ? 0 : 1;
}
