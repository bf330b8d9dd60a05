# dvs-train-ms3-example: trains MS3_DVS on labelled files and classifies one (examples/train_ms3.cpp);
# tests/pipeline runs it on two small synthetic streets.
add_executable(dvs-train-ms3-example ${CMAKE_CURRENT_LIST_DIR}/train_ms3.cpp)
target_link_libraries(dvs-train-ms3-example PRIVATE dvs::dvs dvs_project_flags dvs_prebuilt)
dvs_use_precompiled(dvs-train-ms3-example)
