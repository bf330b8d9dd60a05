# dvs-eigen-tensor-example: MS3_DVS trained and run on Eigen tensors (dvs/net/eigen_tensor.hpp).
add_executable(dvs-eigen-tensor-example ${CMAKE_CURRENT_LIST_DIR}/eigen_tensor.cpp)
target_link_libraries(dvs-eigen-tensor-example PRIVATE dvs::dvs dvs_project_flags dvs_prebuilt)
dvs_use_precompiled(dvs-eigen-tensor-example)
if(DVS_BUILD_TESTS)
  add_test(NAME eigen_tensor_example COMMAND dvs-eigen-tensor-example)
endif()
