#pragma once
/// \file
/// read_cloud: reads any supported point file into a PointCloud, choosing the reader by extension.
///
/// | extension                         | reader                                              |
/// |-----------------------------------|-----------------------------------------------------|
/// | .ply                              | read_ply                                            |
/// | .las                              | read_las (.laz: an error asking to decompress)      |
/// | .csv .txt .xyz .pts               | read_csv (+ Semantic3D `.labels` beside a .txt)     |
/// | .xyz_label_conf (Oakland 3-D)     | read_csv with columns "x,y,z,label,skip"            |
/// | .bin (SemanticKITTI)              | read_kitti (+ the `.label` file, see below)         |
/// | .npy                              | read_npy_cloud (ScanNet `_vert.npy` + `_sem_label.npy`) |
/// Labels in a separate file are found beside the points unless ReadOptions::labels_path names
/// them: KITTI `velodyne/N.bin` -> `labels/N.label` or `N.label` in the same folder; Semantic3D
/// `N.txt` -> `N.labels`; ScanNet `S_vert.npy` -> `S_sem_label.npy`, `S_vert_all.npy` ->
/// `S_sem_label_all.npy`.
#include <string>
#include <string_view>

#include "dvs/core/error.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/io/csv.hpp"
#include "dvs/io/kitti.hpp"
#include "dvs/io/las.hpp"
#include "dvs/io/mapped_file.hpp"
#include "dvs/io/npy_cloud.hpp"
#include "dvs/io/ply.hpp"
#include "dvs/io/semantic3d.hpp"

namespace dvs {

/// The file formats read_cloud and write_cloud know.
enum class CloudFormat { ply, las, laz, text, oakland, kitti, npy, unknown };

/// Short name of a format, as dvs-info prints it.
constexpr std::string_view cloud_format_name(CloudFormat f) {
  switch (f) {
    case CloudFormat::ply: return "PLY";
    case CloudFormat::las: return "LAS";
    case CloudFormat::laz: return "LAZ";
    case CloudFormat::text: return "text (CSV/TXT/XYZ/PTS)";
    case CloudFormat::oakland: return "Oakland 3-D text (x y z label confidence)";
    case CloudFormat::kitti: return "SemanticKITTI .bin";
    case CloudFormat::npy: return "NPY";
    case CloudFormat::unknown: break;
  }
  return "unknown";
}

namespace detail {
DVS_INLINE std::string lower_extension(std::string_view path);
#if DVS_BODIES
DVS_INLINE std::string lower_extension(std::string_view path) {
  const auto slash = path.find_last_of('/');
  const auto name = slash == std::string_view::npos ? path : path.substr(slash + 1);
  const auto dot = name.find_last_of('.');
  if (dot == std::string_view::npos) return {};
  std::string ext(name.substr(dot));
  for (auto& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}
#endif  // DVS_BODIES
}  // namespace detail

/// The format of `path`, from its extension.
DVS_INLINE CloudFormat cloud_format_of(std::string_view path);
#if DVS_BODIES
DVS_INLINE CloudFormat cloud_format_of(std::string_view path) {
  const std::string ext = detail::lower_extension(path);
  if (ext == ".ply") return CloudFormat::ply;
  if (ext == ".las") return CloudFormat::las;
  if (ext == ".laz") return CloudFormat::laz;
  if (ext == ".csv" || ext == ".txt" || ext == ".xyz" || ext == ".pts") return CloudFormat::text;
  if (ext == ".xyz_label_conf") return CloudFormat::oakland;
  if (ext == ".bin") return CloudFormat::kitti;
  if (ext == ".npy") return CloudFormat::npy;
  return CloudFormat::unknown;
}
#endif  // DVS_BODIES

/// Choices for read_cloud; every field has a sensible default.
struct ReadOptions {
  /// Name of the label field (PLY property, text column); empty: default_label_fields order.
  std::string label_field;
  /// Column spec for text files (see CsvOptions::columns); empty: header or defaults.
  std::string columns;
  /// Text delimiter; '\0': detect.
  char delimiter = '\0';
  /// Separate label file (KITTI .label, Semantic3D .labels, ScanNet _sem_label.npy); empty: look
  /// beside the points file.
  std::string labels_path;
  /// Whether to look for a separate label file beside the points when labels_path is empty.
  bool find_labels = true;
};

/// Reads the point file `path` (see the table above); throws dvs::error naming the file.
DVS_INLINE PointCloud read_cloud(const std::string& path, const ReadOptions& options = {});
#if DVS_BODIES
DVS_INLINE PointCloud read_cloud(const std::string& path, const ReadOptions& options) {
  auto sibling_if = [&](const std::string& candidate) {
    return options.find_labels && file_exists(candidate) ? candidate : std::string();
  };
  auto labels_or = [&](const std::string& candidate) {
    return !options.labels_path.empty() ? options.labels_path : sibling_if(candidate);
  };
  const auto stem_of = [&](std::string_view suffix) { return path.substr(0, path.size() - suffix.size()); };
  switch (cloud_format_of(path)) {
    case CloudFormat::ply: {
      PlyReadOptions o;
      o.label_field = options.label_field;
      return read_ply(path, o);
    }
    case CloudFormat::las:
    case CloudFormat::laz:
      return read_las(path, options.label_field);
    case CloudFormat::text: {
      CsvOptions o;
      o.columns = options.columns;
      o.delimiter = options.delimiter;
      o.label_field = options.label_field;
      if (detail::lower_extension(path) == ".txt") {
        const std::string labels = labels_or(stem_of(".txt") + ".labels");
        if (!labels.empty()) return read_semantic3d(path, labels, o);
      }
      return read_csv(path, o);
    }
    case CloudFormat::oakland: {
      CsvOptions o;
      o.columns = options.columns.empty() ? "x,y,z,label,skip" : options.columns;
      o.delimiter = options.delimiter;
      o.label_field = options.label_field;
      return read_csv(path, o);
    }
    case CloudFormat::kitti: {
      std::string labels = options.labels_path;
      if (labels.empty()) {
        const std::string stem = stem_of(".bin");
        const auto slash = stem.find_last_of('/');
        const std::string folder = slash == std::string::npos ? std::string() : stem.substr(0, slash + 1);
        const std::string base = slash == std::string::npos ? stem : stem.substr(slash + 1);
        // The official layout keeps scans in velodyne/ and labels in labels/.
        if (folder.size() >= 9 && folder.ends_with("velodyne/"))
          labels = sibling_if(folder.substr(0, folder.size() - 9) + "labels/" + base + ".label");
        if (labels.empty()) labels = sibling_if(stem + ".label");
      }
      return read_kitti(path, labels);
    }
    case CloudFormat::npy: {
      std::string labels = options.labels_path;
      if (labels.empty()) {
        if (path.ends_with("_vert.npy")) labels = sibling_if(stem_of("_vert.npy") + "_sem_label.npy");
        else if (path.ends_with("_vert_all.npy")) labels = sibling_if(stem_of("_vert_all.npy") + "_sem_label_all.npy");
      }
      return read_npy_cloud(path, labels);
    }
    case CloudFormat::unknown:
      break;
  }
  fail(path, "unknown point file extension; expected .ply .las .csv .txt .xyz .pts .bin .npy or .xyz_label_conf");
}
#endif  // DVS_BODIES

}  // namespace dvs
