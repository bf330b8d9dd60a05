dvs_add_test(test_io test_npy.cpp test_ply.cpp test_las.cpp test_las_copy.cpp test_ply_copy.cpp test_text.cpp test_formats.cpp test_real_data.cpp
             SUITES real_data pdal)

# The viewers users open our PLY files with (CloudCompare, Open3D), run as programs; one ctest per
# viewer, reported skipped (exit 77) where the viewer is not installed.
add_executable(test_viewers $<TARGET_OBJECTS:dvs_doctest_main> test_viewers.cpp)
target_link_libraries(test_viewers PRIVATE dvs::dvs dvs_project_flags dvs_prebuilt doctest::doctest)
dvs_use_precompiled(test_viewers)
target_include_directories(test_viewers PRIVATE ${PROJECT_SOURCE_DIR}/tests)
foreach(viewer CloudCompare Open3D)
  add_test(NAME test_viewers_${viewer} COMMAND test_viewers --test-case=${viewer}*)
  set_tests_properties(test_viewers_${viewer} PROPERTIES SKIP_RETURN_CODE 77)
endforeach()
