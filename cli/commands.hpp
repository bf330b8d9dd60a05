#pragma once
// The subcommands of the `dvs` program. Each returns the exit status and throws dvs::error (or
// std::exception) on failure; main() turns those into one line on stderr and exit status 1.
// train, classify and forward are in model_commands.cpp, the one file that instantiates every ready-made
// model (with_model); the rest are in main.cpp.
#include <string>
#include <vector>

#include "dvs/io/read_cloud.hpp"
#include "dvs/pipeline/classify_cloud.hpp"
#include "dvs/pipeline/train_config.hpp"

namespace dvs_cli {

struct TrainCommand {
  dvs::TrainConfig config;
  std::string out_dir;
  std::string resume_dir;  ///< non-empty: resume this run (config from its config.json)
  dvs::index_t resume_epochs = 0;  ///< with resume: new total of epochs (0: keep)
  double resume_lr_decay = 0.0;   ///< with resume: new learning-rate factor per epoch (0: keep)
  dvs::index_t stop_after = 0;     ///< stop after this epoch (as an interruption would); 0: never
};

struct ClassifyCommand {
  std::string checkpoint, input, output;
  std::string png;        ///< top view, empty: none
  std::string profile;    ///< JSON of where the time went (classify_profile), empty: none
  bool colour = false;    ///< add red/green/blue per class
  bool probabilities = false;  ///< add the network's probability of every class (probability_field)
  /// Prior correction with the checkpoint's class frequencies when config.class_weights is empty:
  /// < 0: the checkpoint's exponent, 0: none, > 0: this exponent.
  double prior_exponent = -1.0;
  std::string class_map;  ///< colours (and a check of the class names); empty: from the checkpoint's classes
  dvs::ClassifyConfig config;
  dvs::ReadOptions read;
  /// Out of core (classify_out_of_core): forced, or chosen when the in-memory path would need
  /// more than memory_limit bytes (0: half of the machine's memory).
  bool out_of_core = false;
  double memory_limit = 0.0;
  std::string work_dir;  ///< empty: OUTPUT.dvs-work beside the output
};

/// dvs forward: a checkpoint's logits for given occupancy grids (how a port is checked against
/// another framework, e.g. tools/torch_reference.py).
struct ForwardCommand {
  std::string checkpoint, grids, output;
  dvs::index_t batch = 16;  ///< samples per forward pass
};

int run_train(const TrainCommand& command);
int run_classify(const ClassifyCommand& command);
int run_forward(const ForwardCommand& command);

/// The point field holding the network's probability of class `name` (dvs classify
/// --probabilities): "prob_" and the name with every character other than a letter, digit or '_'
/// replaced by '_' (field names of PLY and CSV files cannot hold spaces).
inline std::string probability_field(const std::string& name) {
  std::string out = "prob_";
  for (const char ch : name) {
    const bool plain = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') || ch == '_';
    out += plain ? ch : '_';
  }
  return out;
}

/// "ms3" -> "MS3_DVS", "ms1" -> "MS1_DVS", "voxnet" -> "VoxNet" (full names pass through).
std::string model_type_from_name(const std::string& name);

}  // namespace dvs_cli
