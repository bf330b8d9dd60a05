// MS3_DVS on Eigen tensors: grids of shape (N, scales, x, y, z) in, (N, classes) probabilities
// out, with no reordering by hand (dvs/net/eigen_tensor.hpp).
#include <cstdio>

#include <dvs/net/eigen_tensor.hpp>
#include <dvs/net/models.hpp>

int main() {
  const int classes = 4, samples = 6, n = 32;
  dvs::Network<dvs::MS3_DVS> net(classes, /*seed=*/1);
  dvs::Trainer<dvs::MS3_DVS> trainer(net);

  // Three occupancy grids (5, 10, 15 cm) per sample: sample i holds a vertical post of class
  // i % classes, whose height grows with the class and shrinks with the voxel size.
  Eigen::Tensor<float, 5, Eigen::RowMajor> grids(samples, 3, n, n, n);
  Eigen::Tensor<std::int32_t, 1> labels(samples);
  grids.setZero();
  for (int i = 0; i < samples; ++i) {
    labels(i) = i % classes;
    for (int s = 0; s < 3; ++s)
      for (int z = n / 2; z < n / 2 + (labels(i) + 1) * 4 / (s + 1); ++z) grids(i, s, n / 2, n / 2, z) = 1.0f;
  }

  float loss = 0.0f;
  for (int step = 0; step < 3; ++step) loss = dvs::train_step(trainer, grids, labels);  // one batch of 6
  // Inference in chunks of 4 (a large N never needs more than one chunk's memory), here through a
  // TensorMap, as over memory the caller owns. Evaluation uses BatchNorm's running statistics,
  // which 3 steps barely move: the classes are learnt only in a real run of thousands of steps.
  const dvs::GridTensorMap<float> view(grids.data(), grids.dimensions());
  const dvs::ClassTensor probabilities = dvs::predict(net, view, /*batch=*/4);
  const Eigen::Tensor<Eigen::Index, 1, Eigen::RowMajor> best = probabilities.argmax(1);
  const Eigen::Tensor<float, 1, Eigen::RowMajor> sums = probabilities.sum(Eigen::array<int, 1>{1});
  std::printf("loss after 3 steps %.3f\n", loss);
  bool ok = probabilities.dimension(0) == samples && probabilities.dimension(1) == classes;
  for (int i = 0; i < samples; ++i) {
    std::printf("sample %d: class %d, predicted %ld (p = %.4f)\n", i, labels(i), static_cast<long>(best(i)),
                probabilities(i, best(i)));
    ok = ok && sums(i) > 0.999f && sums(i) < 1.001f;
  }
  return ok ? 0 : 1;
}
