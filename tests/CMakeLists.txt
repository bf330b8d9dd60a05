find_package(doctest REQUIRED)
option(DVS_UNITY_TESTS "Compile each test area's files as one translation unit" ON)

# doctest's main and runner, compiled once for every test program (~20 s of compile each).
add_library(dvs_doctest_main OBJECT ${PROJECT_SOURCE_DIR}/tests/doctest_main.cpp)
target_link_libraries(dvs_doctest_main PRIVATE dvs_project_flags doctest::doctest)

# One doctest executable per area; each area folder lists its sources in its own CMakeLists.txt.
function(dvs_add_test name)
  add_executable(${name} $<TARGET_OBJECTS:dvs_doctest_main> ${ARGN})
  target_link_libraries(${name} PRIVATE dvs::dvs dvs_project_flags dvs_prebuilt_models doctest::doctest)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(${name} PRIVATE DVS_TEST_DATA="${PROJECT_SOURCE_DIR}/tests/data")
  dvs_use_precompiled(${name})
  # The files of an area compile as one: they use the same readers, layers and networks, which
  # each file compiled again at -O3 (test_data: 108 s as 11 files, 32 s as one).
  # -DDVS_UNITY_TESTS=OFF compiles them one by one, for quicker edit-and-rebuild.
  set_target_properties(${name} PROPERTIES UNITY_BUILD ${DVS_UNITY_TESTS} UNITY_BUILD_BATCH_SIZE 0)
  add_test(NAME ${name} COMMAND ${name})
endfunction()

foreach(area core layers net train io data eval synth pipeline cli compile_fail consumer)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
