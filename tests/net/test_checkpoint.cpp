// Checkpoints: round trips, files written by PyTorch's side, and clear errors for every kind of
// broken or mismatched file, with the network left untouched.
#include <doctest/doctest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "dvs/net/checkpoint.hpp"
#include "dvs/net/trainer.hpp"
#include "support/error_message.hpp"
#include "support/fixture.hpp"
#include "support/temp_dir.hpp"
#include "tiny_models.hpp"

using namespace dvs;
using namespace dvs::test;
namespace fs = std::filesystem;

namespace {


std::vector<float> random_grids(index_t count, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<float> g(static_cast<std::size_t>(count));
  for (auto& v : g) v = rng.bernoulli(0.15) ? 1.0f : 0.0f;
  return g;
}

template <class Arch>
void train_a_little(Network<Arch>& net, int steps) {
  Trainer<Arch> trainer(net);
  const index_t batch = 4;
  const auto grids = random_grids(Arch::num_scales * batch * Arch::in_shape::size, 5);
  const std::vector<std::int32_t> labels{0, 1, 2, 1};
  for (int s = 0; s < steps; ++s) trainer.train_step(grids.data(), labels.data(), batch);
}


}  // namespace

TEST_CASE("a checkpoint round trip restores parameters, running statistics, model info and predictions") {
  TempDir dir;
  Network<TinyMS2> net(tiny_classes, 11);
  train_a_little(net, 2);
  net.info().class_names = {"ground", "building", "pole"};
  net.info().voxel_sizes = {0.05, 0.10};
  net.info().asprs_codes = {2, 6, 15};
  save_checkpoint(net, dir / "tiny.safetensors");

  Network<TinyMS2> loaded(tiny_classes, 99);
  load_checkpoint(loaded, dir / "tiny.safetensors");
  CHECK(std::equal(net.parameters().begin(), net.parameters().end(), loaded.parameters().begin()));
  CHECK(std::equal(net.state().begin(), net.state().end(), loaded.state().begin()));
  CHECK(loaded.info().class_names == net.info().class_names);
  CHECK(loaded.info().voxel_sizes == net.info().voxel_sizes);
  CHECK(loaded.info().asprs_codes == std::vector<int>{2, 6, 15});
  CHECK(loaded.info().model_type == "MSK_DVS");
  CHECK(loaded.info().grid_size == 20);

  const auto grids = random_grids(2 * 3 * TinyMS2::in_shape::size, 8);
  CHECK(net.predict(grids.data(), 3) == loaded.predict(grids.data(), 3));

  // Nothing recorded about the priors reads back as nothing; recorded values read back exactly.
  CHECK(loaded.info().class_frequencies.empty());
  CHECK(loaded.info().prior_exponent < 0.0);
  CHECK(loaded.info().prior_adapt_exponent < 0.0);
  net.info().class_frequencies = {0.7, 0.25, 0.05};
  net.info().prior_exponent = 0.9;
  net.info().prior_adapt_exponent = 0.5;
  save_checkpoint(net, dir / "prior.safetensors");
  const ModelInfo prior = read_model_info(SafetensorsFile::read(dir / "prior.safetensors"));
  CHECK(prior.class_frequencies == net.info().class_frequencies);
  CHECK(prior.prior_exponent == 0.9);
  CHECK(prior.prior_adapt_exponent == 0.5);
  fs::remove(dir / "prior.safetensors");

  // The checkpoint sizes a network of its class count.
  const Network<TinyMS2> sized = load_network<TinyMS2>(SafetensorsFile::read(dir / "tiny.safetensors"));
  CHECK(sized.num_classes() == 3);
  CHECK(std::equal(net.parameters().begin(), net.parameters().end(), sized.parameters().begin()));

  const auto file = SafetensorsFile::read(dir / "tiny.safetensors");
  CHECK(file.meta("dvs_version") == version_string);
  CHECK(file.meta("num_classes") == "3");
  CHECK(file.entry("scale1.block5.fc.weight").shape == std::vector<index_t>{16, 64});
  CHECK(file.entry("scale0.block1.conv.weight").shape == std::vector<index_t>{4, 1, 3, 3, 3});
  CHECK(file.entry("classifier.weight").shape == std::vector<index_t>{3, 32});
  // No temporary file is left beside it.
  index_t files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++files;
  CHECK(files == 1);
}

TEST_CASE("a checkpoint written by tools/torch_reference.py loads, names and shapes agree") {
  Network<TinyMS2> net(tiny_classes, 1);
  load_checkpoint(net, std::string(DVS_TEST_DATA) + "/fixtures/ckpt_tiny_ms2.safetensors");
  CHECK(net.info().class_names == std::vector<std::string>{"ground", "building", "pole"});
  CHECK(net.info().voxel_sizes == std::vector<double>{0.05, 0.1});
  CHECK(net.info().asprs_codes.empty());  // written before asprs_codes existed
  const auto file = SafetensorsFile::read(std::string(DVS_TEST_DATA) + "/fixtures/ckpt_tiny_ms2.safetensors");
  for (const auto& t : net.tensors())
    CHECK_MESSAGE(torch_tensor(t, t.is_state ? net.state().data() : net.parameters().data()) == file.floats(t.name), t.name);
}

