#pragma once
/// \file
/// with_model(): runs a function template on the compile-time model type that a checkpoint's
/// model_type and class count name. Networks are types in dvs, so programs that pick the model at
/// run time (the command-line tools) instantiate the ready-made models for a range of class
/// counts, here 2 to 32 (Oakland 5, Paris-Lille-3D 9, S3DIS 13, SemanticKITTI 19, ScanNet 20, ...).
/// Programs with other needs instantiate their own Network<...> directly.
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>

#include "dvs/core/error.hpp"
#include "dvs/net/models.hpp"

namespace dvs {

#ifndef DVS_MAX_DISPATCH_CLASSES
/// Each class count is ~3 instantiations of every model; a build that only checks the code paths
/// (the sanitizer build) may lower it.
#define DVS_MAX_DISPATCH_CLASSES 32
#endif
inline constexpr index_t min_dispatch_classes = 2;
inline constexpr index_t max_dispatch_classes = DVS_MAX_DISPATCH_CLASSES;

/// The model types with_model() knows.
inline bool is_dispatchable_model(std::string_view model_type) {
  return model_type == "MS1_DVS" || model_type == "MS3_DVS" || model_type == "VoxNet";
}

/// Calls f(std::type_identity<Arch>{}) for the architecture named by (model_type, classes);
/// f returns nothing (it keeps its results through its captures). Throws dvs::error for a model
/// type or class count it does not know.
template <class F>
void with_model(std::string_view model_type, index_t classes, F&& f) {
  if (!is_dispatchable_model(model_type))
    fail("with_model", "unknown model type '" + std::string(model_type) + "' (expected MS1_DVS, MS3_DVS or VoxNet)");
  if (classes < min_dispatch_classes || classes > max_dispatch_classes)
    fail("with_model", std::to_string(classes) + " classes: the ready-made tools support " +
                           std::to_string(min_dispatch_classes) + " to " + std::to_string(max_dispatch_classes));
  const auto call = [&]<index_t Nc>() {
    if (model_type == "MS3_DVS")
      f(std::type_identity<MS3_DVS<Nc>>{});
    else if (model_type == "MS1_DVS")
      f(std::type_identity<MS1_DVS<Nc>>{});
    else
      f(std::type_identity<VoxNet<Nc>>{});
  };
  [&]<index_t... I>(std::integer_sequence<index_t, I...>) {
    (void)((classes == I + min_dispatch_classes ? (call.template operator()<I + min_dispatch_classes>(), true) : false) ||
           ...);
  }(std::make_integer_sequence<index_t, max_dispatch_classes - min_dispatch_classes + 1>{});
}

}  // namespace dvs
