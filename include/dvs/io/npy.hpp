#pragma once
/// \file
/// NpyArray: a NumPy `.npy` array (format versions 1, 2 and 3), read and written.
///
/// Accepted: C-order arrays of dtype u1 i1 u2 i2 u4 i4 u8 i8 f4 f8 in either byte order
/// ('<', '>', '|' for one-byte types, '=' taken as little endian as NumPy writes on x86/ARM).
/// Rejected with a dvs::error naming the file and byte offset: Fortran order, structured or
/// other dtypes, a header that is not a Python dict literal, a shape whose element count does
/// not match the bytes present (checked before anything is allocated).
/// The values are held in host byte order after reading, so `values<T>()` is a plain span.
/// Writing emits version 1 (version 2 when the header exceeds 64 KiB), little endian, with the
/// header padded so that the data start on a 64-byte boundary, as NumPy itself does.
#include <algorithm>
#include <bit>
#include <cctype>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/io/atomic_file.hpp"
#include "dvs/io/byte_order.hpp"
#include "dvs/io/mapped_file.hpp"

namespace dvs {

/// Element types of NpyArray (NumPy's dtype codes without the byte-order character).
enum class NpyDtype : std::uint8_t { u1, i1, u2, i2, u4, i4, u8, i8, f4, f8 };

/// Bytes per element.
constexpr std::size_t npy_dtype_size(NpyDtype t) {
  switch (t) {
    case NpyDtype::u1: case NpyDtype::i1: return 1;
    case NpyDtype::u2: case NpyDtype::i2: return 2;
    case NpyDtype::u4: case NpyDtype::i4: case NpyDtype::f4: return 4;
    case NpyDtype::u8: case NpyDtype::i8: case NpyDtype::f8: return 8;
  }
  return 0;
}

/// NumPy's code for the type ("f4", "u1", ...).
constexpr std::string_view npy_dtype_name(NpyDtype t) {
  constexpr std::string_view names[] = {"u1", "i1", "u2", "i2", "u4", "i4", "u8", "i8", "f4", "f8"};
  return names[static_cast<int>(t)];
}

/// The NpyDtype of a C++ element type (compile error for types NPY files here do not hold).
template <class T>
constexpr NpyDtype npy_dtype_of() {
  if constexpr (std::is_same_v<T, std::uint8_t>) return NpyDtype::u1;
  else if constexpr (std::is_same_v<T, std::int8_t>) return NpyDtype::i1;
  else if constexpr (std::is_same_v<T, std::uint16_t>) return NpyDtype::u2;
  else if constexpr (std::is_same_v<T, std::int16_t>) return NpyDtype::i2;
  else if constexpr (std::is_same_v<T, std::uint32_t>) return NpyDtype::u4;
  else if constexpr (std::is_same_v<T, std::int32_t>) return NpyDtype::i4;
  else if constexpr (std::is_same_v<T, std::uint64_t>) return NpyDtype::u8;
  else if constexpr (std::is_same_v<T, std::int64_t>) return NpyDtype::i8;
  else if constexpr (std::is_same_v<T, float>) return NpyDtype::f4;
  else {
    static_assert(std::is_same_v<T, double>, "npy arrays hold (u)int8/16/32/64, float or double");
    return NpyDtype::f8;
  }
}

namespace detail {
/// Calls f(T{}) with the C++ type of t.
template <class F>
decltype(auto) visit_npy_dtype(NpyDtype t, F&& f) {
  switch (t) {
    case NpyDtype::u1: return f(std::uint8_t{});
    case NpyDtype::i1: return f(std::int8_t{});
    case NpyDtype::u2: return f(std::uint16_t{});
    case NpyDtype::i2: return f(std::int16_t{});
    case NpyDtype::u4: return f(std::uint32_t{});
    case NpyDtype::i4: return f(std::int32_t{});
    case NpyDtype::u8: return f(std::uint64_t{});
    case NpyDtype::i8: return f(std::int64_t{});
    case NpyDtype::f4: return f(float{});
    case NpyDtype::f8: break;
  }
  return f(double{});
}
}  // namespace detail

/// An n-dimensional C-order array with its dtype, as stored in a .npy file.
struct NpyArray {
  NpyDtype dtype = NpyDtype::f4;
  std::vector<index_t> shape;
  /// The elements in host byte order, C order; size() * npy_dtype_size(dtype) bytes.
  std::vector<std::byte> bytes;

