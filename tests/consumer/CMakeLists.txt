# find_package(dvs) from an install tree works: install, build a consumer, run it.
add_test(NAME consumer_find_package
         COMMAND ${CMAKE_COMMAND} -Dbuild=${PROJECT_BINARY_DIR} -Dwork=${CMAKE_CURRENT_BINARY_DIR}/work
                 -Dproject=${CMAKE_CURRENT_SOURCE_DIR}/project -Dexample=${PROJECT_SOURCE_DIR}/examples/readme_example.cpp
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/check.cmake)
set_tests_properties(consumer_find_package PROPERTIES TIMEOUT 600)
add_test(NAME library_functions_listed
         COMMAND ${CMAKE_COMMAND} -Dinclude=${PROJECT_SOURCE_DIR}/include -P ${CMAKE_CURRENT_SOURCE_DIR}/functions_listed.cmake)
