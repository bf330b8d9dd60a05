#pragma once
/// \file
/// CloudChunkReader: a point file read in chunks of records, whatever its format allows it for.
///
/// LAS files (LasPointReader), binary PLY files without lists before or in the point element
/// (PlyPointReader) and delimited text (CsvPointReader: .csv .txt .xyz .pts, and Oakland's
/// .xyz_label_conf with its columns) are read a chunk at a time with only about one chunk's pages
/// resident, the same decoders and errors as read_cloud() behind them. Other files (ascii PLY,
/// Semantic3D text with its .labels file, KITTI, NPY) cannot be read in chunks: supports() says
/// so, and out-of-core work refuses them with that reason.
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <variant>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/io/csv_point_reader.hpp"
#include "dvs/io/las_point_reader.hpp"
#include "dvs/io/mapped_file.hpp"
#include "dvs/io/ply_point_reader.hpp"
#include "dvs/io/read_cloud.hpp"

namespace dvs {

class CloudChunkReader {
 public:
  /// Whether the file at `path` can be read in chunks (with `options`: a Semantic3D label file);
  /// when not, `why` (if given) says why.
  static bool supports(const std::string& path, std::string* why = nullptr, const ReadOptions& options = {}) {
    const CloudFormat format = cloud_format_of(path);
    if (format == CloudFormat::las || format == CloudFormat::oakland) return true;
    if (format == CloudFormat::text) {
      if (!semantic3d_labels(path, options)) return true;
      if (why != nullptr) *why = "a Semantic3D file with its .labels file (read whole)";
      return false;
    }
    if (format == CloudFormat::ply && PlyPointReader::supports(MappedFile(path).bytes())) return true;
    if (why != nullptr)
      *why = format == CloudFormat::ply ? "an ascii PLY file, or one with a list property before or in its point element"
                                        : "not a LAS, binary PLY or delimited text file";
    return false;
  }

  /// Opens `path`; throws dvs::error naming the file when supports() is false or the header is damaged.
  static CloudChunkReader open(const std::string& path, const ReadOptions& options = {}) {
    std::string why;
    if (!supports(path, &why, options)) fail(path, "cannot be read in chunks: " + why);
    const CloudFormat format = cloud_format_of(path);
    const auto bytes = static_cast<std::size_t>(std::filesystem::file_size(path));
    if (format == CloudFormat::las) return CloudChunkReader(LasPointReader::open(path, options.label_field), bytes);
    if (format == CloudFormat::ply) {
      PlyReadOptions o;
      o.label_field = options.label_field;
      return CloudChunkReader(PlyPointReader::open(path, o), bytes);
    }
    CsvOptions o;  // as read_cloud() reads text
    o.columns = format == CloudFormat::oakland && options.columns.empty() ? "x,y,z,label,skip" : options.columns;
    o.delimiter = options.delimiter;
    o.label_field = options.label_field;
    return CloudChunkReader(CsvPointReader::open(path, o), bytes);
  }

  /// Points read so far.
  index_t position() const {
    return std::visit([](const auto& r) { return r.position(); }, reader_);
  }
  /// Bytes of the file passed so far (for progress; records' share of the file for LAS and PLY),
  /// and the file's size.
  std::size_t bytes_read() const {
    if (const auto* text = std::get_if<CsvPointReader>(&reader_)) return text->bytes_read();
    return std::visit(
        [&](const auto& r) {
          if constexpr (requires { r.size(); })
            return r.size() > 0 ? static_cast<std::size_t>(static_cast<double>(bytes_) * static_cast<double>(r.position()) /
                                                           static_cast<double>(r.size()))
                                : bytes_;
          else
            return std::size_t{0};
        },
        reader_);
  }
  std::size_t bytes() const { return bytes_; }

  /// Replaces `chunk`'s points with the next `count` records (fewer at the end); returns how many
  /// (0 once every record was read).
  index_t read(PointCloud& chunk, index_t count) {
    return std::visit([&](auto& r) { return r.read(chunk, count); }, reader_);
  }

 private:
  template <class Reader>
  CloudChunkReader(Reader r, std::size_t bytes) : reader_(std::move(r)), bytes_(bytes) {}
  /// Whether read_cloud() reads this .txt as Semantic3D, with a .labels file beside it.
  static bool semantic3d_labels(const std::string& path, const ReadOptions& options) {
    if (detail::lower_extension(path) != ".txt") return false;
    if (!options.labels_path.empty()) return true;
    std::error_code ec;
    return options.find_labels && std::filesystem::exists(path.substr(0, path.size() - 4) + ".labels", ec);
  }
  std::variant<LasPointReader, PlyPointReader, CsvPointReader> reader_;
  std::size_t bytes_ = 0;
};

}  // namespace dvs