  /// Number of elements (1 for a 0-d array).
  index_t size() const {
    index_t n = 1;
    for (auto d : shape) n *= d;
    return n;
  }
  index_t ndim() const { return static_cast<index_t>(shape.size()); }

  /// An array of the given dtype and shape, zero-filled.
  static NpyArray zeros(NpyDtype type, std::vector<index_t> dims) {
    NpyArray a;
    a.dtype = type;
    a.shape = std::move(dims);
    for (auto d : a.shape)
      if (d < 0) fail("NpyArray::zeros", "negative extent");
    a.bytes.resize(static_cast<std::size_t>(a.size()) * npy_dtype_size(type));
    return a;
  }

  /// The elements as T; T must be exactly the stored type (throws otherwise).
  template <class T>
  std::span<const T> values() const {
    check_type<T>();
    return {reinterpret_cast<const T*>(bytes.data()), static_cast<std::size_t>(size())};
  }
  template <class T>
  std::span<T> values() {
    check_type<T>();
    return {reinterpret_cast<T*>(bytes.data()), static_cast<std::size_t>(size())};
  }

  /// Every element converted to float (exact for f4 and small integers).
  std::vector<float> to_float() const { return convert<float>(); }
  /// Every element converted to double.
  std::vector<double> to_double() const { return convert<double>(); }
  /// Every element as int32; throws when a value is not an integer in int32 range.
  std::vector<std::int32_t> to_int32() const { return convert_checked<std::int32_t>(); }
  /// Every element as int64; throws when a value is not an integer in int64 range.
  std::vector<std::int64_t> to_int64() const { return convert_checked<std::int64_t>(); }

 private:
  template <class T>
  void check_type() const {
    if (npy_dtype_of<T>() != dtype)
      fail("NpyArray::values", "array holds " + std::string(npy_dtype_name(dtype)) + ", asked for " +
                                   std::string(npy_dtype_name(npy_dtype_of<T>())));
  }
  template <class Out>
  std::vector<Out> convert() const {
    std::vector<Out> out(static_cast<std::size_t>(size()));
    detail::visit_npy_dtype(dtype, [&](auto tag) {
      using T = decltype(tag);
      if constexpr (std::is_same_v<T, Out>) {
        if (!out.empty()) std::memcpy(out.data(), bytes.data(), out.size() * sizeof(Out));
      } else {
        const T* in = reinterpret_cast<const T*>(bytes.data());
        for (std::size_t i = 0; i < out.size(); ++i) out[i] = static_cast<Out>(in[i]);
      }
    });
    return out;
  }
  template <class Out>
  std::vector<Out> convert_checked() const {
    std::vector<Out> out(static_cast<std::size_t>(size()));
    detail::visit_npy_dtype(dtype, [&](auto tag) {
      using T = decltype(tag);
      const T* in = reinterpret_cast<const T*>(bytes.data());
      for (std::size_t i = 0; i < out.size(); ++i) {
        const T v = in[i];
        bool fits;
        if constexpr (std::is_floating_point_v<T>) {
          // 2^63 and 2^31 are exact in float and double, so the bound checks are exact.
          constexpr double high = -static_cast<double>(std::numeric_limits<Out>::min());
          fits = std::isfinite(v) && v == std::trunc(v) && static_cast<double>(v) >= -high &&
                 static_cast<double>(v) < high;
        } else {
          fits = std::in_range<Out>(v);
        }
        if (!fits)
          fail("NpyArray::to_int", "element " + std::to_string(i) + " of a " + std::string(npy_dtype_name(dtype)) +
                                       " array does not fit in a " + std::to_string(8 * sizeof(Out)) + "-bit integer");
        out[i] = static_cast<Out>(v);
      }
    });
    return out;
  }
};

namespace detail {

/// Reader of the Python dict literal in an .npy header.
class NpyHeaderParser {
 public:
  NpyHeaderParser(std::string_view text, std::string_view name, std::int64_t base)
      : text_(text), name_(name), base_(base) {}

