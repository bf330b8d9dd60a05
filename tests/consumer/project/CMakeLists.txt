# A project that uses an installed dvs the way a user's would.
cmake_minimum_required(VERSION 3.20)
project(dvs_consumer LANGUAGES CXX)
find_package(dvs 0.1 REQUIRED)
add_executable(consumer ${EXAMPLE_SOURCE})
target_link_libraries(consumer PRIVATE dvs::dvs)
