dvs_add_test(test_pipeline
  tiny_street.cpp
  test_classify_cloud.cpp
  test_train_network.cpp
  test_raster_image.cpp
  test_prior_tuning.cpp
  test_out_of_core.cpp)

# examples/train_ms3.cpp on two small streets (one epoch of MS3_DVS, a minute on two cores).
if(TARGET dvs-train-ms3-example)
  add_executable(train_ms3_case train_ms3_case.cpp)
  target_link_libraries(train_ms3_case PRIVATE dvs::dvs dvs_project_flags dvs_prebuilt)
  target_include_directories(train_ms3_case PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  dvs_use_precompiled(train_ms3_case)
  add_test(NAME train_ms3_example
           COMMAND ${CMAKE_COMMAND} -Dexample=$<TARGET_FILE:dvs-train-ms3-example> -Dhelper=$<TARGET_FILE:train_ms3_case>
                   -Ddir=${CMAKE_CURRENT_BINARY_DIR}/train_ms3_files -P ${CMAKE_CURRENT_SOURCE_DIR}/train_ms3_check.cmake)
  set_tests_properties(train_ms3_example PROPERTIES TIMEOUT 600)
endif()
# Kept out of the unity file, so it compiles beside it on another core.
set_source_files_properties(tiny_street.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