  void parse(NpyArray& array) {
    bool have_descr = false, have_order = false, have_shape = false;
    expect('{');
    while (true) {
      skip_space();
      if (peek() == '}') break;
      const std::string key = parse_string();
      expect(':');
      skip_space();
      if (key == "descr") {
        if (peek() == '[') error("structured dtypes (a list descr) are not supported; expected one of u1 i1 u2 i2 u4 i4 u8 i8 f4 f8");
        parse_descr(parse_string());
        have_descr = true;
      } else if (key == "fortran_order") {
        const auto word = parse_word();
        if (word == "True") error("Fortran-order arrays are not supported; save a C-order array (numpy.ascontiguousarray)");
        if (word != "False") error("fortran_order must be True or False");
        have_order = true;
      } else if (key == "shape") {
        parse_shape(array.shape);
        have_shape = true;
      } else {
        error("unknown header key '" + key + "'");
      }
      skip_space();
      if (peek() == ',') {
        ++pos_;
        continue;
      }
      skip_space();
      if (peek() != '}') error("expected ',' or '}' in the header dict");
    }
    if (!have_descr || !have_order || !have_shape) error("header lacks one of 'descr', 'fortran_order', 'shape'");
    array.dtype = dtype_;
  }
  bool little_endian() const { return little_; }

 private:
  [[noreturn]] void error(const std::string& what) const {
    fail_at_byte(name_, base_ + static_cast<std::int64_t>(pos_), "npy header: " + what);
  }
  char peek() const { return pos_ < text_.size() ? text_[pos_] : '\0'; }
  void skip_space() {
    while (pos_ < text_.size() && (text_[pos_] == ' ' || text_[pos_] == '\t' || text_[pos_] == '\n')) ++pos_;
  }
  void expect(char c) {
    skip_space();
    if (peek() != c) error(std::string("expected '") + c + "'");
    ++pos_;
  }
  std::string parse_string() {
    skip_space();
    const char quote = peek();
    if (quote != '\'' && quote != '"') error("expected a quoted string");
    const auto end = text_.find(quote, pos_ + 1);
    if (end == std::string_view::npos) error("unterminated string");
    std::string s(text_.substr(pos_ + 1, end - pos_ - 1));
    pos_ = end + 1;
    return s;
  }
  std::string_view parse_word() {
    const auto start = pos_;
    while (pos_ < text_.size() && std::isalpha(static_cast<unsigned char>(text_[pos_]))) ++pos_;
    return text_.substr(start, pos_ - start);
  }
  void parse_descr(const std::string& d) {
    if (d.size() != 3) error("unsupported dtype '" + d + "'; expected one of u1 i1 u2 i2 u4 i4 u8 i8 f4 f8");
    const char order = d[0];
    if (order != '<' && order != '>' && order != '|' && order != '=')
      error("unsupported byte order in dtype '" + d + "'");
    const std::string_view code = std::string_view(d).substr(1);
    for (int t = 0; t <= static_cast<int>(NpyDtype::f8); ++t) {
      if (npy_dtype_name(static_cast<NpyDtype>(t)) == code) {
        dtype_ = static_cast<NpyDtype>(t);
        if (order == '|' && npy_dtype_size(dtype_) != 1) error("byte order '|' on a multi-byte dtype '" + d + "'");
        little_ = order != '>';
        return;
      }
    }
    error("unsupported dtype '" + d + "'; expected one of u1 i1 u2 i2 u4 i4 u8 i8 f4 f8");
  }
  void parse_shape(std::vector<index_t>& shape) {
    expect('(');
    shape.clear();
    while (true) {
      skip_space();
      if (peek() == ')') {
        ++pos_;
        return;
      }
      std::int64_t value = 0;
      const auto start = pos_;
      while (pos_ < text_.size() && text_[pos_] >= '0' && text_[pos_] <= '9') {
        if (value > (std::numeric_limits<std::int64_t>::max() - 9) / 10) error("shape extent too large");
        value = value * 10 + (text_[pos_] - '0');
        ++pos_;
      }
      if (pos_ == start) error("expected a non-negative integer in the shape");
      if (shape.size() >= 32) error("more than 32 dimensions");
      shape.push_back(static_cast<index_t>(value));
      skip_space();
      if (peek() == ',') ++pos_;
      else if (peek() != ')') error("expected ',' or ')' in the shape");
    }
  }

