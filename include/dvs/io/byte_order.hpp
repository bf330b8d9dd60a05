#pragma once
/// \file
/// Loads and stores of plain numbers at any byte address, in a chosen byte order.
/// File formats fix their byte order (LAS and NPY '<' are little endian, PLY says which); these
/// helpers keep the decoding code free of alignment and aliasing traps (memcpy is the only cast).
#include <bit>
#include <cstdint>
#include <cstring>
#include <type_traits>

namespace dvs {

/// Reverses the bytes of an integer or floating-point value.
template <class T>
T byteswap_value(T value) {
  static_assert(std::is_trivially_copyable_v<T> && (sizeof(T) == 1 || sizeof(T) == 2 || sizeof(T) == 4 || sizeof(T) == 8));
  if constexpr (sizeof(T) == 1) {
    return value;
  } else if constexpr (sizeof(T) == 2) {
    return std::bit_cast<T>(__builtin_bswap16(std::bit_cast<std::uint16_t>(value)));
  } else if constexpr (sizeof(T) == 4) {
    return std::bit_cast<T>(__builtin_bswap32(std::bit_cast<std::uint32_t>(value)));
  } else {
    return std::bit_cast<T>(__builtin_bswap64(std::bit_cast<std::uint64_t>(value)));
  }
}

/// Reads a T stored in little-endian order at p (any alignment).
template <class T>
T load_le(const void* p) {
  T value;
  std::memcpy(&value, p, sizeof(T));
  if constexpr (std::endian::native == std::endian::big) value = byteswap_value(value);
  return value;
}

/// Reads a T stored in big-endian order at p (any alignment).
template <class T>
T load_be(const void* p) {
  T value;
  std::memcpy(&value, p, sizeof(T));
  if constexpr (std::endian::native == std::endian::little) value = byteswap_value(value);
  return value;
}

/// Reads a T at p in the given order.
template <class T>
T load(const void* p, bool little_endian) {
  return little_endian ? load_le<T>(p) : load_be<T>(p);
}

/// Writes value at p in little-endian order (any alignment).
template <class T>
void store_le(void* p, T value) {
  if constexpr (std::endian::native == std::endian::big) value = byteswap_value(value);
  std::memcpy(p, &value, sizeof(T));
}

}  // namespace dvs
