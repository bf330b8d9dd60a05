# A project that uses an installed dvs the way a user's would: the README example header-only, and
# a program that reads and writes clouds with the library's functions compiled once in a file of
# its own (dvs/core/linkage.hpp; the sanitizer build runs the readers header-only).
cmake_minimum_required(VERSION 3.20)
project(dvs_consumer LANGUAGES CXX)
find_package(dvs 0.1 REQUIRED)
add_executable(consumer ${EXAMPLE_SOURCE})
target_link_libraries(consumer PRIVATE dvs::dvs)
add_executable(consumer_readers_prebuilt readers.cpp prebuilt_functions.cpp)
target_link_libraries(consumer_readers_prebuilt PRIVATE dvs::dvs)
target_compile_definitions(consumer_readers_prebuilt PRIVATE DVS_PREBUILT_FUNCTIONS)
set_source_files_properties(prebuilt_functions.cpp PROPERTIES COMPILE_DEFINITIONS DVS_DEFINE_PREBUILT_FUNCTIONS)
