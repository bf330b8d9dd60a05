#pragma once
/// \file
/// Every header that declares DVS_INLINE functions (dvs/core/linkage.hpp): the one file of a
/// program that compiles them defines DVS_DEFINE_PREBUILT_FUNCTIONS (beside DVS_PREBUILT_FUNCTIONS,
/// which every file of the program defines) and includes this header, and nothing else:
///
///     // prebuilt_functions.cpp
///     #include <dvs/library_functions.hpp>
///
/// compiled with -DDVS_PREBUILT_FUNCTIONS -DDVS_DEFINE_PREBUILT_FUNCTIONS and the program's flags.
#include "dvs/data/augment.hpp"
#include "dvs/data/class_boundary.hpp"
#include "dvs/data/class_map.hpp"
#include "dvs/data/grid_view.hpp"
#include "dvs/data/label_smoothing.hpp"
#include "dvs/data/label_transfer.hpp"
#include "dvs/data/prior_correction.hpp"
#include "dvs/data/spatial_index.hpp"
#include "dvs/data/subsample.hpp"
#include "dvs/data/voxelizer.hpp"
#include "dvs/eval/confusion_matrix.hpp"
#include "dvs/io/atomic_file.hpp"
#include "dvs/io/cloud_chunk_reader.hpp"
#include "dvs/io/csv.hpp"
#include "dvs/io/csv_point_reader.hpp"
#include "dvs/io/kitti.hpp"
#include "dvs/io/label_field.hpp"
#include "dvs/io/las.hpp"
#include "dvs/io/las_copy.hpp"
#include "dvs/io/las_point_reader.hpp"
#include "dvs/io/las_vlr.hpp"
#include "dvs/io/mapped_file.hpp"
#include "dvs/io/npy.hpp"
#include "dvs/io/npy_cloud.hpp"
#include "dvs/io/number_text.hpp"
#include "dvs/io/ply.hpp"
#include "dvs/io/ply_copy.hpp"
#include "dvs/io/ply_point_reader.hpp"
#include "dvs/io/read_cloud.hpp"
#include "dvs/io/safetensors.hpp"
#include "dvs/io/semantic3d.hpp"
#include "dvs/io/write_cloud.hpp"
#include "dvs/net/checkpoint.hpp"
#include "dvs/pipeline/classify_cloud.hpp"
#include "dvs/pipeline/cloud_summary.hpp"
#include "dvs/pipeline/out_of_core.hpp"
#include "dvs/pipeline/prior_tuning.hpp"
#include "dvs/pipeline/raster_image.hpp"
#include "dvs/pipeline/train_config.hpp"
#include "dvs/pipeline/train_network.hpp"
#include "dvs/pipeline/training_set.hpp"
#include "dvs/synth/build_street_scene.hpp"
#include "dvs/synth/mls_scanner.hpp"
#include "dvs/synth/synthesize_street.hpp"
