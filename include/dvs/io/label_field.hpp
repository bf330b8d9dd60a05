#pragma once
/// \file
/// Which named field of a file holds the labels.
/// Files name their label column in many ways (PLY from CloudCompare writes `scalar_class`,
/// PDAL `classification`, research code `class` or `label`); readers look for the caller's name,
/// or else for the first of a fixed search order, and keep every other field as an attribute.
#include <algorithm>
#include <array>
#include <cctype>
#include <string>
#include <string_view>
#include <vector>

#include "dvs/core/linkage.hpp"

namespace dvs {

/// The names tried, in this order, when the caller names no label field.
inline constexpr std::array<std::string_view, 5> default_label_fields{"class", "label", "scalar_class",
                                                                      "classification", "scalar_label"};

namespace detail {
inline bool iequals(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char p, char q) {
           return std::tolower(static_cast<unsigned char>(p)) == std::tolower(static_cast<unsigned char>(q));
         });
}
}  // namespace detail

/// Index into `names` of the label field: `requested` when given (exact match, then ignoring
/// case), else the first match of default_label_fields (ignoring case); -1 when none matches.
DVS_INLINE int find_label_field(const std::vector<std::string>& names, std::string_view requested);
#if DVS_BODIES
DVS_INLINE int find_label_field(const std::vector<std::string>& names, std::string_view requested) {
  auto find = [&](std::string_view wanted) -> int {
    for (std::size_t i = 0; i < names.size(); ++i)
      if (names[i] == wanted) return static_cast<int>(i);
    for (std::size_t i = 0; i < names.size(); ++i)
      if (detail::iequals(names[i], wanted)) return static_cast<int>(i);
    return -1;
  };
  if (!requested.empty()) return find(requested);
  for (auto candidate : default_label_fields)
    if (const int i = find(candidate); i >= 0) return i;
  return -1;
}
#endif  // DVS_BODIES

}  // namespace dvs
