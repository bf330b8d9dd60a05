#pragma once
/// \file
/// CloudChunkReader: a point file read in chunks of records, whatever its format allows it for.
///
/// LAS files (LasPointReader) and binary PLY files without lists before or in the point element
/// (PlyPointReader) are read a chunk at a time with only about one chunk's pages resident, the
/// same decoders and errors as read_cloud() behind them. Other files cannot be read in chunks yet:
/// supports() says so, and out-of-core work refuses them with that reason.
#include <optional>
#include <string>
#include <utility>
#include <variant>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/io/las_point_reader.hpp"
#include "dvs/io/mapped_file.hpp"
#include "dvs/io/ply_point_reader.hpp"
#include "dvs/io/read_cloud.hpp"

namespace dvs {

class CloudChunkReader {
 public:
  /// Whether the file at `path` can be read in chunks; when not, `why` (if given) says why.
  static bool supports(const std::string& path, std::string* why = nullptr) {
    const CloudFormat format = cloud_format_of(path);
    if (format == CloudFormat::las) return true;
    if (format == CloudFormat::ply && PlyPointReader::supports(MappedFile(path).bytes())) return true;
    if (why != nullptr)
      *why = format == CloudFormat::ply ? "an ascii PLY file, or one with a list property before or in its point element"
                                        : "not a LAS or binary PLY file";
    return false;
  }

  /// Opens `path`; throws dvs::error naming the file when supports() is false or the header is damaged.
  static CloudChunkReader open(const std::string& path, const ReadOptions& options = {}) {
    std::string why;
    if (!supports(path, &why)) fail(path, "cannot be read in chunks: " + why);
    if (cloud_format_of(path) == CloudFormat::las) return CloudChunkReader(LasPointReader::open(path, options.label_field));
    PlyReadOptions o;
    o.label_field = options.label_field;
    return CloudChunkReader(PlyPointReader::open(path, o));
  }

  index_t size() const {
    return std::visit([](const auto& r) { return r.size(); }, reader_);
  }
  index_t position() const {
    return std::visit([](const auto& r) { return r.position(); }, reader_);
  }
  /// Replaces `chunk`'s points with the next `count` records (fewer at the end); returns how many
  /// (0 once every record was read).
  index_t read(PointCloud& chunk, index_t count) {
    return std::visit([&](auto& r) { return r.read(chunk, count); }, reader_);
  }

 private:
  explicit CloudChunkReader(LasPointReader r) : reader_(std::move(r)) {}
  explicit CloudChunkReader(PlyPointReader r) : reader_(std::move(r)) {}
  std::variant<LasPointReader, PlyPointReader> reader_;
};

}  // namespace dvs
