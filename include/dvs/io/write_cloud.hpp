#pragma once
/// \file
/// write_cloud: writes a PointCloud in the format its extension names, atomically (a temporary
/// file beside the target, renamed into place when complete; nothing is left behind on error).
///
/// | extension             | writer                                                            |
/// |-----------------------|-------------------------------------------------------------------|
/// | .ply                  | write_ply (binary little endian; ascii with WriteOptions::ascii)  |
/// | .las                  | write_las (LAS 1.4, point format 6 or 7, scale 0.001, extra bytes)|
/// | .csv                  | write_csv (comma, header line)                                    |
/// | .txt .xyz .pts        | write_csv with blanks as delimiter (header line)                  |
/// | .bin                  | write_kitti (+ `.label` beside it when the cloud has labels)       |
/// .npy clouds are not written (their float32 would lose the double coordinates); use write_npy
/// for arrays.
///
/// write_classified_cloud writes a classified cloud: a LAS input to a LAS output as a copy of the
/// input file with new classes (write_classified_las: every field, VLR and EVLR kept), any
/// other pair through write_cloud, LAS outputs with ASPRS codes and extra-bytes dimensions.
#include <cstdint>
#include <string>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/io/csv.hpp"
#include "dvs/io/kitti.hpp"
#include "dvs/io/las.hpp"
#include "dvs/io/las_copy.hpp"
#include "dvs/io/ply.hpp"
#include "dvs/io/read_cloud.hpp"

namespace dvs {

/// Choices for write_cloud.
struct WriteOptions {
  /// PLY: ascii instead of binary little endian.
  bool ascii = false;
  /// Name of the label field in PLY and text files.
  std::string label_field = "class";
  /// Text delimiter; '\0': ',' for .csv, ' ' otherwise.
  char delimiter = '\0';
  /// LAS: the ASPRS code of each class index (LasWriteOptions::class_codes); empty: labels as codes.
  std::vector<std::uint8_t> las_class_codes;
};

/// Writes `cloud` to `path` in the format of its extension (see the table above).
DVS_INLINE void write_cloud(const std::string& path, const PointCloud& cloud, const WriteOptions& options = {});
#if DVS_BODIES
DVS_INLINE void write_cloud(const std::string& path, const PointCloud& cloud, const WriteOptions& options) {
  const std::string ext = detail::lower_extension(path);
  switch (cloud_format_of(path)) {
    case CloudFormat::ply: {
      PlyWriteOptions o;
      o.encoding = options.ascii ? PlyEncoding::ascii : PlyEncoding::binary_little_endian;
      o.label_field = options.label_field;
      return write_ply(path, cloud, o);
    }
    case CloudFormat::las: {
      LasWriteOptions o;
      o.class_codes = options.las_class_codes;
      return write_las(path, cloud, o);
    }
    case CloudFormat::text: {
      CsvWriteOptions o;
      o.delimiter = options.delimiter != '\0' ? options.delimiter : ext == ".csv" ? ',' : ' ';
      o.label_field = options.label_field;
      return write_csv(path, cloud, o);
    }
    case CloudFormat::kitti:
      return write_kitti(path, cloud, path.substr(0, path.size() - 4) + ".label");
    default:
      break;
  }
  fail(path, "cannot write this extension; expected .ply .las .csv .txt .xyz .pts or .bin");
}
#endif  // DVS_BODIES

/// Writes the classification of the cloud read from `input`: `cloud` holds its points with the
/// class indices as labels and the new per-point fields `new_fields` (confidence, prob_*, ...)
/// among its attributes; `class_codes` gives each class index its ASPRS code (LAS outputs).
/// A .las output of a .las input is the input file copied with the classification set to the
/// codes and the dimensions `dvs_class` (the index) and `new_fields` (float32) appended
/// (write_classified_las); every other output goes through write_cloud, a .las one with the same
/// classification and dimensions (write_las). The cloud must hold the input's points in order.
DVS_INLINE void write_classified_cloud(const std::string& input, const std::string& output, const PointCloud& cloud,
                                       const std::vector<std::uint8_t>& class_codes, const std::vector<std::string>& new_fields,
                                       WriteOptions options = {});
#if DVS_BODIES
DVS_INLINE void write_classified_cloud(const std::string& input, const std::string& output, const PointCloud& cloud,
                                       const std::vector<std::uint8_t>& class_codes, const std::vector<std::string>& new_fields,
                                       WriteOptions options) {
  options.las_class_codes = class_codes;
  if (cloud_format_of(output) != CloudFormat::las || cloud_format_of(input) != CloudFormat::las)
    return write_cloud(output, cloud, options);
  cloud.check_consistent(output);
  std::vector<std::uint8_t> codes(cloud.labels.size());
  std::vector<float> index(cloud.labels.size());
  for (std::size_t i = 0; i < codes.size(); ++i) {
    const auto c = cloud.labels[i];
    if (c < 0 || static_cast<std::size_t>(c) >= class_codes.size())
      fail("write_classified_cloud", output + ": point " + std::to_string(i) + " has class " + std::to_string(c) +
                                         ", outside the " + std::to_string(class_codes.size()) + " class codes");
    codes[i] = class_codes[static_cast<std::size_t>(c)];
    index[i] = static_cast<float>(c);
  }
  std::vector<LasExtraColumn> columns{{"dvs_class", class_codes.size() <= 256 ? LasType::uint8 : LasType::uint16, "dvs class index", index}};
  std::vector<std::string> names{"dvs_class"};
  for (const auto& field : new_fields) {
    const Attribute* a = cloud.find_attribute(field);
    if (a == nullptr) fail("write_classified_cloud", "the cloud has no field '" + field + "'");
    names.push_back(las_dimension_name(field, names));
    columns.push_back({names.back(), LasType::float32, "", a->values});
  }
  write_classified_las(input, output, codes, columns);
}
#endif  // DVS_BODIES

}  // namespace dvs
