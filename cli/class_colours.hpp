#pragma once
// Colours of a model's classes: from the class map the user names, else from the built-in map
// whose class names are the model's (checkpoints store names, not colours), else a palette; and
// the red/green/blue fields of a classified cloud from them (dvs classify --colour, dvs reweight).
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include "dvs/data/class_map.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/pipeline/raster_image.hpp"
#include "dvs/pipeline/train_config.hpp"

namespace dvs_cli {

inline std::vector<dvs::Rgb> class_colours(const std::vector<std::string>& names, dvs::index_t num_classes,
                                           const std::string& class_map) {
  std::vector<dvs::Rgb> out;
  if (!class_map.empty()) {
    const dvs::ClassMap map = dvs::resolve_class_map(class_map);
    if (map.num_classes() != num_classes)
      dvs::fail(class_map, "has " + std::to_string(map.num_classes()) + " classes, the model " + std::to_string(num_classes));
    for (dvs::index_t c = 0; c < num_classes; ++c) out.push_back(map.colour(c));
    return out;
  }
  for (const auto& builtin : dvs::ClassMap::builtin_names()) {
    const dvs::ClassMap map = dvs::ClassMap::builtin(builtin);
    if (!names.empty() && map.names() == names) {
      for (dvs::index_t c = 0; c < num_classes; ++c) out.push_back(map.colour(c));
      return out;
    }
  }
  for (dvs::index_t c = 0; c < num_classes; ++c) out.push_back(dvs::ClassMap::palette(c));
  return out;
}

/// Sets the cloud's red, green and blue fields to the colour of each point's class (its labels).
inline void set_class_colours(dvs::PointCloud& cloud, const std::vector<dvs::Rgb>& colours) {
  for (std::size_t k = 0; k < 3; ++k) {
    std::vector<float> channel(cloud.labels.size());
    for (std::size_t i = 0; i < channel.size(); ++i) channel[i] = colours[static_cast<std::size_t>(cloud.labels[i])][k];
    cloud.set_attribute(k == 0 ? "red" : k == 1 ? "green" : "blue", std::move(channel));
  }
}

}  // namespace dvs_cli
