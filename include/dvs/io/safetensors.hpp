#pragma once
/// \file
/// Safetensors: the tensor file format dvs checkpoints use (the same files PyTorch users read and
/// write with the `safetensors` package).
///
/// Layout: u64 little-endian header length N, N bytes of JSON
/// `{name: {"dtype": "F32", "shape": [...], "data_offsets": [begin, end]}, "__metadata__": {str: str}}`,
/// then the raw little-endian tensor data; offsets count from the start of the data block.
/// Reading validates everything before anything is used: sizes against the file, dtypes, shapes
/// against byte counts, overlaps. Every problem is a dvs::error naming the file and the tensor.
#include <algorithm>
#include <bit>
#include <cstdint>
#include <cstring>
#include <map>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/io/atomic_file.hpp"
#include "dvs/io/mapped_file.hpp"

namespace dvs {

static_assert(std::endian::native == std::endian::little, "safetensors I/O assumes a little-endian host");

struct SafetensorsEntry {
  std::string dtype;           ///< "F32", "I32", "I64", "U8", ...
  std::vector<index_t> shape;  ///< empty for a scalar
  std::size_t begin = 0;       ///< byte offsets inside the data block
  std::size_t end = 0;

  index_t elements() const {
    index_t n = 1;
    for (auto d : shape) n *= d;
    return n;
  }
};

inline std::size_t safetensors_dtype_size(const std::string& dtype) {
  static const std::map<std::string, std::size_t> sizes{{"F64", 8}, {"F32", 4}, {"F16", 2}, {"BF16", 2}, {"I64", 8},
                                                        {"I32", 4}, {"I16", 2}, {"I8", 1},  {"U64", 8},  {"U32", 4},
                                                        {"U16", 2}, {"U8", 1},  {"BOOL", 1}};
  const auto it = sizes.find(dtype);
  return it == sizes.end() ? 0 : it->second;
}

inline std::string shape_text(const std::vector<index_t>& shape) {
  std::string s = "[";
  for (std::size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

/// A safetensors file read into memory and validated.
class SafetensorsFile {
 public:
  static SafetensorsFile read(const std::string& path) {
    MappedFile file(path);
    SafetensorsFile out;
    out.path_ = path;
    out.parse(file.bytes());
    return out;
  }
  static SafetensorsFile parse_bytes(std::span<const std::byte> bytes, std::string name = "<memory>") {
    SafetensorsFile out;
    out.path_ = std::move(name);
    out.parse(bytes);
    return out;
  }

  const std::string& path() const { return path_; }
  const std::map<std::string, std::string>& metadata() const { return metadata_; }
  const std::map<std::string, SafetensorsEntry>& entries() const { return entries_; }
  bool contains(const std::string& name) const { return entries_.count(name) != 0; }

  const SafetensorsEntry& entry(const std::string& name) const {
    const auto it = entries_.find(name);
    if (it == entries_.end()) fail(path_, "no tensor named '" + name + "'");
    return it->second;
  }
  std::string meta(const std::string& key, const std::string& fallback = "") const {
    const auto it = metadata_.find(key);
    return it == metadata_.end() ? fallback : it->second;
  }

  /// The raw bytes of a tensor.
  std::span<const std::byte> bytes(const std::string& name) const {
    const auto& e = entry(name);
    return {data_.data() + e.begin, e.end - e.begin};
  }

  /// A tensor of the given dtype copied out as T (no conversion: the dtype must match).
  template <class T>
  std::vector<T> values(const std::string& name, const std::string& dtype) const {
    const auto& e = entry(name);
    if (e.dtype != dtype) fail(path_, "tensor '" + name + "' has dtype " + e.dtype + ", expected " + dtype);
    std::vector<T> out(static_cast<std::size_t>(e.elements()));
    if (!out.empty()) std::memcpy(out.data(), data_.data() + e.begin, out.size() * sizeof(T));
    return out;
  }
  std::vector<float> floats(const std::string& name) const { return values<float>(name, "F32"); }
  std::vector<std::int32_t> int32s(const std::string& name) const { return values<std::int32_t>(name, "I32"); }

 private:
  void parse(std::span<const std::byte> bytes);

  std::string path_;
  std::map<std::string, std::string> metadata_;
  std::map<std::string, SafetensorsEntry> entries_;
  std::vector<std::byte> data_;
};

#if DVS_BODIES
DVS_INLINE void SafetensorsFile::parse(std::span<const std::byte> bytes) {
  if (bytes.size() < 8) fail(path_, "file of " + std::to_string(bytes.size()) + " bytes is too short for a safetensors header");
  std::uint64_t header_size = 0;
  std::memcpy(&header_size, bytes.data(), 8);
  if (header_size > bytes.size() - 8)
    fail_at_byte(path_, 0, "header length " + std::to_string(header_size) + " exceeds the file (" +
                               std::to_string(bytes.size()) + " bytes): truncated or not a safetensors file");
  const auto* text = reinterpret_cast<const char*>(bytes.data() + 8);
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(text, text + header_size);
  } catch (const nlohmann::json::exception& e) {
    fail_at_byte(path_, 8, std::string("header is not valid JSON: ") + e.what());
  }
  if (!header.is_object()) fail_at_byte(path_, 8, "header is not a JSON object");
  const std::size_t data_size = bytes.size() - 8 - header_size;
  std::vector<std::pair<std::size_t, std::size_t>> ranges;
  for (const auto& [name, value] : header.items()) {
    if (name == "__metadata__") {
      if (!value.is_object()) fail(path_, "__metadata__ is not an object");
      for (const auto& [key, v] : value.items()) {
        if (!v.is_string()) fail(path_, "__metadata__ value '" + key + "' is not a string");
        metadata_[key] = v.get<std::string>();
      }
      continue;
    }
    const std::string where = "tensor '" + name + "'";
    if (!value.is_object() || !value.contains("dtype") || !value.contains("shape") || !value.contains("data_offsets"))
      fail(path_, where + " lacks dtype, shape or data_offsets");
    SafetensorsEntry e;
    if (!value["dtype"].is_string()) fail(path_, where + ": dtype is not a string");
    e.dtype = value["dtype"].get<std::string>();
    const std::size_t item = safetensors_dtype_size(e.dtype);
    if (item == 0) fail(path_, where + ": unknown dtype '" + e.dtype + "'");
    const auto& shape = value["shape"];
    if (!shape.is_array()) fail(path_, where + ": shape is not an array");
    std::size_t count = 1;
    for (const auto& d : shape) {
      if (!d.is_number_integer() || d.get<std::int64_t>() < 0) fail(path_, where + ": shape holds a non-integer or negative extent");
      const auto extent = d.get<std::uint64_t>();
      if (extent != 0 && count > (std::uint64_t{1} << 40) / extent) fail(path_, where + ": shape is absurdly large");
      count *= extent;
      e.shape.push_back(static_cast<index_t>(extent));
    }
    const auto& offsets = value["data_offsets"];
    if (!offsets.is_array() || offsets.size() != 2 || !offsets[0].is_number_unsigned() || !offsets[1].is_number_unsigned())
      fail(path_, where + ": data_offsets must be two unsigned integers");
    e.begin = offsets[0].get<std::size_t>();
    e.end = offsets[1].get<std::size_t>();
    if (e.begin > e.end || e.end > data_size)
      fail(path_, where + ": data_offsets [" + std::to_string(e.begin) + ", " + std::to_string(e.end) +
                      "] fall outside the data block of " + std::to_string(data_size) + " bytes (truncated file?)");
    if (e.end - e.begin != count * item)
      fail(path_, where + ": " + std::to_string(e.end - e.begin) + " bytes for shape " + shape_text(e.shape) + " of " +
                      e.dtype + " (expected " + std::to_string(count * item) + ")");
    ranges.emplace_back(e.begin, e.end);
    entries_.emplace(name, std::move(e));
  }
  std::sort(ranges.begin(), ranges.end());
  for (std::size_t i = 1; i < ranges.size(); ++i)
    if (ranges[i].first < ranges[i - 1].second) fail(path_, "two tensors overlap in the data block");
  const auto* data = bytes.data() + 8 + header_size;
  data_.assign(data, data + data_size);
}
#endif  // DVS_BODIES

/// Collects tensors, then writes them in one go, atomically (temporary file, then rename).
class SafetensorsWriter {
 public:
  void set_metadata(const std::string& key, const std::string& value) { metadata_[key] = value; }

  void add(const std::string& name, const std::string& dtype, std::vector<index_t> shape, const void* data,
           std::size_t bytes) {
    if (name == "__metadata__" || tensors_.count(name) != 0) fail("SafetensorsWriter::add", "duplicate or reserved tensor name '" + name + "'");
    Pending p;
    p.dtype = dtype;
    p.shape = std::move(shape);
    const auto* b = static_cast<const std::byte*>(data);
    p.data.assign(b, b + bytes);
    tensors_.emplace(name, std::move(p));
  }
  void add_floats(const std::string& name, std::vector<index_t> shape, std::span<const float> values) {
    add(name, "F32", std::move(shape), values.data(), values.size_bytes());
  }

  void write(const std::string& path) const;

 private:
  struct Pending {
    std::string dtype;
    std::vector<index_t> shape;
    std::vector<std::byte> data;
  };
  std::map<std::string, std::string> metadata_;
  std::map<std::string, Pending> tensors_;
};

#if DVS_BODIES
DVS_INLINE void SafetensorsWriter::write(const std::string& path) const {
  nlohmann::json header = nlohmann::json::object();
  std::size_t offset = 0;
  for (const auto& [name, t] : tensors_) {  // std::map: sorted names, as the reference writer does
    header[name] = {{"dtype", t.dtype}, {"shape", t.shape}, {"data_offsets", {offset, offset + t.data.size()}}};
    offset += t.data.size();
  }
  if (!metadata_.empty()) header["__metadata__"] = metadata_;
  std::string text = header.dump();
  text.append((8 - text.size() % 8) % 8, ' ');
  const std::uint64_t size = text.size();
  AtomicFile file(path);
  file.write(&size, 8);
  file.write(text);
  for (const auto& [name, t] : tensors_) file.write(t.data.data(), t.data.size());
  file.commit();
}
#endif  // DVS_BODIES

}  // namespace dvs
