#pragma once
/// \file
/// TrainingSet: the training files as one indexable point set with a training class per point.
///
/// Each file is read, its raw labels mapped through the ClassMap, voxel-subsampled at the
/// training cell (2 cm), and its local positions laid out side by side along x with a gap of
/// `gap` metres between files. One SpatialIndex, one Voxelizer and one ClassBalancedSampler
/// then serve all files at once (a batch may mix files), and no grid ever sees two files as
/// long as the gap exceeds the gathered cube (a few metres; the default gap is 100 m).
///
/// Each file's LabelMapReport (over all its points, before subsampling) is kept, and load() hands
/// its lines to a message callback: a label the map does not know is reported, never dropped silently.
#include <algorithm>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/data/class_map.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/data/subsample.hpp"
#include "dvs/io/read_cloud.hpp"

namespace dvs {

struct TrainingSet {
  std::vector<float> positions;        ///< interleaved local xyz of every kept point, files side by side
  std::vector<std::int32_t> classes;   ///< training class per point, -1 ignored
  std::vector<std::string> files;
  std::vector<index_t> file_points;    ///< kept points per file
  std::vector<index_t> class_counts;   ///< kept points per class over all files
  /// Points per class over all files before subsampling: the scene priors a classification of
  /// every point meets (class_point_frequencies()).
  std::vector<index_t> point_class_counts;
  std::vector<LabelMapReport> label_reports;  ///< per file: its points left without a class, by raw id

  index_t size() const { return static_cast<index_t>(classes.size()); }

  /// Appends one labelled cloud (already read). Throws when it has no labels.
  void add(const PointCloud& cloud, const std::string& name, const ClassMap& map, double subsample_cell,
           double gap = 100.0);

  /// Fraction of the labelled points of each class, before subsampling.
  std::vector<double> class_point_frequencies() const {
    double total = 0.0;
    for (const index_t n : point_class_counts) total += static_cast<double>(n);
    std::vector<double> out;
    for (const index_t n : point_class_counts) out.push_back(total > 0.0 ? static_cast<double>(n) / total : 0.0);
    return out;
  }

  /// Reads and appends every file (errors name the file); each file's label report lines
  /// (LabelMapReport::lines, prefixed by the file) go to `on_message` when given.
  static TrainingSet load(const std::vector<std::string>& paths, const ClassMap& map, const ReadOptions& options,
                          double subsample_cell, const std::function<void(const std::string&)>& on_message = {}) {
    TrainingSet set;
    for (const auto& path : paths) {
      set.add(read_cloud(path, options), path, map, subsample_cell);
      if (on_message)
        for (const auto& line : set.label_reports.back().lines(path, map.source())) on_message(line);
    }
    if (set.size() == 0) fail("TrainingSet", "no training point");
    return set;
  }

 private:
  float cursor_ = 0.0f;
};

#if DVS_BODIES
DVS_INLINE void TrainingSet::add(const PointCloud& cloud, const std::string& name, const ClassMap& map, double subsample_cell,
                                 double gap) {
  if (!cloud.has_labels()) fail(name, "has no labels to train on");
  if (cloud.empty()) fail(name, "has no point");
  PointCloud local = cloud;
  local.choose_offset();
  std::vector<index_t> kept;
  if (subsample_cell > 0.0) {
    kept = subsample(local, subsample_cell).kept;
  } else {
    kept.resize(static_cast<std::size_t>(local.size()));
    for (index_t i = 0; i < local.size(); ++i) kept[static_cast<std::size_t>(i)] = i;
  }
  float min_x = 0.0f, max_x = 0.0f;
  bool first = true;
  for (const index_t i : kept) {
    const float x = local.local(i)[0];
    min_x = first ? x : std::min(min_x, x);
    max_x = first ? x : std::max(max_x, x);
    first = false;
  }
  MappedLabels mapped = map.map_labels(local.labels);
  const float shift = cursor_ - min_x;
  if (class_counts.empty()) class_counts.assign(static_cast<std::size_t>(map.num_classes()), 0);
  if (point_class_counts.empty()) point_class_counts.assign(static_cast<std::size_t>(map.num_classes()), 0);
  for (const std::int32_t c : mapped.classes)
    if (c >= 0) ++point_class_counts[static_cast<std::size_t>(c)];
  for (const index_t i : kept) {
    auto p = local.local(i);
    positions.push_back(p[0] + shift);
    positions.push_back(p[1]);
    positions.push_back(p[2]);
    const std::int32_t c = mapped.classes[static_cast<std::size_t>(i)];
    classes.push_back(c);
    if (c >= 0) ++class_counts[static_cast<std::size_t>(c)];
  }
  cursor_ += (max_x - min_x) + static_cast<float>(gap);
  files.push_back(name);
  file_points.push_back(static_cast<index_t>(kept.size()));
  label_reports.push_back(std::move(mapped.report));
}
#endif  // DVS_BODIES

}  // namespace dvs
