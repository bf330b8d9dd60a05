# Shape errors must stop compilation with a sentence naming the layer, its position and the rule.
# Each case runs with the project's compiler and, where it is installed, with clang++ too: the
# sentence (static_assert's message) is the same for both; the layer's position is spelt
# differently. GCC names the never-defined dvs::shape_error<Layer_at_position<N>, rule, got>
# type; clang stops at the first failed static_assert, so its position is the bind_all<N, ...>
# instantiation in the notes.
get_target_property(dvs_eigen_includes Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
set(dvs_compile_fail_flags "-std=c++20 -I${PROJECT_SOURCE_DIR}/include -I${dvs_eigen_includes}")
find_program(DVS_CLANGXX NAMES clang++-14 clang++)
# dvs_compile_fail(NAME BOTH regex... [GCC regex...] [CLANG regex...])
function(dvs_compile_fail name)
  cmake_parse_arguments(PARSE_ARGV 1 arg "" "" "BOTH;GCC;CLANG")
  set(expect ${arg_BOTH})
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    list(APPEND expect ${arg_GCC})
  elseif(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    list(APPEND expect ${arg_CLANG})
  endif()
  add_test(NAME compile_fail_${name}
           COMMAND ${CMAKE_COMMAND} -Dcompiler=${CMAKE_CXX_COMPILER} "-Dflags=${dvs_compile_fail_flags}"
                   -Dsource=${CMAKE_CURRENT_SOURCE_DIR}/${name}.cpp "-Dexpect=${expect}"
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/check.cmake)
  if(DVS_CLANGXX AND NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    set(expect ${arg_BOTH} ${arg_CLANG})
    add_test(NAME compile_fail_${name}_clang
             COMMAND ${CMAKE_COMMAND} -Dcompiler=${DVS_CLANGXX} "-Dflags=${dvs_compile_fail_flags}"
                     -Dsource=${CMAKE_CURRENT_SOURCE_DIR}/${name}.cpp "-Dexpect=${expect}"
                     -P ${CMAKE_CURRENT_SOURCE_DIR}/check.cmake)
  endif()
endfunction()
dvs_compile_fail(conv_input_too_small
  BOTH "Conv<Out,K,S,P> needs an input of at least K voxels per side after padding"
  GCC "shape_error<dvs::Conv_at_position<4>, dvs::needs_an_input_side_of_at_least<3>, dvs::but_gets<2> >"
  CLANG "bind_all<4, dvs::Shape<8, 2, 2, 2>")
dvs_compile_fail(pool_input_too_small
  BOTH "MaxPool<K> needs an input of at least K voxels per side"
  GCC "shape_error<dvs::MaxPool_at_position<2>, dvs::needs_an_input_side_of_at_least<2>, dvs::but_gets<1> >"
  CLANG "bind_all<2, dvs::Shape<4, 1, 1, 1>")
dvs_compile_fail(unpool_without_pool
  BOTH "MaxUnPool<K> needs a preceding MaxPool that no other MaxUnPool has taken"
       "MaxUnPoolLayer<dvs::Shape<2, 4, 4, 4>, 2, 2")
dvs_compile_fail(not_a_layer
  BOTH "every Sequential argument after Input<...> must be a layer spec"
       "bind_all<2, dvs::Shape<2, 4, 4, 4>")
dvs_compile_fail(missing_input
  BOTH "Sequential's first argument must be Input<C,D,H,W>")
