// dvs-forward --model M.safetensors --grids G.npy --out L.npy [--batch B]
// Reads occupancy grids shaped (N, K, n, n, n) (uint8 or float32; (N, n, n, n) also accepted for
// one scale), runs the checkpoint's network in evaluation mode and writes the logits (N, Nc) as
// float32 NPY. Grid axes follow PyTorch's D, H, W = x, y, z voxel indices.
#include <cstdio>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "dvs/io/npy.hpp"
#include "dvs/net/checkpoint.hpp"
#include "dvs/pipeline/model_dispatch.hpp"

int main(int argc, char** argv) {
  CLI::App app{"Run a dvs checkpoint on NPY occupancy grids and write the logits as NPY."};
  std::string model_path, grids_path, out_path;
  dvs::index_t batch = 16;
  app.add_option("--model", model_path, "checkpoint (.safetensors)")->required();
  app.add_option("--grids", grids_path, "grids, NPY (N, K, n, n, n), uint8 or float32")->required();
  app.add_option("--out", out_path, "logits, NPY (N, classes) float32")->required();
  app.add_option("--batch", batch, "samples per forward pass")->check(CLI::PositiveNumber);
  CLI11_PARSE(app, argc, argv);

  try {
    const auto checkpoint = dvs::SafetensorsFile::read(model_path);
    const dvs::ModelInfo info = dvs::read_model_info(checkpoint);
    const dvs::NpyArray grids = dvs::read_npy(grids_path);
    dvs::with_model(info.model_type, [&]<class Arch>(std::type_identity<Arch>) {
      using Net = dvs::Network<Arch>;
      constexpr dvs::index_t scales = Net::num_scales, n = Arch::in_shape::depth, voxels = Net::sample_size;
      static_assert(Arch::in_shape::channels == 1, "dvs-forward reads one input channel");
      const auto& s = grids.shape;
      const bool five = s.size() == 5 && s[1] == scales && s[2] == n && s[3] == n && s[4] == n;
      const bool four = scales == 1 && s.size() == 4 && s[1] == n && s[2] == n && s[3] == n;
      if (!five && !four)
        dvs::fail(grids_path, "grids have shape " + dvs::shape_text(s) + ", the model needs (N, " + std::to_string(scales) +
                                  ", " + std::to_string(n) + ", " + std::to_string(n) + ", " + std::to_string(n) + ")");
      if (grids.dtype != dvs::NpyDtype::u1 && grids.dtype != dvs::NpyDtype::f4)
        dvs::fail(grids_path, "grids must be uint8 or float32, not " + std::string(dvs::npy_dtype_name(grids.dtype)));
      Net net = dvs::load_network<Arch>(checkpoint);
      const dvs::index_t classes = net.num_classes();
      const dvs::index_t total = s[0];
      const std::vector<float> values = grids.to_float();
      std::vector<float> logits(static_cast<std::size_t>(total * classes));
      std::vector<float> chunk;
      for (dvs::index_t first = 0; first < total; first += batch) {
        const dvs::index_t count = std::min(batch, total - first);
        chunk.resize(static_cast<std::size_t>(scales * count * voxels));
        // (N, K, voxels) -> scale-major [K][count][voxels]
        for (dvs::index_t b = 0; b < count; ++b)
          for (dvs::index_t k = 0; k < scales; ++k)
            std::copy_n(values.begin() + ((first + b) * scales + k) * voxels, voxels,
                        chunk.begin() + (k * count + b) * voxels);
        const float* out = net.forward(chunk.data(), count, dvs::Mode::eval);
        std::copy_n(out, count * classes, logits.begin() + first * classes);
      }
      dvs::write_npy<float>(out_path, logits, {total, classes});
    });
  } catch (const dvs::error& e) {
    std::fprintf(stderr, "dvs-forward: %s\n", e.what());
    return 1;
  }
  return 0;
}
