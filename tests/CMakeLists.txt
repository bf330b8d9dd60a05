find_package(doctest REQUIRED)
option(DVS_UNITY_TESTS "Compile each test area's files as one translation unit" ON)

# doctest's main and runner, compiled once for every test program (~20 s of compile each).
add_library(dvs_doctest_main OBJECT ${PROJECT_SOURCE_DIR}/tests/doctest_main.cpp)
target_link_libraries(dvs_doctest_main PRIVATE dvs_project_flags doctest::doctest)
target_include_directories(dvs_doctest_main PRIVATE ${PROJECT_SOURCE_DIR}/tests)

# One doctest executable per area; each area folder lists its sources in its own CMakeLists.txt.
# dvs_add_test(NAME SOURCES... [SUITES SUITE...] [ARGS ARG...]). A run whose test cases skipped
# (support/skip.hpp) exits with 77, which ctest reports as "Skipped". Each doctest suite listed
# after SUITES (e.g. real_data: the cases that read $DVS_DATA_DIR) is a ctest test of its own,
# NAME_SUITE, so that the rest of the area still counts as passed where what they need is absent.
# ARGS: given to the area's main run (e.g. doctest filters).
function(dvs_add_test name)
  cmake_parse_arguments(PARSE_ARGV 1 arg "" "" "SUITES;ARGS")
  add_executable(${name} $<TARGET_OBJECTS:dvs_doctest_main> ${arg_UNPARSED_ARGUMENTS})
  target_link_libraries(${name} PRIVATE dvs::dvs dvs_project_flags dvs_prebuilt doctest::doctest)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(${name} PRIVATE DVS_TEST_DATA="${PROJECT_SOURCE_DIR}/tests/data")
  dvs_use_precompiled(${name})
  # The files of an area compile as one: they use the same readers, layers and networks, which
  # each file compiled again at -O3 (test_data: 108 s as 11 files, 32 s as one).
  # -DDVS_UNITY_TESTS=OFF compiles them one by one, for quicker edit-and-rebuild.
  set_target_properties(${name} PROPERTIES UNITY_BUILD ${DVS_UNITY_TESTS} UNITY_BUILD_BATCH_SIZE 0)
  if(arg_SUITES)
    list(JOIN arg_SUITES "," suites)
    add_test(NAME ${name} COMMAND ${name} --test-suite-exclude=${suites} ${arg_ARGS})
    foreach(suite ${arg_SUITES})
      add_test(NAME ${name}_${suite} COMMAND ${name} --test-suite=${suite})
      set_tests_properties(${name}_${suite} PROPERTIES SKIP_RETURN_CODE 77)
    endforeach()
  else()
    add_test(NAME ${name} COMMAND ${name} ${arg_ARGS})
  endif()
  set_tests_properties(${name} PROPERTIES SKIP_RETURN_CODE 77)
endfunction()

# An area listed here without its folder is an error, not a silently smaller suite.
foreach(area core layers net io data eval synth pipeline cli compile_fail consumer)
  if(NOT EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    message(FATAL_ERROR "tests/${area}/CMakeLists.txt is missing: the test area '${area}' would not be built")
  endif()
  add_subdirectory(${area})
endforeach()
if(MPI_CXX_FOUND)
  add_subdirectory(mpi)
else()
  message(STATUS "dvs: MPI not found, the data-parallel training tests (tests/mpi) are not built")
endif()
