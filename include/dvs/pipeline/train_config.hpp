#pragma once
/// \file
/// TrainConfig: every setting of a training run, with the paper's defaults, and its JSON form
/// (the `config.json` of a run folder, and the file `dvs train --config` reads).
///
/// JSON keys are the member names; a key the struct does not know is an error (a typo must not
/// silently fall back to a default). Unset keys keep their defaults, so a config file may list
/// only what it changes. The augmentation is the object "augmentation" with AugmentConfig's names.
#include <cmath>
#include <cstdint>
#include <fstream>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/data/augment.hpp"
#include "dvs/data/class_map.hpp"
#include "dvs/io/json_integer.hpp"

namespace dvs {

struct TrainConfig {
  /// "MS3_DVS", "MS1_DVS", "VoxNet" (or the model_type of a custom architecture).
  std::string model = "MS3_DVS";
  /// Built-in class map name (ClassMap::builtin_names()) or a CSV file.
  std::string class_map = "synthetic_street";
  std::vector<std::string> train_files;
  /// Validated after every epoch; none: no validation, `best` follows the training loss.
  std::vector<std::string> val_files;
  /// Label field / text column spec for reading the files (see ReadOptions); empty: defaults.
  std::string label_field;
  std::string columns;

  index_t epochs = 20;
  index_t points_per_class = 1000;  ///< N, centres per class and epoch (the paper: 1000)
  /// b: class c gets C*N*size_c^b / sum(size^b) of the epoch's centres; 0: N each (the paper),
  /// 1: the training set's frequencies (see ClassBalancedSampler).
  double sampling_exponent = 0.0;
  index_t batch_size = 16;
  double learning_rate = 1e-3;  ///< Adam
  /// Adam's epsilon (the paper: 1e-8). A larger one (1e-2) makes each step about lr * g / eps,
  /// linear in the gradient: how data-parallel runs are compared with one process to 1e-5.
  double adam_epsilon = 1e-8;
  double lr_decay = 1.0;        ///< learning rate multiplied by this after each epoch (1: none)
  bool augment = true;          ///< the paper's six augmentations, as set in `augmentation`
  /// Keep every layer's output for the backward pass instead of recomputing the per-voxel ones
  /// (Network::set_recompute(false)): the same weights, 2-15 % faster for MS3 (measured), 3-4x the memory.
  bool keep_activations = false;
  AugmentConfig augmentation{};
  double subsample_cell = 0.02;   ///< metres; training and input clouds are voxel-subsampled first (0: off)
  std::vector<double> voxel_sizes;  ///< metres per scale; empty: the model's own (MS3: 5, 10, 15 cm)
  /// Validation: one classified centre per cell of this size (0: the finest voxel size).
  double val_cell = 0.0;
  /// Validation refines near class boundaries at ClassifyConfig's default cells finer than
  /// val_cell, as dvs classify does by default (off: val_cell alone, the rule of runs before it).
  /// Why: on Oakland's ah, MS3_DVS after epochs 1 and 9 scored 73.1 and 72.7 mIoU at 1 m, 77.7
  /// and 81.2 refined; the best epoch by the coarse score is not the better network.
  bool val_refine = true;
  /// When training ends, the prior correction dvs classify applies by default is recorded in the
  /// checkpoints: a negative value chooses it by `prior_rule`; a value >= 0 records
  /// f^prior_exponent (0: none).
  double prior_exponent = -1.0;
  /// How a correction is chosen: "regret", the least regret over shifted class mixes among f^A
  /// and adapted priors (prior_choice.hpp), on the validation files when there are any, else on
  /// the training files; or "miou", the f^A of the best mean IoU on the training files
  /// (prior_tuning.hpp; the rule before, kept to reproduce older runs).
  std::string prior_rule = "regret";
  /// The cell of the classification that chooses the correction (metres; classify's default
  /// cell). With "regret" it is refined at ClassifyConfig's default cells finer than it, as
  /// dvs classify's default classification is.
  double prior_cell = 1.0;
  std::uint64_t seed = 1;
  int threads = 0;  ///< voxelizer worker threads; 0: DVS_THREADS when set, else all hardware threads

