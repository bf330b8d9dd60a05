#pragma once
/// \file
/// Shape errors that read as one sentence. A failed check names an incomplete type spelled as
/// the rule, so the compiler prints the layer, its position and the numbers on one line:
///   invalid use of incomplete type 'dvs::shape_error<dvs::Conv_at_position<4>,
///   dvs::needs_an_input_side_of_at_least<3>, dvs::but_gets<2>>'
/// and the static_assert beside it gives the rule in words.
#include "dvs/core/index.hpp"

namespace dvs {

template <index_t Position>
struct Conv_at_position {};
template <index_t Position>
struct DeConv_at_position {};
template <index_t Position>
struct MaxPool_at_position {};
template <index_t Needed>
struct needs_an_input_side_of_at_least {};
template <index_t Got>
struct but_gets {};

template <class Layer, class Rule, class Got>
struct shape_error;  // never defined: naming it is the error

template <bool Ok, class Layer, class Rule, class Got>
struct check_shape {
  static constexpr bool value = true;
};
template <class Layer, class Rule, class Got>
struct check_shape<false, Layer, Rule, Got> {
  static constexpr bool value = sizeof(shape_error<Layer, Rule, Got>) > 0;
};

}  // namespace dvs
