#pragma once
/// \file
/// train_network() / resume_training(): the paper's training loop, writing a run folder.
///
/// Per epoch e: the ClassBalancedSampler draws N centres per class, or a share following the
/// class sizes with `sampling_exponent` (a pure function of seed and e); batches of `batch_size` go through the Voxelizer (augmented; sample s of epoch e uses the
/// stream Rng(seed).split(e * epoch_length + s)) and Trainer::train_step (Adam); then the learning
/// rate decays, each validation cloud is classified with classify_cloud() and scored against its
/// labels (every original point), and the run folder is updated:
///
///     RUN/config.json                 the resolved TrainConfig
///     RUN/class_map.csv               the class map used (names, colours)
///     RUN/last.safetensors            network after the latest epoch (+ last.optimizer.safetensors)
///     RUN/best.safetensors            network of the best epoch (val mIoU; without validation: loss)
///     RUN/metrics.csv                 one row per epoch
///     RUN/state.json                  epochs done, network seed/step, Adam step, best, history
///
/// Every file is written atomically, state.json last. Resuming reads state.json and the `last`
/// files and continues at the next epoch, so a run stopped or killed at any moment continues from
/// its last finished epoch and ends with the same weights and metrics as an uninterrupted run of
/// the same seed and thread count (resume granularity: one epoch; the partial epoch is redone).
/// A kill between the checkpoint and state.json renames is detected (Adam's step count differs)
/// and reported, never silently mixed.
///
/// Data-parallel (`across`, e.g. MPI ranks through MpiReduction): every worker makes the same call
/// with the same config; worker r of R takes samples [B r / R, B (r + 1) / R) of each batch of B,
/// with the augmentation streams those samples have in one process, and the Trainer sums what one
/// process would compute (core/batch_reduction.hpp), so every worker holds the weights one process
/// would. Validation and the prior tuning classify over the workers too (ClassifyConfig::across).
/// Worker 0 alone writes the run folder (it must be one that every worker can read, to resume);
/// a resume may use any number of workers. A last batch of fewer samples than workers is skipped
/// (one process skips only a last batch of one).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "dvs/core/error.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/data/class_balanced_sampler.hpp"
#include "dvs/data/spatial_index.hpp"
#include "dvs/data/voxelizer.hpp"
#include "dvs/eval/confusion_matrix.hpp"
#include "dvs/io/atomic_file.hpp"
#include "dvs/io/json_integer.hpp"
#include "dvs/net/checkpoint.hpp"
#include "dvs/net/network.hpp"
#include "dvs/net/trainer.hpp"
#include "dvs/pipeline/classify_cloud.hpp"
#include "dvs/pipeline/prior_choice.hpp"
#include "dvs/pipeline/prior_tuning.hpp"
#include "dvs/pipeline/train_config.hpp"
#include "dvs/pipeline/training_set.hpp"