  std::string_view text_;
  std::string_view name_;
  std::int64_t base_;
  std::size_t pos_ = 0;
  NpyDtype dtype_ = NpyDtype::f4;
  bool little_ = true;
};

DVS_INLINE std::string npy_header(NpyDtype dtype, const std::vector<index_t>& shape);
#if DVS_BODIES
DVS_INLINE std::string npy_header(NpyDtype dtype, const std::vector<index_t>& shape) {
  std::string dict = "{'descr': '";
  dict += npy_dtype_size(dtype) == 1 ? '|' : '<';
  dict += npy_dtype_name(dtype);
  dict += "', 'fortran_order': False, 'shape': (";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    if (shape[i] < 0) fail("write_npy", "negative extent in the shape");
    dict += std::to_string(shape[i]);
    if (i + 1 < shape.size() || shape.size() == 1) dict += ',';
    if (i + 1 < shape.size()) dict += ' ';
  }
  dict += "), }";
  // Version 1 stores the header length in 16 bits; longer headers need version 2 (4 bytes).
  const bool v2 = dict.size() + 12 > 65535;
  const std::size_t prefix = v2 ? 12 : 10;
  const std::size_t total = (prefix + dict.size() + 1 + 63) / 64 * 64;
  dict.append(total - prefix - dict.size() - 1, ' ');
  dict += '\n';
  std::string out("\x93NUMPY", 6);
  out += static_cast<char>(v2 ? 2 : 1);
  out += '\0';
  const std::size_t header_len = dict.size();
  for (std::size_t b = 0; b < (v2 ? 4u : 2u); ++b) out += static_cast<char>((header_len >> (8 * b)) & 0xFF);
  return out + dict;
}
#endif  // DVS_BODIES

}  // namespace detail