TEST_CASE("broken and mismatched checkpoints are clear errors and leave the network untouched") {
  TempDir dir;
  Network<TinyMS2> source(tiny_classes, 3);
  const std::string good = dir / "good.safetensors";
  save_checkpoint(source, good);
  Network<TinyMS2> target(tiny_classes, 4);
  const std::vector<float> before(target.parameters().begin(), target.parameters().end());
  const auto expect_error = [&](const std::string& path, const std::string& fragment) {
    CAPTURE(fragment);
    const std::string message = error_message([&] { load_checkpoint(target, path); });
    CHECK_MESSAGE(message.find(path) != std::string::npos, message);
    CHECK_MESSAGE(message.find(fragment) != std::string::npos, message);
    CHECK(std::equal(before.begin(), before.end(), target.parameters().begin()));
  };

  expect_error(dir / "missing.safetensors", "cannot open");

  const auto bytes = [&] {
    std::ifstream in(good, std::ios::binary);
    return std::vector<char>(std::istreambuf_iterator<char>(in), {});
  }();
  const auto write = [&](const std::string& name, const std::vector<char>& data) {
    std::ofstream out(dir / name, std::ios::binary);
    out.write(data.data(), static_cast<std::streamsize>(data.size()));
    return dir / name;
  };
  expect_error(write("truncated.safetensors", std::vector<char>(bytes.begin(), bytes.begin() + bytes.size() / 2)),
               "outside the data block");
  expect_error(write("tiny.safetensors", std::vector<char>(bytes.begin(), bytes.begin() + 5)), "too short");
  std::vector<char> bad_length = bytes;
  bad_length[6] = 0x7f;
  expect_error(write("bad_length.safetensors", bad_length), "header length");
  std::vector<char> garbage = bytes;
  for (int i = 8; i < 40; ++i) garbage[static_cast<std::size_t>(i)] = '#';
  expect_error(write("garbage.safetensors", garbage), "not valid JSON");

  Network<BasicVoxNet<20, 4, 8>> other_type(tiny_classes, 1);
  save_checkpoint(other_type, dir / "voxnet.safetensors");
  expect_error(dir / "voxnet.safetensors", "holds a VoxNet model");

  Network<TinyMS2> other_classes(4, 1);
  save_checkpoint(other_classes, dir / "classes.safetensors");
  expect_error(dir / "classes.safetensors", "4 classes");

  // Edit one tensor at a time: missing, misshapen, wrong dtype, unexpected.
  const auto rewrite = [&](const std::string& name, const std::function<void(SafetensorsWriter&, const std::string&,
                                                                              const SafetensorsEntry&)>& edit) {
    const auto file = SafetensorsFile::read(good);
    SafetensorsWriter w;
    for (const auto& [key, value] : file.metadata()) w.set_metadata(key, value);
    for (const auto& [tensor, e] : file.entries()) {
      if (tensor == "scale1.block3.conv.weight") {
        edit(w, tensor, e);
        continue;
      }
      const auto b = file.bytes(tensor);
      w.add(tensor, e.dtype, e.shape, b.data(), b.size());
    }
    w.write(dir / name);
    return dir / name;
  };
  expect_error(rewrite("dropped.safetensors", [](auto&, auto&, auto&) {}), "missing tensor 'scale1.block3.conv.weight'");
  expect_error(rewrite("shape.safetensors",
                       [](SafetensorsWriter& w, const std::string& n, const SafetensorsEntry& e) {
                         std::vector<float> v(static_cast<std::size_t>(e.elements()));
                         w.add_floats(n, {e.shape[0], e.shape[1] * 27}, v);
                       }),
               "has shape [8, 108]");
  expect_error(rewrite("dtype.safetensors",
                       [](SafetensorsWriter& w, const std::string& n, const SafetensorsEntry& e) {
                         std::vector<std::int32_t> v(static_cast<std::size_t>(e.elements()));
                         w.add(n, "I32", e.shape, v.data(), v.size() * 4);
                       }),
               "dtype I32");
  expect_error(rewrite("extra.safetensors",
                       [](SafetensorsWriter& w, const std::string& n, const SafetensorsEntry& e) {
                         std::vector<float> v(static_cast<std::size_t>(e.elements()));
                         w.add_floats(n, e.shape, v);
                         w.add_floats("scale1.block3.conv.extra", {1}, std::vector<float>{1.0f});
                       }),
               "unexpected tensor 'scale1.block3.conv.extra'");
}

TEST_CASE("optimizer state round trip: a resumed run equals an uninterrupted one") {
  TempDir dir;
  const index_t batch = 4;
  const auto grids = random_grids(2 * batch * TinyMS2::in_shape::size, 21);
  const std::vector<std::int32_t> labels{2, 0, ignore_label, 1};

  Network<TinyMS2> straight(tiny_classes, 5);
  Trainer<TinyMS2> t1(straight);
  for (int s = 0; s < 4; ++s) t1.train_step(grids.data(), labels.data(), batch);

  Network<TinyMS2> first(tiny_classes, 5);
  Trainer<TinyMS2> t2(first);
  for (int s = 0; s < 2; ++s) t2.train_step(grids.data(), labels.data(), batch);
  save_checkpoint(first, dir / "run.safetensors");
  save_optimizer(first, t2.optimizer(), dir / "run.adam.safetensors");

  Network<TinyMS2> resumed(tiny_classes, 77);
  load_checkpoint(resumed, dir / "run.safetensors");
  resumed.set_seed(first.seed());
  resumed.set_step(first.step());
  Trainer<TinyMS2> t3(resumed);
  load_optimizer(resumed, t3.optimizer(), dir / "run.adam.safetensors");
  CHECK(t3.optimizer().steps() == 2);
  for (int s = 0; s < 2; ++s) t3.train_step(grids.data(), labels.data(), batch);
  CHECK(std::equal(straight.parameters().begin(), straight.parameters().end(), resumed.parameters().begin()));
  CHECK(std::equal(straight.state().begin(), straight.state().end(), resumed.state().begin()));

  const std::string message = error_message([&] { load_optimizer(resumed, t3.optimizer(), dir / "run.safetensors"); });
  CHECK(message.find("not a dvs optimizer file") != std::string::npos);
}
