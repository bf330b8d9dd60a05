#pragma once
/// \file
/// StreetClass: the label ids of the synthetic street, with a name and a display colour each.
///
/// The ids are the raw labels written into PointCloud::labels. They follow the nine coarse
/// classes of Paris-Lille-3D (Roynard et al. 2018), plus 0 for "unlabelled"; a tree's trunk
/// counts as vegetation, as Paris-Lille-3D's "natural" class does.
#include <array>
#include <cstdint>
#include <string_view>

namespace dvs {

/// Raw label ids of the synthetic street.
enum class StreetClass : std::int32_t {
  unlabelled = 0,
  ground = 1,
  building = 2,
  pole = 3,
  bollard = 4,
  trash_can = 5,
  barrier = 6,
  pedestrian = 7,
  car = 8,
  vegetation = 9,
};

/// One row of street_classes: raw id, name, RGB colour for views and coloured exports.
struct StreetClassInfo {
  std::int32_t id;
  std::string_view name;
  std::array<std::uint8_t, 3> colour;
};

/// Number of labelled classes (ids 1..9); id 0 is "unlabelled".
inline constexpr std::int32_t street_class_count = 9;

/// Indexed by raw id (street_classes[id].id == id).
inline constexpr std::array<StreetClassInfo, 10> street_classes{{
    {0, "unlabelled", {0, 0, 0}},
    {1, "ground", {170, 170, 170}},
    {2, "building", {230, 120, 60}},
    {3, "pole", {250, 230, 30}},
    {4, "bollard", {240, 60, 200}},
    {5, "trash_can", {120, 60, 20}},
    {6, "barrier", {60, 220, 230}},
    {7, "pedestrian", {230, 20, 20}},
    {8, "car", {30, 60, 230}},
    {9, "vegetation", {40, 170, 40}},
}};

/// The raw id of a class.
constexpr std::int32_t street_label(StreetClass c) { return static_cast<std::int32_t>(c); }

/// The name of a raw id, or "unknown" outside 0..9.
constexpr std::string_view street_class_name(std::int32_t id) {
  return (id >= 0 && id < static_cast<std::int32_t>(street_classes.size())) ? street_classes[static_cast<std::size_t>(id)].name
                                                                             : std::string_view("unknown");
}

static_assert(street_classes[9].id == 9 && street_classes[9].name == "vegetation", "table is indexed by id");

}  // namespace dvs
