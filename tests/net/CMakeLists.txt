dvs_add_test(test_net test_network_fixtures.cpp test_checkpoint.cpp test_training.cpp test_sparse.cpp test_fusion.cpp)
# Instantiates the full-size MS3_DVS, MS1_DVS and VoxNet on their own, so their build time shows.
dvs_add_test(test_models test_models.cpp)

if(TARGET dvs-forward)
  add_executable(forward_case forward_case.cpp)
  target_link_libraries(forward_case PRIVATE dvs::dvs dvs_project_flags)
  add_test(NAME dvs_forward_end_to_end
           COMMAND ${CMAKE_COMMAND} -Dforward=$<TARGET_FILE:dvs-forward> -Dhelper=$<TARGET_FILE:forward_case>
                   -Ddir=${CMAKE_CURRENT_BINARY_DIR}/forward_case_files -P ${CMAKE_CURRENT_SOURCE_DIR}/forward_check.cmake)
endif()
# The Eigen Tensor overloads, on their own: only this test pays for <unsupported/Eigen/CXX11/Tensor>.
dvs_add_test(test_eigen_tensor test_eigen_tensor.cpp)