  /// Throws dvs::error naming the first setting out of range.
  void check() const;
};

#if DVS_BODIES
DVS_INLINE void TrainConfig::check() const {
  const auto bad = [](const std::string& what) { fail("TrainConfig", what); };
  if (train_files.empty()) bad("no training file");
  if (epochs < 1) bad("epochs must be at least 1");
  if (points_per_class < 1) bad("points_per_class must be at least 1");
  if (!(sampling_exponent >= 0.0 && sampling_exponent <= 1.0)) bad("sampling_exponent must lie in [0, 1]");
  if (batch_size < 2) bad("batch_size must be at least 2 (BatchNorm needs two samples)");
  if (!(learning_rate > 0.0)) bad("learning_rate must be positive");
  if (!(adam_epsilon > 0.0) || std::isinf(adam_epsilon)) bad("adam_epsilon must be positive");
  if (!(lr_decay > 0.0 && lr_decay <= 1.0)) bad("lr_decay must lie in (0, 1]");
  if (!(subsample_cell >= 0.0)) bad("subsample_cell must be non-negative");
  if (!(val_cell >= 0.0)) bad("val_cell must be non-negative");
  if (std::isnan(prior_exponent) || std::isinf(prior_exponent)) bad("prior_exponent must be a number");
  if (!(prior_cell > 0.0)) bad("prior_cell must be positive");
  if (prior_rule != "regret" && prior_rule != "miou") bad("prior_rule must be regret or miou, got '" + prior_rule + "'");
  for (double d : voxel_sizes)
    if (!(d > 0.0)) bad("voxel sizes must be positive");
  if (threads < 0) bad("threads must be non-negative");
  if (augment) augmentation.check();
}
#endif  // DVS_BODIES

DVS_INLINE nlohmann::json to_json(const AugmentConfig& a);
#if DVS_BODIES
DVS_INLINE nlohmann::json to_json(const AugmentConfig& a) {
  return {{"flip", a.flip},
          {"flip_probability", a.flip_probability},
          {"rotate", a.rotate},
          {"scale", a.scale},
          {"scale_min", a.scale_min},
          {"scale_max", a.scale_max},
          {"remove", a.remove},
          {"max_remove_fraction", a.max_remove_fraction},
          {"insert", a.insert},
          {"max_insert_fraction", a.max_insert_fraction},
          {"noise", a.noise},
          {"noise_sigma", a.noise_sigma},
          {"sparsify", a.sparsify},
          {"sparsify_probability", a.sparsify_probability},
          {"sparsify_min_keep", a.sparsify_min_keep},
          {"mix_probability", a.mix_probability},
          {"mix_clear_radius", a.mix_clear_radius}};
}
#endif  // DVS_BODIES

/// The config as JSON (every key written, so a run folder records what it really used).
DVS_INLINE nlohmann::json to_json(const TrainConfig& c);
#if DVS_BODIES
DVS_INLINE nlohmann::json to_json(const TrainConfig& c) {
  return {{"model", c.model},
          {"class_map", c.class_map},
          {"train_files", c.train_files},
          {"val_files", c.val_files},
          {"label_field", c.label_field},
          {"columns", c.columns},
          {"epochs", c.epochs},
          {"points_per_class", c.points_per_class},
          {"sampling_exponent", c.sampling_exponent},
          {"batch_size", c.batch_size},
          {"learning_rate", c.learning_rate},
          {"adam_epsilon", c.adam_epsilon},
          {"lr_decay", c.lr_decay},
          {"augment", c.augment},
          {"keep_activations", c.keep_activations},
          {"augmentation", to_json(c.augmentation)},
          {"subsample_cell", c.subsample_cell},
          {"voxel_sizes", c.voxel_sizes},
          {"val_cell", c.val_cell},
          {"val_refine", c.val_refine},
          {"prior_exponent", c.prior_exponent},
          {"prior_rule", c.prior_rule},
          {"prior_cell", c.prior_cell},
          {"seed", c.seed},
          {"threads", c.threads}};
}
#endif  // DVS_BODIES

namespace detail {

template <class T>
void read_key(const nlohmann::json& j, const char* key, T& value, const std::string& source) {
  if (!j.contains(key)) return;
  if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
    value = json_integer<T>(j.at(key), source + ": setting '" + key + "'");
    return;
  }
  try {
    value = j.at(key).get<T>();
  } catch (const nlohmann::json::exception&) {
    fail(source, std::string("setting '") + key + "' has the wrong type (" + j.at(key).dump() + ")");
  }
}

inline void check_keys(const nlohmann::json& j, const nlohmann::json& known, const std::string& source,
                       const std::string& prefix) {
  if (!j.is_object()) fail(source, (prefix.empty() ? std::string("the config") : prefix) + " must be a JSON object");
  for (const auto& item : j.items())
    if (!known.contains(item.key())) fail(source, "unknown setting '" + prefix + item.key() + "'");
}

}  // namespace detail

