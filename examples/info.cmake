# dvs-info: prints what a point file holds (format, points, attributes, bbox, label histogram).
find_package(CLI11 REQUIRED)
add_executable(dvs-info ${CMAKE_CURRENT_LIST_DIR}/dvs_info.cpp)
target_link_libraries(dvs-info PRIVATE dvs::dvs dvs_project_flags dvs_prebuilt_models CLI11::CLI11)
dvs_use_precompiled(dvs-info)

if(DVS_BUILD_TESTS)
  # A small generated file must be described (exit 0, its point count and a label printed);
  # a bad file must fail with exit 1 and a one-line message naming the file (not crash).
  set(dvs_info_dir ${CMAKE_CURRENT_BINARY_DIR}/dvs_info_test)
  file(WRITE ${dvs_info_dir}/good.csv "x,y,z,intensity,class\n512345.678,2,3,10,7\n512346.5,4,5,11,7\n512340,6,7,12,2\n")
  file(WRITE ${dvs_info_dir}/bad.ply "ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\nabc")
  file(WRITE ${dvs_info_dir}/check.cmake [=[
execute_process(COMMAND ${exe} ${file} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(expect_ok)
  if(NOT rc EQUAL 0 OR NOT out MATCHES "points: +3\n" OR NOT out MATCHES "512340.000000 .. 512346.500000" OR NOT out MATCHES " 7 +2 ")
    message(FATAL_ERROR "dvs-info on ${file}: exit ${rc}\n${out}${err}")
  endif()
else()
  string(REGEX MATCHALL "\n" lines "${err}")
  list(LENGTH lines line_count)
  if(NOT rc EQUAL 1 OR NOT err MATCHES "bad.ply" OR NOT line_count EQUAL 1)
    message(FATAL_ERROR "dvs-info on ${file} should fail with one line naming it: exit ${rc}\n${out}${err}")
  endif()
endif()
]=])
  add_test(NAME dvs_info_good COMMAND ${CMAKE_COMMAND} -Dexe=$<TARGET_FILE:dvs-info> -Dfile=${dvs_info_dir}/good.csv
           -Dexpect_ok=1 -P ${dvs_info_dir}/check.cmake)
  add_test(NAME dvs_info_bad COMMAND ${CMAKE_COMMAND} -Dexe=$<TARGET_FILE:dvs-info> -Dfile=${dvs_info_dir}/bad.ply
           -Dexpect_ok=0 -P ${dvs_info_dir}/check.cmake)
endif()