/// Decodes an .npy image held in memory; `name` labels the errors (a file name).
DVS_INLINE NpyArray parse_npy(std::span<const std::byte> data, std::string_view name = "<memory>");
#if DVS_BODIES
DVS_INLINE NpyArray parse_npy(std::span<const std::byte> data, std::string_view name) {
  const auto* p = reinterpret_cast<const char*>(data.data());
  if (data.size() < 10 || std::memcmp(p, "\x93NUMPY", 6) != 0)
    fail_at_byte(name, 0, "not an .npy file (expected the magic bytes \\x93NUMPY)");
  const int major = static_cast<unsigned char>(p[6]);
  if (major < 1 || major > 3)
    fail_at_byte(name, 6, "unsupported .npy format version " + std::to_string(major) + " (expected 1, 2 or 3)");
  std::size_t prefix = 10, header_len = load_le<std::uint16_t>(p + 8);
  if (major >= 2) {
    if (data.size() < 12) fail_at_byte(name, 8, "truncated .npy header length");
    prefix = 12;
    header_len = load_le<std::uint32_t>(p + 8);
  }
  if (header_len > data.size() - prefix)
    fail_at_byte(name, static_cast<std::int64_t>(prefix),
                 "header claims " + std::to_string(header_len) + " bytes, only " +
                     std::to_string(data.size() - prefix) + " follow");
  NpyArray array;
  detail::NpyHeaderParser parser(std::string_view(p + prefix, header_len), name, static_cast<std::int64_t>(prefix));
  parser.parse(array);

  const std::size_t offset = prefix + header_len;
  const std::size_t available = data.size() - offset;
  const std::size_t element = npy_dtype_size(array.dtype);
  // Check the element count (overflow-safe) against the bytes present before allocating anything.
  std::size_t count = 1;
  for (auto d : array.shape) {
    const auto extent = static_cast<std::size_t>(d);
    if (extent != 0 && count > std::numeric_limits<std::size_t>::max() / element / extent) {
      count = std::numeric_limits<std::size_t>::max();
      break;
    }
    count *= extent;
  }
  if (count == std::numeric_limits<std::size_t>::max() || count * element != available) {
    std::string shape_text;
    for (auto d : array.shape) shape_text += std::to_string(d) + " ";
    fail_at_byte(name, static_cast<std::int64_t>(offset),
                 "shape ( " + shape_text + ") of " + std::string(npy_dtype_name(array.dtype)) + " needs " +
                     (count == std::numeric_limits<std::size_t>::max() ? std::string("more") : std::to_string(count * element)) +
                     " data bytes, the file has " + std::to_string(available));
  }
  array.bytes.resize(available);
  if (available > 0) std::memcpy(array.bytes.data(), p + offset, available);
  const bool swap = element > 1 && parser.little_endian() != (std::endian::native == std::endian::little);
  if (swap) {
    detail::visit_npy_dtype(array.dtype, [&](auto tag) {
      using T = decltype(tag);
      T* values = reinterpret_cast<T*>(array.bytes.data());
      for (std::size_t i = 0; i < count; ++i) values[i] = byteswap_value(values[i]);
    });
  }
  return array;
}
#endif  // DVS_BODIES

/// Reads an .npy file.
inline NpyArray read_npy(const std::string& path) {
  MappedFile file(path);
  return parse_npy(file.bytes(), path);
}

/// Writes `values` (C order, host byte order) with the given shape as a little-endian .npy file,
/// atomically. T: uint8_t, int32_t, float (the types the tools exchange), or any other NpyDtype type.
template <class T>
void write_npy(const std::string& path, std::span<const T> values, const std::vector<index_t>& shape) {
  static_assert(std::endian::native == std::endian::little, "write_npy writes host-order bytes as little endian");
  index_t count = 1;
  for (auto d : shape) count *= d;
  if (count != static_cast<index_t>(values.size()))
    fail("write_npy", path + ": shape holds " + std::to_string(count) + " elements, " + std::to_string(values.size()) + " given");
  AtomicFile out(path);
  out.write(detail::npy_header(npy_dtype_of<T>(), shape));
  if (!values.empty()) out.write(values.data(), values.size_bytes());
  out.commit();
}

/// Writes a whole NpyArray (any dtype) atomically.
DVS_INLINE void write_npy(const std::string& path, const NpyArray& array);
#if DVS_BODIES
DVS_INLINE void write_npy(const std::string& path, const NpyArray& array) {
  static_assert(std::endian::native == std::endian::little, "write_npy writes host-order bytes as little endian");
  if (array.bytes.size() != static_cast<std::size_t>(array.size()) * npy_dtype_size(array.dtype))
    fail("write_npy", path + ": byte count does not match the shape and dtype");
  AtomicFile out(path);
  out.write(detail::npy_header(array.dtype, array.shape));
  if (!array.bytes.empty()) out.write(array.bytes.data(), array.bytes.size());
  out.commit();
}
#endif  // DVS_BODIES

}  // namespace dvs