/// Updates `a` from a JSON object (missing keys keep their value); `source` names it in errors.
DVS_INLINE void update_from_json(AugmentConfig& a, const nlohmann::json& j, const std::string& source);
#if DVS_BODIES
DVS_INLINE void update_from_json(AugmentConfig& a, const nlohmann::json& j, const std::string& source) {
  detail::check_keys(j, to_json(a), source, "augmentation.");
  detail::read_key(j, "flip", a.flip, source);
  detail::read_key(j, "flip_probability", a.flip_probability, source);
  detail::read_key(j, "rotate", a.rotate, source);
  detail::read_key(j, "scale", a.scale, source);
  detail::read_key(j, "scale_min", a.scale_min, source);
  detail::read_key(j, "scale_max", a.scale_max, source);
  detail::read_key(j, "remove", a.remove, source);
  detail::read_key(j, "max_remove_fraction", a.max_remove_fraction, source);
  detail::read_key(j, "insert", a.insert, source);
  detail::read_key(j, "max_insert_fraction", a.max_insert_fraction, source);
  detail::read_key(j, "noise", a.noise, source);
  detail::read_key(j, "noise_sigma", a.noise_sigma, source);
  detail::read_key(j, "sparsify", a.sparsify, source);
  detail::read_key(j, "sparsify_probability", a.sparsify_probability, source);
  detail::read_key(j, "sparsify_min_keep", a.sparsify_min_keep, source);
  detail::read_key(j, "mix_probability", a.mix_probability, source);
  detail::read_key(j, "mix_clear_radius", a.mix_clear_radius, source);
}
#endif  // DVS_BODIES

/// Updates `c` from a JSON object (missing keys keep their value); unknown keys and wrong types
/// throw dvs::error naming `source` and the key.
DVS_INLINE void update_from_json(TrainConfig& c, const nlohmann::json& j, const std::string& source);
#if DVS_BODIES
DVS_INLINE void update_from_json(TrainConfig& c, const nlohmann::json& j, const std::string& source) {
  detail::check_keys(j, to_json(c), source, "");
  detail::read_key(j, "model", c.model, source);
  detail::read_key(j, "class_map", c.class_map, source);
  detail::read_key(j, "train_files", c.train_files, source);
  detail::read_key(j, "val_files", c.val_files, source);
  detail::read_key(j, "label_field", c.label_field, source);
  detail::read_key(j, "columns", c.columns, source);
  detail::read_key(j, "epochs", c.epochs, source);
  detail::read_key(j, "points_per_class", c.points_per_class, source);
  detail::read_key(j, "sampling_exponent", c.sampling_exponent, source);
  detail::read_key(j, "batch_size", c.batch_size, source);
  detail::read_key(j, "learning_rate", c.learning_rate, source);
  detail::read_key(j, "adam_epsilon", c.adam_epsilon, source);
  detail::read_key(j, "lr_decay", c.lr_decay, source);
  detail::read_key(j, "augment", c.augment, source);
  detail::read_key(j, "keep_activations", c.keep_activations, source);
  if (j.contains("augmentation")) update_from_json(c.augmentation, j.at("augmentation"), source);
  detail::read_key(j, "subsample_cell", c.subsample_cell, source);
  detail::read_key(j, "voxel_sizes", c.voxel_sizes, source);
  detail::read_key(j, "val_cell", c.val_cell, source);
  detail::read_key(j, "val_refine", c.val_refine, source);
  detail::read_key(j, "prior_exponent", c.prior_exponent, source);
  detail::read_key(j, "prior_rule", c.prior_rule, source);
  detail::read_key(j, "prior_cell", c.prior_cell, source);
  detail::read_key(j, "seed", c.seed, source);
  detail::read_key(j, "threads", c.threads, source);
}
#endif  // DVS_BODIES

/// Parses JSON text; errors name `source`. Every error of the JSON library is turned into
/// dvs::error, a number too large for a double (out_of_range, not a parse_error) included.
inline nlohmann::json parse_json_text(std::string_view text, const std::string& source) {
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    fail(source, std::string("not valid JSON: ") + e.what());
  }
}

/// Reads a JSON file into a JSON value; errors name the file.
inline nlohmann::json read_json_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open");
  std::stringstream text;
  text << in.rdbuf();
  return parse_json_text(text.str(), path);
}

/// The class map a config names: a built-in name (ClassMap::builtin_names()) or a CSV file
/// (ClassMap::resolve: neither is an error listing the built-in names).
inline ClassMap resolve_class_map(const std::string& name_or_path) { return ClassMap::resolve(name_or_path); }

/// Updates `c` from a JSON config file.
inline void update_from_json_file(TrainConfig& c, const std::string& path) {
  update_from_json(c, read_json_file(path), path);
}

}  // namespace dvs
