#pragma once
/// \file
/// ModelInfo: what a checkpoint says about the model besides its tensors.
#include <string>
#include <vector>

#include "dvs/core/index.hpp"

namespace dvs {

inline constexpr const char* version_string = "0.1.0";

struct ModelInfo {
  std::string model_type;                ///< "MS3_DVS", "MS1_DVS", "MSK_DVS", "VoxNet", or a user's name
  std::vector<std::string> class_names;  ///< one per class (may be empty: then class_0, class_1, ...)
  std::vector<double> voxel_sizes;       ///< metres, one per scale
  index_t grid_size = 32;                ///< voxels per side
  index_t input_channels = 1;            ///< occupancy only by default
  /// Point frequency of each class in the training files (empty: not recorded). A class-balanced
  /// network's posteriors are corrected with weights f^prior_exponent (data/prior_correction.hpp).
  std::vector<double> class_frequencies;
  /// The exponent a of the correction f^a recorded when training ended; negative: none recorded.
  /// With prior_adapt_exponent, the fixed correction of least regret, recorded beside it (dvs info shows it).
  double prior_exponent = -1.0;
  /// >= 0: the recorded correction adapts to each cloud, weights pi^A with pi the cloud's own
  /// class priors (EM on the network's posteriors); negative: none (f^prior_exponent is the default).
  double prior_adapt_exponent = -1.0;
  std::vector<int> asprs_codes;          ///< LAS code per class (ClassMap::asprs_codes); empty in older checkpoints
};

}  // namespace dvs
