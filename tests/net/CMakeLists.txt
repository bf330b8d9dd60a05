# tiny_models.cpp compiles the tiny models' passes beside the area's unity file, on another core.
dvs_add_test(test_net tiny_models.cpp test_network_fixtures.cpp test_checkpoint.cpp test_training.cpp test_sparse.cpp
             test_fusion.cpp test_evaluation_plan.cpp test_recompute.cpp test_models.cpp test_eigen_tensor.cpp)
set_source_files_properties(tiny_models.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)

if(TARGET dvs_cli)
  add_executable(forward_case forward_case.cpp)
  target_link_libraries(forward_case PRIVATE dvs::dvs dvs_project_flags dvs_prebuilt)
  dvs_use_precompiled(forward_case)
  add_test(NAME dvs_forward_end_to_end
           COMMAND ${CMAKE_COMMAND} -Ddvs=$<TARGET_FILE:dvs_cli> -Dhelper=$<TARGET_FILE:forward_case>
                   -Ddir=${CMAKE_CURRENT_BINARY_DIR}/forward_case_files -P ${CMAKE_CURRENT_SOURCE_DIR}/forward_check.cmake)
endif()
