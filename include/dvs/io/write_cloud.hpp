#pragma once
/// \file
/// write_cloud: writes a PointCloud in the format its extension names, atomically (a temporary
/// file beside the target, renamed into place when complete; nothing is left behind on error).
///
/// | extension             | writer                                                            |
/// |-----------------------|-------------------------------------------------------------------|
/// | .ply                  | write_ply (binary little endian; ascii with WriteOptions::ascii)  |
/// | .las                  | write_las (LAS 1.4, point format 6 or 7, scale 0.001)             |
/// | .csv                  | write_csv (comma, header line)                                    |
/// | .txt .xyz .pts        | write_csv with blanks as delimiter (header line)                  |
/// | .bin                  | write_kitti (+ `.label` beside it when the cloud has labels)       |
/// .npy clouds are not written (their float32 would lose the double coordinates); use write_npy
/// for arrays.
#include <string>

#include "dvs/core/error.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/io/csv.hpp"
#include "dvs/io/kitti.hpp"
#include "dvs/io/las.hpp"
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
};

/// Writes `cloud` to `path` in the format of its extension (see the table above).
inline void write_cloud(const std::string& path, const PointCloud& cloud, const WriteOptions& options = {}) {
  const std::string ext = detail::lower_extension(path);
  switch (cloud_format_of(path)) {
    case CloudFormat::ply: {
      PlyWriteOptions o;
      o.encoding = options.ascii ? PlyEncoding::ascii : PlyEncoding::binary_little_endian;
      o.label_field = options.label_field;
      return write_ply(path, cloud, o);
    }
    case CloudFormat::las:
      return write_las(path, cloud);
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

}  // namespace dvs
