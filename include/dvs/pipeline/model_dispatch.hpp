#pragma once
/// \file
/// with_model(): runs a function template on the ready-made model type that a checkpoint's
/// model_type names. The class count is a run-time value of every ready-made model (the
/// classifier head's width), so a program that picks the model at run time instantiates each
/// model once and takes any label set. Programs with other needs instantiate their own
/// Network<...> directly.
#include <string>
#include <string_view>
#include <type_traits>

#include "dvs/core/error.hpp"
#include "dvs/net/models.hpp"

namespace dvs {

/// The model types with_model() knows.
inline bool is_dispatchable_model(std::string_view model_type) {
  return model_type == "MS1_DVS" || model_type == "MS3_DVS" || model_type == "VoxNet";
}

/// Calls f(std::type_identity<Arch>{}) for the architecture named by model_type; f returns
/// nothing (it keeps its results through its captures). Throws dvs::error for a model type it
/// does not know.
template <class F>
void with_model(std::string_view model_type, F&& f) {
  if (model_type == "MS3_DVS")
    f(std::type_identity<MS3_DVS>{});
  else if (model_type == "MS1_DVS")
    f(std::type_identity<MS1_DVS>{});
  else if (model_type == "VoxNet")
    f(std::type_identity<VoxNet>{});
  else
    fail("with_model", "unknown model type '" + std::string(model_type) + "' (expected MS1_DVS, MS3_DVS or VoxNet)");
}

}  // namespace dvs
