# Shape errors must stop compilation with a sentence naming the layer, its position and the rule.
get_target_property(dvs_eigen_includes Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
set(dvs_compile_fail_flags "-std=c++20 -I${PROJECT_SOURCE_DIR}/include -I${dvs_eigen_includes}")
function(dvs_compile_fail name)
  add_test(NAME compile_fail_${name}
           COMMAND ${CMAKE_COMMAND} -Dcompiler=${CMAKE_CXX_COMPILER} "-Dflags=${dvs_compile_fail_flags}"
                   -Dsource=${CMAKE_CURRENT_SOURCE_DIR}/${name}.cpp "-Dexpect=${ARGN}"
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/check.cmake)
endfunction()
dvs_compile_fail(conv_input_too_small
  "Conv<Out,K,S,P> needs an input of at least K voxels per side after padding"
  "shape_error<dvs::Conv_at_position<4>, dvs::needs_an_input_side_of_at_least<3>, dvs::but_gets<2> >")
dvs_compile_fail(pool_input_too_small
  "MaxPool<K> needs an input of at least K voxels per side"
  "shape_error<dvs::MaxPool_at_position<2>, dvs::needs_an_input_side_of_at_least<2>, dvs::but_gets<1> >")
dvs_compile_fail(unpool_without_pool
  "MaxUnPool<K> needs a preceding MaxPool that no other MaxUnPool has taken"
  "MaxUnPoolLayer<dvs::Shape<2, 4, 4, 4>, 2, 2")
dvs_compile_fail(not_a_layer
  "every Sequential argument after Input<...> must be a layer spec"
  "bind_all<2, dvs::Shape<2, 4, 4, 4>")
dvs_compile_fail(missing_input
  "Sequential's first argument must be Input<C,D,H,W>")
