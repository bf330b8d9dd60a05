#pragma once
/// \file
/// json_integer: the whole number a JSON value of the user's holds, checked. nlohmann/json's
/// get<T>() for an integer T casts a floating-point value without a check (undefined behaviour
/// when it is out of T's range, as 1e42 is) and wraps an integer too large for T.
#include <cstdint>
#include <limits>
#include <string>
#include <type_traits>
#include <utility>

#include <nlohmann/json.hpp>

#include "dvs/core/error.hpp"

namespace dvs {

/// The value of `v` as T; throws dvs::error naming `where` when it is not an integer T can hold.
template <class T>
  requires(std::is_integral_v<T> && !std::is_same_v<T, bool>)
T json_integer(const nlohmann::json& v, const std::string& where) {
  bool fits = false;
  if (v.is_number_unsigned()) {
    fits = std::in_range<T>(v.get<std::uint64_t>());
  } else if (v.is_number_integer()) {
    fits = std::in_range<T>(v.get<std::int64_t>());
  }
  if (!fits)
    fail(where, "expected a whole number from " + std::to_string(std::numeric_limits<T>::min()) + " to " +
                    std::to_string(std::numeric_limits<T>::max()) + ", got " + v.dump());
  return v.is_number_unsigned() ? static_cast<T>(v.get<std::uint64_t>()) : static_cast<T>(v.get<std::int64_t>());
}

}  // namespace dvs
