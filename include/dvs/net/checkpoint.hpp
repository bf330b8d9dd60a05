#pragma once
/// \file
/// Checkpoints: a Network's tensors in a safetensors file, named and laid out as the PyTorch
/// module of the same network (see docs/interop.md), with `__metadata__` describing the model:
/// format, dvs_version, model_type, num_classes, class_names, voxel_sizes, grid_size,
/// input_channels, asprs_codes (the LAS classification of each class; absent from checkpoints
/// before it, which then read as empty: complete_asprs_codes gives them 64 + class), and where
/// training recorded them class_frequencies, prior_exponent and prior_adapt_exponent (the prior
/// correction dvs classify applies by default). Optimizer state goes in a file of its own (save_optimizer / load_optimizer),
/// with PyTorch's Adam names `exp_avg.<tensor>` / `exp_avg_sq.<tensor>`.
///
/// Writes are atomic. Loading checks everything before changing the network: a truncated,
/// corrupt or mismatched file (model type, class count, a missing, unexpected or misshapen
/// tensor, a wrong dtype) is a dvs::error naming the file and the first mismatch.
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "dvs/core/linkage.hpp"
#include "dvs/io/json_integer.hpp"
#include "dvs/io/safetensors.hpp"
#include "dvs/net/model_info.hpp"
#include "dvs/net/network.hpp"
#include "dvs/train/adam.hpp"