namespace dvs {

/// One row of metrics.csv.
struct EpochRecord {
  index_t epoch = 0;  ///< 1-based
  double loss = 0.0;  ///< mean training loss over the epoch's samples
  double train_accuracy = 0.0;
  double val_oa = std::numeric_limits<double>::quiet_NaN();    ///< NaN without validation
  double val_miou = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> val_iou;  ///< per class (NaN: absent)
  double seconds = 0.0;         ///< wall time of the epoch, validation included
  double samples_per_second = 0.0;  ///< training samples over the training part of the epoch
  double learning_rate = 0.0;       ///< the rate this epoch trained with
};

/// Where training stands, after each batch.
struct TrainProgress {
  index_t epoch = 0, epochs = 0;          ///< 1-based epoch, and the last one
  index_t samples_done = 0, samples = 0;  ///< in this epoch
  double loss = 0.0;                      ///< running mean over this epoch
  double samples_per_second = 0.0;
};

/// Optional callbacks of a training run.
struct TrainHooks {
  std::function<void(const TrainProgress&)> on_batch;
  std::function<void(const EpochRecord&)> on_epoch;
  /// Phase messages ("validating ...").
  std::function<void(const std::string&)> on_message;
  /// Asked after each saved epoch; true stops the run there (as a kill would, minus the partial epoch).
  std::function<bool(index_t epoch)> stop_after_epoch;
  /// Progress of validation classification (centres done, total).
  ClassifyProgress on_validation;
  /// Progress of the classification (validation files, else training files) that chooses the prior correction.
  ClassifyProgress on_prior_tuning;
};

struct TrainResult {
  index_t epochs_done = 0;
  bool finished = false;  ///< false when stop_after_epoch stopped it
  index_t best_epoch = 0;
  std::vector<EpochRecord> history;
  /// The prior correction recorded in the checkpoints when the run finished (ModelInfo's fields
  /// of the same names): f^prior_exponent, or with prior_adapt_exponent >= 0 adapted priors
  /// pi^prior_adapt_exponent (prior_exponent then the fixed correction of least regret, recorded beside). -1: not yet.
  double prior_exponent = -1.0;
  double prior_adapt_exponent = -1.0;
  /// How it was chosen, by the rule that chose it (the other stays empty, as both do for a fixed exponent).
  PriorTuning prior_tuning;  ///< prior_rule "miou"
  PriorChoice prior_choice;  ///< prior_rule "regret"
};

/// CSV header of metrics.csv for these class names.
inline std::string metrics_csv_header(const std::vector<std::string>& names) {
  std::string h = "epoch,loss,train_accuracy,val_oa,val_miou";
  for (const auto& n : names) h += ",iou_" + n;
  return h + ",seconds,samples_per_s,learning_rate\n";
}

DVS_INLINE std::string metrics_csv_row(const EpochRecord& r);
#if DVS_BODIES
DVS_INLINE std::string metrics_csv_row(const EpochRecord& r) {
  const auto num = [](double v) {
    if (std::isnan(v)) return std::string();
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.6g", v);
    return std::string(buf);
  };
  std::string row = std::to_string(r.epoch) + "," + num(r.loss) + "," + num(r.train_accuracy) + "," + num(r.val_oa) +
                    "," + num(r.val_miou);
  for (double v : r.val_iou) row += "," + num(v);
  return row + "," + num(r.seconds) + "," + num(r.samples_per_second) + "," + num(r.learning_rate) + "\n";
}
#endif  // DVS_BODIES

namespace detail {

inline nlohmann::json number_or_null(double v) { return std::isnan(v) ? nlohmann::json() : nlohmann::json(v); }
inline double number_from(const nlohmann::json& j) {
  return j.is_null() ? std::numeric_limits<double>::quiet_NaN() : j.get<double>();
}

DVS_INLINE nlohmann::json to_json(const EpochRecord& r);
#if DVS_BODIES
DVS_INLINE nlohmann::json to_json(const EpochRecord& r) {
  nlohmann::json iou = nlohmann::json::array();
  for (double v : r.val_iou) iou.push_back(number_or_null(v));
  return {{"epoch", r.epoch},
          {"loss", number_or_null(r.loss)},
          {"train_accuracy", number_or_null(r.train_accuracy)},
          {"val_oa", number_or_null(r.val_oa)},
          {"val_miou", number_or_null(r.val_miou)},
          {"val_iou", iou},
          {"seconds", r.seconds},
          {"samples_per_s", r.samples_per_second},
          {"learning_rate", r.learning_rate}};
}
#endif  // DVS_BODIES

DVS_INLINE EpochRecord epoch_from_json(const nlohmann::json& j);
#if DVS_BODIES
DVS_INLINE EpochRecord epoch_from_json(const nlohmann::json& j) {
  EpochRecord r;
  r.epoch = json_integer<index_t>(j.at("epoch"), "state.json history: epoch");
  r.loss = number_from(j.at("loss"));
  r.train_accuracy = number_from(j.at("train_accuracy"));
  r.val_oa = number_from(j.at("val_oa"));
  r.val_miou = number_from(j.at("val_miou"));
  for (const auto& v : j.at("val_iou")) r.val_iou.push_back(number_from(v));
  r.seconds = j.at("seconds").get<double>();
  r.samples_per_second = j.at("samples_per_s").get<double>();
  r.learning_rate = j.at("learning_rate").get<double>();
  return r;
}
#endif  // DVS_BODIES

inline void write_text_atomically(const std::string& path, const std::string& text) {
  AtomicFile file(path);
  file.write(text);
  file.commit();
}

/// A labelled validation cloud and its training classes.
struct ValidationCloud {
  std::string path;
  PointCloud cloud;
  std::vector<std::int32_t> truth;
};

template <class Arch>
TrainResult run_training(const TrainConfig& config, const std::string& run_dir, const TrainHooks& hooks, bool resume,
                         const BatchReduction* across) {
  namespace fs = std::filesystem;
  using Clock = std::chrono::steady_clock;
  config.check();
  if (across != nullptr && across->workers() < 2) across = nullptr;
  const bool writer = across == nullptr || across->rank() == 0;  // writes the run folder
  const index_t workers = across != nullptr ? across->workers() : 1, rank = across != nullptr ? across->rank() : 0;
  if (workers > config.batch_size)
    fail("train_network", std::to_string(workers) + " workers for batches of " + std::to_string(config.batch_size) +
                              " samples: every worker needs at least one sample of each batch");
  // Worker 0 has written what the others read next (a collective is a barrier).
  const auto written = [&] {
    if (across == nullptr) return;
    double token = 0.0;
    across->sum(std::span<double>(&token, 1));
  };
  const ClassMap map = resolve_class_map(config.class_map);
  Network<Arch> net = make_network<Arch>(map.num_classes(), config.seed);
  net.set_recompute(!config.keep_activations);
  if (!config.model.empty() && !net.info().model_type.empty() && config.model != net.info().model_type)
    fail("train_network", "config names model '" + config.model + "' but the network is " + net.info().model_type);
  net.info().class_names = map.names();
  net.info().asprs_codes.assign(map.asprs_codes().begin(), map.asprs_codes().end());
  if (!config.voxel_sizes.empty()) {
    if (static_cast<index_t>(config.voxel_sizes.size()) != Network<Arch>::num_scales)
      fail("train_network", std::to_string(config.voxel_sizes.size()) + " voxel sizes for a model of " +
                                std::to_string(Network<Arch>::num_scales) + " scales");
    net.info().voxel_sizes = config.voxel_sizes;
  }
  if (static_cast<index_t>(net.info().voxel_sizes.size()) != Network<Arch>::num_scales)
    fail("train_network", "the model has no default voxel sizes; set voxel_sizes");

  AdamConfig adam;
  adam.learning_rate = config.learning_rate;
  adam.decay = config.lr_decay;
  adam.eps = config.adam_epsilon;
  Trainer<Arch> trainer(net, adam);
  net.set_batch_reduction(across);

  const std::string state_path = run_dir + "/state.json";
  const std::string last_path = run_dir + "/last.safetensors", last_opt_path = run_dir + "/last.optimizer.safetensors";
  const std::string best_path = run_dir + "/best.safetensors";
  TrainResult result;
  double best_score = -std::numeric_limits<double>::infinity();
  if (resume) {
    const nlohmann::json state = read_json_file(state_path);
    try {
      result.epochs_done = json_integer<index_t>(state.at("epochs_done"), state_path + ": epochs_done");
      // Epochs still to train change the weights: the exponent is then chosen again at the end.
      if (state.contains("prior_exponent") && result.epochs_done >= config.epochs) {
        result.prior_exponent = state.at("prior_exponent").get<double>();
        if (state.contains("prior_adapt_exponent")) result.prior_adapt_exponent = state.at("prior_adapt_exponent").get<double>();
      }
      result.best_epoch = json_integer<index_t>(state.at("best_epoch"), state_path + ": best_epoch");
      best_score = state.at("best_score").is_null() ? best_score : state.at("best_score").get<double>();
      for (const auto& r : state.at("history")) result.history.push_back(epoch_from_json(r));
      load_checkpoint(net, last_path);
      load_optimizer(net, trainer.optimizer(), last_opt_path);
      net.set_seed(json_integer<std::uint64_t>(state.at("network_seed"), state_path + ": network_seed"));
      net.set_step(json_integer<std::uint64_t>(state.at("network_step"), state_path + ": network_step"));
      if (trainer.optimizer().steps() != json_integer<index_t>(state.at("adam_steps"), state_path + ": adam_steps"))
        fail(state_path, "does not match " + last_opt_path + " (the run was stopped while saving); "
                         "delete the run folder's last epoch files or start again");
    } catch (const nlohmann::json::exception& e) {
      fail(state_path, std::string("malformed run state: ") + e.what());
    }
  } else if (writer) {
    if (fs::exists(state_path))
      fail(run_dir, "already holds a training run; resume it or choose another folder");
    std::error_code ec;
    fs::create_directories(run_dir, ec);
    if (ec) fail(run_dir, "cannot create the run folder: " + ec.message());
    write_text_atomically(run_dir + "/config.json", to_json(config).dump(2) + "\n");
    write_text_atomically(run_dir + "/class_map.csv", map.to_csv());
  }
  if (result.epochs_done >= config.epochs && result.prior_exponent >= 0.0) {
    result.finished = true;
    return result;
  }

  const auto message = [&](const std::string& m) {
    if (hooks.on_message) hooks.on_message(m);
  };
  ReadOptions read_options;
  read_options.label_field = config.label_field;
  read_options.columns = config.columns;
  message("reading " + std::to_string(config.train_files.size()) + " training file(s)");
  const TrainingSet set = TrainingSet::load(config.train_files, map, read_options, config.subsample_cell, message);
  net.info().class_frequencies = set.class_point_frequencies();
  std::vector<ValidationCloud> validation;
  for (const auto& path : config.val_files) {
    ValidationCloud v{path, read_cloud(path, read_options), {}};
    if (!v.cloud.has_labels()) fail(path, "has no labels to validate against");
    v.truth = map_labels_reporting(map, v.cloud.labels, path, message);
    validation.push_back(std::move(v));
  }

  const ClassBalancedSampler sampler(set.classes, map.num_classes(), config.points_per_class, config.seed,
                                     config.sampling_exponent);
  for (const index_t c : sampler.empty_classes())
    message("class " + map.names()[static_cast<std::size_t>(c)] + " has no training point; it is skipped");
  if (config.sampling_exponent != 0.0) {
    char exponent[32];
    std::snprintf(exponent, sizeof exponent, "%g", config.sampling_exponent);
    std::string draws = std::string("centres per epoch (sampling exponent ") + exponent + "):";
    for (index_t c = 0; c < map.num_classes(); ++c)
      draws += " " + map.names()[static_cast<std::size_t>(c)] + " " + std::to_string(sampler.draws(c));
    message(draws);
  }
  if (config.augment && config.augmentation.sparsify) {
    char line[160];
    std::snprintf(line, sizeof line, "augmentation: sparsify, with probability %g a share of each neighbourhood's points "
                  "drawn log-uniformly in [%g, 1]", config.augmentation.sparsify_probability,
                  config.augmentation.sparsify_min_keep);
    message(line);
  }
  if (config.augment && config.augmentation.mix_probability > 0.0) {
    char line[200];
    std::snprintf(line, sizeof line, "augmentation: mix, with probability %g the surroundings of another training point "
                  "added to a neighbourhood, beyond %g m of its centre", config.augmentation.mix_probability,
                  config.augmentation.mix_clear_radius);
    message(line);
  }
  const std::vector<double>& sizes = net.info().voxel_sizes;
  VoxelizerConfig vc;
  vc.voxel_sizes.assign(sizes.begin(), sizes.end());
  vc.grid = net.info().grid_size;
  vc.augment = config.augment;
  vc.augmentation = config.augmentation;
  vc.seed = config.seed ^ 0xA5A5F00DULL;
  vc.threads = config.threads;
  const SpatialIndex index(set.positions, static_cast<float>(classify_margin(sizes, vc.grid, 0.0) / 2.0));
  const Voxelizer voxelizer(index, vc);

  ClassifyConfig cc;
  cc.cell = config.val_cell;
  cc.input_cell = config.subsample_cell;
  cc.threads = config.threads;
  cc.batch_size = config.batch_size;
  if (config.val_refine) {
    const double coarse = config.val_cell > 0.0 ? config.val_cell : *std::min_element(sizes.begin(), sizes.end());
    std::erase_if(cc.refine_cells, [&](double r) { return r >= coarse; });
  } else {
    cc.refine_cells.clear();
  }
  cc.across = across;

  const auto write_state = [&] {
    if (!writer) return;
    nlohmann::json history = nlohmann::json::array();
    for (const auto& r : result.history) history.push_back(to_json(r));
    nlohmann::json state = {{"epochs_done", result.epochs_done},
             {"network_seed", net.seed()},
             {"network_step", net.step()},
             {"adam_steps", trainer.optimizer().steps()},
             {"learning_rate", trainer.optimizer().learning_rate()},
             {"best_epoch", result.best_epoch},
             {"best_score", best_score},
             {"history", history}};
    if (result.prior_exponent >= 0.0) state["prior_exponent"] = result.prior_exponent;
    if (result.prior_adapt_exponent >= 0.0) state["prior_adapt_exponent"] = result.prior_adapt_exponent;
    write_text_atomically(state_path, state.dump(1) + "\n");
  };

  std::vector<float> grids;
  std::vector<std::int32_t> labels;
  for (index_t e = result.epochs_done; e < config.epochs; ++e) {
    const auto start = Clock::now();
    EpochRecord record;
    record.epoch = e + 1;
    record.learning_rate = trainer.optimizer().learning_rate();
    const std::vector<index_t> ids = sampler.epoch(static_cast<std::uint64_t>(e));
    const auto length = static_cast<index_t>(ids.size());
    double loss_sum = 0.0;
    index_t correct = 0, counted = 0;
    for (index_t b = 0; b < length; b += config.batch_size) {
      const index_t batch = std::min(config.batch_size, length - b);
      // BatchNorm needs two samples, and each worker one: a leftover waits for the next epoch's draw.
      if (batch < std::max<index_t>(2, workers)) break;
      const index_t first = b + batch * rank / workers, share = b + batch * (rank + 1) / workers - first;
      const std::span<const index_t> centres(ids.data() + first, static_cast<std::size_t>(share));
      grids.resize(static_cast<std::size_t>(voxelizer.output_size(share)));
      voxelizer.voxelize(centres, std::span<float>(grids), static_cast<std::uint64_t>(e * length + first));
      labels.resize(static_cast<std::size_t>(share));
      for (index_t n = 0; n < share; ++n) labels[static_cast<std::size_t>(n)] = set.classes[static_cast<std::size_t>(centres[n])];
      const float loss = trainer.train_step(grids.data(), labels.data(), share);
      loss_sum += static_cast<double>(loss) * static_cast<double>(trainer.last_counted());
      correct += trainer.last_correct();
      counted += trainer.last_counted();
      if (hooks.on_batch) {
        const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
        hooks.on_batch({e + 1, config.epochs, b + batch, length, loss_sum / static_cast<double>(std::max<index_t>(counted, 1)),
                        static_cast<double>(b + batch) / std::max(seconds, 1e-9)});
      }
    }
    const double train_seconds = std::chrono::duration<double>(Clock::now() - start).count();
    record.loss = loss_sum / static_cast<double>(std::max<index_t>(counted, 1));
    record.train_accuracy = static_cast<double>(correct) / static_cast<double>(std::max<index_t>(counted, 1));
    record.samples_per_second = static_cast<double>(counted) / std::max(train_seconds, 1e-9);
    trainer.optimizer().decay_learning_rate();

    if (!validation.empty()) {
      ConfusionMatrix cm(map.num_classes());
      for (const auto& v : validation) {
        message("validating on " + v.path);
        const Classification c = classify_cloud(net, v.cloud, cc, hooks.on_validation);
        cm.add(v.truth, c.classes);
      }
      record.val_oa = cm.overall_accuracy();
      record.val_miou = cm.mean_iou();
      for (index_t c = 0; c < map.num_classes(); ++c) record.val_iou.push_back(cm.present(c) ? cm.iou(c) : std::nan(""));
    } else {
      record.val_iou.assign(static_cast<std::size_t>(map.num_classes()), std::nan(""));
    }
    record.seconds = std::chrono::duration<double>(Clock::now() - start).count();
    result.history.push_back(record);
    result.epochs_done = e + 1;

    const double score = validation.empty() ? -record.loss : (std::isnan(record.val_miou) ? -1.0 : record.val_miou);
    const bool better = score > best_score;
    if (better) best_score = score, result.best_epoch = e + 1;
    if (writer) {
      save_checkpoint(net, last_path);
      save_optimizer(net, trainer.optimizer(), last_opt_path);
      if (better) save_checkpoint(net, best_path);
      std::string csv = metrics_csv_header(map.names());
      for (const auto& r : result.history) csv += metrics_csv_row(r);
      write_text_atomically(run_dir + "/metrics.csv", csv);
    }
    write_state();
    written();
    if (hooks.on_epoch) hooks.on_epoch(record);
    if (e + 1 < config.epochs && hooks.stop_after_epoch && hooks.stop_after_epoch(e + 1)) return result;
  }

  // The prior correction dvs classify applies by default, recorded in both checkpoints. A run
  // stopped during this step has no prior_exponent in state.json and does it again on resume.
  if (result.prior_exponent < 0.0) {
    const auto record_prior = [&](const std::string& path, double exponent, double adapt_exponent) {
      if (!writer) return;
      Network<Arch> saved = make_network<Arch>(map.num_classes(), config.seed);
      load_checkpoint(saved, path);
      saved.info().class_frequencies = net.info().class_frequencies;
      saved.info().prior_exponent = exponent;
      saved.info().prior_adapt_exponent = adapt_exponent;
      save_checkpoint(saved, path);
    };
    double exponent = config.prior_exponent, adapt_exponent = -1.0;
    if (exponent < 0.0) {
      ClassifyConfig tuning = cc;
      tuning.cell = config.prior_cell;
      // Validation files were not trained on, so their posteriors are those of a new scene. The
      // older rule, kept as it was, chooses on the training files.
      const bool on_validation = !config.val_files.empty() && config.prior_rule == "regret";
      const std::vector<std::string>& files = on_validation ? config.val_files : config.train_files;
      // The least regret is taken on the classification dvs classify makes by default: the cell
      // refined at the default cells finer than it (on Oakland's ah the choice differs without).
      tuning.refine_cells.clear();
      if (config.prior_rule == "regret") {
        tuning.refine_cells = ClassifyConfig{}.refine_cells;
        std::erase_if(tuning.refine_cells, [&](double r) { return r >= config.prior_cell; });
      }
      std::string refined;
      for (const double r : tuning.refine_cells) refined += (refined.empty() ? ", refined at " : " and ") + format_metres(r);
      const std::string rule = config.prior_rule == "miou" ? "the best mean IoU" : "the least regret over shifted class mixes";
      message("choosing the prior correction by " + rule + " on the " + std::to_string(files.size()) +
              (on_validation ? " validation" : " training") + " file(s), one centre per " + format_metres(config.prior_cell) +
              " cell" + refined);
      Network<Arch> best = make_network<Arch>(map.num_classes(), config.seed);
      load_checkpoint(best, best_path);
      if (config.prior_rule == "miou") {
        result.prior_tuning = choose_prior_exponent(best, files, read_options, map, net.info().class_frequencies, tuning,
                                                    hooks.on_prior_tuning);
        exponent = result.prior_tuning.chosen;
        message(format_prior_tuning(result.prior_tuning));
      } else {
        result.prior_choice = choose_prior_by_regret(best, files, read_options, map, net.info().class_frequencies, tuning,
                                                     hooks.on_prior_tuning);
        exponent = result.prior_choice.exponent;
        adapt_exponent = result.prior_choice.adapt_exponent;
        message(format_prior_choice(result.prior_choice));
      }
    }
    record_prior(best_path, exponent, adapt_exponent);
    record_prior(last_path, exponent, adapt_exponent);
    result.prior_exponent = exponent;
    result.prior_adapt_exponent = adapt_exponent;
    write_state();
  }
  result.finished = true;
  return result;
}

}  // namespace detail

/// Trains a new Network<Arch> as `config` says, writing the run folder `run_dir` (created; it must
/// not already hold a run). Returns when all epochs are done or stop_after_epoch says so.
/// With `across`, every worker makes this call and they train as one process (see the file comment).
template <class Arch>
TrainResult train_network(const TrainConfig& config, const std::string& run_dir, const TrainHooks& hooks = {},
                          const BatchReduction* across = nullptr) {
  return detail::run_training<Arch>(config, run_dir, hooks, false, across);
}

/// The config a run folder recorded. It records every setting, so one that lacks a setting was
/// written before the setting existed, and keeps the behaviour it was trained with: the prior
/// rule "miou" and validation without refinement.
inline TrainConfig read_run_config(const std::string& run_dir) {
  const std::string path = run_dir + "/config.json";
  const nlohmann::json recorded = read_json_file(path);
  TrainConfig config;
  if (recorded.is_object() && !recorded.contains("prior_rule")) config.prior_rule = "miou";
  if (recorded.is_object() && !recorded.contains("val_refine")) config.val_refine = false;
  update_from_json(config, recorded, path);
  return config;
}

/// Continues the run in `run_dir` from its last finished epoch, up to `epochs` in total
/// (0: the number its config.json says; a larger number extends the run). `lr_decay` > 0 sets a
/// new learning-rate factor per epoch from here on (the rate reached so far is kept; 0: keep the
/// run's), e.g. to decay the later epochs of a run trained at a constant rate. Changes are written
/// to config.json, and metrics.csv records every epoch's rate, so the run stays self-describing.
/// With `across`, every worker makes this call (any number of workers, whatever trained before).
template <class Arch>
TrainResult resume_training(const std::string& run_dir, const TrainHooks& hooks = {}, index_t epochs = 0,
                            double lr_decay = 0.0, const BatchReduction* across = nullptr) {
  TrainConfig config = read_run_config(run_dir);
  const TrainConfig recorded = config;
  if (epochs > 0) config.epochs = epochs;
  if (lr_decay != 0.0) config.lr_decay = lr_decay;
  // Every worker has read config.json before worker 0 writes it again.
  if (across != nullptr && across->workers() > 1) {
    double token = 0.0;
    across->sum(std::span<double>(&token, 1));
  }
  const bool writer = across == nullptr || across->rank() == 0;
  if (config.epochs != recorded.epochs || config.lr_decay != recorded.lr_decay) {
    config.check();
    if (writer) detail::write_text_atomically(run_dir + "/config.json", to_json(config).dump(2) + "\n");
  }
  return detail::run_training<Arch>(config, run_dir, hooks, true, across);
}

}  // namespace dvs