namespace dvs {

namespace detail {

inline index_t element_count(const std::vector<index_t>& shape) {
  index_t n = 1;
  for (auto d : shape) n *= d;
  return n;
}

/// Copies a tensor from dvs layout into PyTorch layout.
inline std::vector<float> to_torch_layout(const TensorInfo& t, const float* base) {
  std::vector<float> out(static_cast<std::size_t>(t.count));
  for (index_t i = 0; i < t.count; ++i)
    out[static_cast<std::size_t>(i)] = base[t.offset + (t.internal_index ? t.internal_index(i) : i)];
  return out;
}

inline void from_torch_layout(const TensorInfo& t, const std::vector<float>& torch_values, float* base) {
  for (index_t i = 0; i < t.count; ++i)
    base[t.offset + (t.internal_index ? t.internal_index(i) : i)] = torch_values[static_cast<std::size_t>(i)];
}

/// Checks that `file` holds exactly the tensors of `list` (with `prefix`), as F32 of the right
/// shapes; throws naming the first difference.
DVS_INLINE void check_tensor_set(const SafetensorsFile& file, const TensorList& list, const std::string& prefix);
#if DVS_BODIES
DVS_INLINE void check_tensor_set(const SafetensorsFile& file, const TensorList& list, const std::string& prefix) {
  std::set<std::string> expected;
  for (const auto& t : list) {
    const std::string name = prefix + t.name;
    expected.insert(name);
    if (!file.contains(name)) fail(file.path(), "missing tensor '" + name + "' (shape " + shape_text(t.torch_shape) + ")");
    const auto& e = file.entry(name);
    if (e.dtype != "F32") fail(file.path(), "tensor '" + name + "' has dtype " + e.dtype + ", expected F32");
    if (e.shape != t.torch_shape)
      fail(file.path(), "tensor '" + name + "' has shape " + shape_text(e.shape) + ", the network expects " + shape_text(t.torch_shape));
  }
  for (const auto& [name, e] : file.entries())
    if (name.rfind(prefix, 0) == 0 && expected.count(name) == 0)
      fail(file.path(), "unexpected tensor '" + name + "' (not part of this network)");
}
#endif  // DVS_BODIES

}  // namespace detail

/// Reads only the metadata of a checkpoint (for `dvs info` and for choosing the model type).
DVS_INLINE ModelInfo read_model_info(const SafetensorsFile& file);
#if DVS_BODIES
DVS_INLINE ModelInfo read_model_info(const SafetensorsFile& file) {
  ModelInfo info;
  if (file.meta("format") != "dvs-checkpoint")
    fail(file.path(), "not a dvs checkpoint (its __metadata__ lacks format = dvs-checkpoint)");
  info.model_type = file.meta("model_type");
  try {
    const auto names = nlohmann::json::parse(file.meta("class_names", "[]"));
    for (const auto& n : names) info.class_names.push_back(n.get<std::string>());
    const auto sizes = nlohmann::json::parse(file.meta("voxel_sizes", "[]"));
    for (const auto& s : sizes) info.voxel_sizes.push_back(s.get<double>());
    info.grid_size = std::stoll(file.meta("grid_size", "32"));
    info.input_channels = std::stoll(file.meta("input_channels", "1"));
    for (const auto& f : nlohmann::json::parse(file.meta("class_frequencies", "[]")))
      info.class_frequencies.push_back(f.get<double>());
    info.prior_exponent = std::stod(file.meta("prior_exponent", "-1"));
    info.prior_adapt_exponent = std::stod(file.meta("prior_adapt_exponent", "-1"));
    for (const auto& code : nlohmann::json::parse(file.meta("asprs_codes", "[]")))
      info.asprs_codes.push_back(json_integer<int>(code, file.path() + ": asprs_codes"));
  } catch (const std::exception& e) {
    fail(file.path(), std::string("malformed __metadata__: ") + e.what());
  }
  return info;
}
#endif  // DVS_BODIES

inline index_t read_num_classes(const SafetensorsFile& file) {
  try {
    return std::stoll(file.meta("num_classes", "-1"));
  } catch (const std::exception&) {
    fail(file.path(), "malformed __metadata__ num_classes '" + file.meta("num_classes") + "'");
  }
}

template <class Arch>
void save_checkpoint(const Network<Arch>& net, const std::string& path) {
  SafetensorsWriter writer;
  for (const auto& t : net.tensors()) {
    const auto values = detail::to_torch_layout(t, t.is_state ? net.state().data() : net.parameters().data());
    writer.add_floats(t.name, t.torch_shape, values);
  }
  const ModelInfo& info = net.info();
  writer.set_metadata("format", "dvs-checkpoint");
  writer.set_metadata("dvs_version", version_string);
  writer.set_metadata("model_type", info.model_type);
  writer.set_metadata("num_classes", std::to_string(net.num_classes()));
  writer.set_metadata("class_names", nlohmann::json(info.class_names).dump());
  writer.set_metadata("voxel_sizes", nlohmann::json(info.voxel_sizes).dump());
  writer.set_metadata("grid_size", std::to_string(info.grid_size));
  writer.set_metadata("input_channels", std::to_string(info.input_channels));
  if (!info.class_frequencies.empty()) writer.set_metadata("class_frequencies", nlohmann::json(info.class_frequencies).dump());
  if (info.prior_exponent >= 0.0) writer.set_metadata("prior_exponent", nlohmann::json(info.prior_exponent).dump());
  if (info.prior_adapt_exponent >= 0.0)
    writer.set_metadata("prior_adapt_exponent", nlohmann::json(info.prior_adapt_exponent).dump());
  if (!info.asprs_codes.empty()) writer.set_metadata("asprs_codes", nlohmann::json(info.asprs_codes).dump());
  writer.write(path);
}

/// Loads weights, state and model info; the network is untouched if anything does not match.
template <class Arch>
void load_checkpoint(Network<Arch>& net, const SafetensorsFile& file) {
  const std::string& path = file.path();
  const ModelInfo info = read_model_info(file);
  if (!net.info().model_type.empty() && !info.model_type.empty() && info.model_type != net.info().model_type)
    fail(path, "holds a " + info.model_type + " model, expected " + net.info().model_type);
  const index_t classes = read_num_classes(file);
  if (classes != net.num_classes())
    fail(path, "holds a model with " + std::to_string(classes) + " classes, expected " +
                   std::to_string(net.num_classes()));
  if (info.grid_size != Arch::in_shape::depth)
    fail(path, "holds a model for " + std::to_string(info.grid_size) + "^3 grids, expected " +
                   std::to_string(Arch::in_shape::depth) + "^3");
  if (!info.voxel_sizes.empty() && static_cast<index_t>(info.voxel_sizes.size()) != Network<Arch>::num_scales)
    fail(path, "lists " + std::to_string(info.voxel_sizes.size()) + " voxel sizes for a model of " +
                   std::to_string(Network<Arch>::num_scales) + " scales");
  const TensorList list = net.tensors();
  detail::check_tensor_set(file, list, "");
  for (const auto& t : list)
    detail::from_torch_layout(t, file.floats(t.name), t.is_state ? net.state().data() : net.parameters().data());
  const std::string type = net.info().model_type;
  net.info() = info;
  if (net.info().model_type.empty()) net.info().model_type = type;
}

template <class Arch>
void load_checkpoint(Network<Arch>& net, const std::string& path) {
  load_checkpoint(net, SafetensorsFile::read(path));
}

/// A network of the checkpoint's class count with its weights, state and model info (for the
/// models whose class count is a run-time value).
template <class Arch>
  requires Network<Arch>::runtime_classes
Network<Arch> load_network(const SafetensorsFile& file) {
  const index_t classes = read_num_classes(file);
  if (classes < 1) fail(file.path(), "__metadata__ num_classes is missing or below 1");
  Network<Arch> net(classes, 1);
  load_checkpoint(net, file);
  return net;
}

/// Adam's moments in PyTorch's names and layouts, plus its step count and learning rate.
template <class Arch>
void save_optimizer(const Network<Arch>& net, const Adam& adam, const std::string& path) {
  SafetensorsWriter writer;
  for (const auto& t : net.tensors()) {
    if (t.is_state) continue;
    writer.add_floats("exp_avg." + t.name, t.torch_shape, detail::to_torch_layout(t, adam.first_moment().data()));
    writer.add_floats("exp_avg_sq." + t.name, t.torch_shape, detail::to_torch_layout(t, adam.second_moment().data()));
  }
  writer.set_metadata("format", "dvs-optimizer");
  writer.set_metadata("optimizer", "Adam");
  writer.set_metadata("step", std::to_string(adam.steps()));
  char lr[64];
  std::snprintf(lr, sizeof lr, "%.17g", adam.learning_rate());
  writer.set_metadata("learning_rate", lr);
  writer.write(path);
}

template <class Arch>
void load_optimizer(const Network<Arch>& net, Adam& adam, const std::string& path) {
  const SafetensorsFile file = SafetensorsFile::read(path);
  if (file.meta("format") != "dvs-optimizer") fail(path, "not a dvs optimizer file (format = dvs-optimizer expected)");
  TensorList trainable;
  for (const auto& t : net.tensors())
    if (!t.is_state) trainable.push_back(t);
  detail::check_tensor_set(file, trainable, "exp_avg.");
  detail::check_tensor_set(file, trainable, "exp_avg_sq.");
  index_t steps = 0;
  double lr = 0.0;
  try {
    steps = std::stoll(file.meta("step"));
    lr = std::stod(file.meta("learning_rate"));
  } catch (const std::exception&) {
    fail(path, "malformed step or learning_rate in __metadata__");
  }
  for (const auto& t : trainable) {
    detail::from_torch_layout(t, file.floats("exp_avg." + t.name), adam.first_moment().data());
    detail::from_torch_layout(t, file.floats("exp_avg_sq." + t.name), adam.second_moment().data());
  }
  adam.set_steps(steps);
  adam.set_learning_rate(lr);
}

}  // namespace dvs
